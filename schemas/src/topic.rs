//! Signals (one per topic kind), their data ids, and topic names `sbw/<rig>/<signal>`.
//!
//! The same string is the iceoryx2 service name and the Zenoh key expression.

use core::fmt;

/// Maximum length of a rig or node name in a topic (bytes).
pub const MAX_NAME_LEN: usize = 32;

/// The kind of signal a topic carries. Each kind has exactly one message type and one data id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Signal {
    /// `sbw/<rig>/sensor`: [`crate::SensorSample`], rig side to controller.
    Sensor,
    /// `sbw/<rig>/command`: [`crate::ActuatorCommand`], controller to rig side.
    Command,
    /// `sbw/<rig>/reference`: [`crate::ReferenceSample`], reference generator to controller.
    Reference,
    /// `sbw/<rig>/telemetry`: [`crate::ControllerTelemetry`], controller to recorder and viewers.
    Telemetry,
    /// `sbw/<rig>/control`: [`crate::Control`], launcher or operator to every node.
    Control,
    /// `sbw/<rig>/status/<node>`: [`crate::NodeStatus`], every node to the launcher and recorder.
    Status,
}

impl Signal {
    /// Every signal, in data-id order.
    pub const ALL: [Signal; 6] = [
        Signal::Sensor,
        Signal::Command,
        Signal::Reference,
        Signal::Telemetry,
        Signal::Control,
        Signal::Status,
    ];

    /// The data id carried in the header (AUTOSAR E2E "Data ID", one per topic kind).
    pub const fn data_id(self) -> u8 {
        match self {
            Signal::Sensor => 1,
            Signal::Command => 2,
            Signal::Reference => 3,
            Signal::Telemetry => 4,
            Signal::Control => 5,
            Signal::Status => 6,
        }
    }

    /// The signal of a data id, if it is one of ours.
    pub const fn from_data_id(id: u8) -> Option<Signal> {
        match id {
            1 => Some(Signal::Sensor),
            2 => Some(Signal::Command),
            3 => Some(Signal::Reference),
            4 => Some(Signal::Telemetry),
            5 => Some(Signal::Control),
            6 => Some(Signal::Status),
            _ => None,
        }
    }

    /// The last segment of the topic name (`status` is followed by `/<node>`).
    pub const fn name(self) -> &'static str {
        match self {
            Signal::Sensor => "sensor",
            Signal::Command => "command",
            Signal::Reference => "reference",
            Signal::Telemetry => "telemetry",
            Signal::Control => "control",
            Signal::Status => "status",
        }
    }

    /// Whether the signal is on the control path (sensor, command, control). Transports give these
    /// the highest priority and no batching (Zenoh: `Priority::RealTime`, express).
    pub const fn is_control_path(self) -> bool {
        matches!(self, Signal::Sensor | Signal::Command | Signal::Control)
    }
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a topic name or one of its parts was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TopicError {
    /// A rig or node name was empty.
    #[error("{field} is empty (expected 1..={MAX_NAME_LEN} characters of [A-Za-z0-9_-])")]
    Empty {
        /// `"rig"` or `"node"`.
        field: &'static str,
    },
    /// A rig or node name was longer than [`MAX_NAME_LEN`].
    #[error("{field} is {len} bytes long, at most {MAX_NAME_LEN} allowed")]
    TooLong {
        /// `"rig"` or `"node"`.
        field: &'static str,
        /// Length found.
        len: usize,
    },
    /// A rig or node name contained a character outside `[A-Za-z0-9_-]`.
    #[error("{field} contains {ch:?} at byte {index}: only [A-Za-z0-9_-] allowed")]
    BadChar {
        /// `"rig"` or `"node"`.
        field: &'static str,
        /// Offending character.
        ch: char,
        /// Byte index of the character.
        index: usize,
    },
    /// A full topic name did not have the shape `sbw/<rig>/<signal>` or `sbw/<rig>/status/<node>`.
    #[error("topic name is not sbw/<rig>/<signal> or sbw/<rig>/status/<node>")]
    Shape,
    /// The status signal needs a node name; the others must not have one.
    #[error("signal {signal} {}", if *.signal == Signal::Status { "needs a node name" } else { "takes no node name" })]
    NodePart {
        /// The signal given.
        signal: Signal,
    },
}

/// Checks a rig or node name: 1..=32 bytes of `[A-Za-z0-9_-]`. Such names are valid as a single
/// Zenoh key-expression chunk (no `*`, `$`, `?`, `#`, `/`) and inside an iceoryx2 service name.
pub fn validate_name(field: &'static str, name: &str) -> Result<(), TopicError> {
    if name.is_empty() {
        return Err(TopicError::Empty { field });
    }
    if name.len() > MAX_NAME_LEN {
        return Err(TopicError::TooLong {
            field,
            len: name.len(),
        });
    }
    for (index, ch) in name.char_indices() {
        if !(ch.is_ascii_alphanumeric() || ch == '_' || ch == '-') {
            return Err(TopicError::BadChar { field, ch, index });
        }
    }
    Ok(())
}

/// Writes the topic name of `signal` for `rig` (and `node` for [`Signal::Status`]) into `out`.
/// Allocation-free; with the `std` feature, [`Topic`] does the same into a `String`.
pub fn write_topic_name<W: fmt::Write>(
    out: &mut W,
    rig: &str,
    signal: Signal,
    node: Option<&str>,
) -> Result<(), TopicError> {
    validate_name("rig", rig)?;
    match (signal, node) {
        (Signal::Status, Some(node)) => {
            validate_name("node", node)?;
            write!(out, "sbw/{rig}/status/{node}").map_err(|_| TopicError::Shape)
        }
        (Signal::Status, None) | (_, Some(_)) => Err(TopicError::NodePart { signal }),
        (_, None) => write!(out, "sbw/{rig}/{}", signal.name()).map_err(|_| TopicError::Shape),
    }
}

/// The parts of a topic name: `(rig, signal, node)`.
pub fn parse_topic_name(name: &str) -> Result<(&str, Signal, Option<&str>), TopicError> {
    let rest = name.strip_prefix("sbw/").ok_or(TopicError::Shape)?;
    let (rig, rest) = rest.split_once('/').ok_or(TopicError::Shape)?;
    validate_name("rig", rig)?;
    let (signal_part, node) = match rest.split_once('/') {
        Some((s, n)) => (s, Some(n)),
        None => (rest, None),
    };
    let signal = Signal::ALL
        .iter()
        .copied()
        .find(|s| s.name() == signal_part)
        .ok_or(TopicError::Shape)?;
    match (signal, node) {
        (Signal::Status, Some(node)) => validate_name("node", node)?,
        (Signal::Status, None) | (_, Some(_)) => return Err(TopicError::NodePart { signal }),
        (_, None) => {}
    }
    Ok((rig, signal, node))
}

#[cfg(feature = "std")]
mod owned {
    use super::*;
    use std::string::String;

    /// A validated topic name with its signal, e.g. `sbw/bench1/sensor`.
    #[derive(Debug, Clone, PartialEq, Eq, Hash)]
    pub struct Topic {
        name: String,
        signal: Signal,
    }

    impl Topic {
        /// The topic of a non-status `signal` on `rig`.
        pub fn new(rig: &str, signal: Signal) -> Result<Topic, TopicError> {
            let mut name = String::new();
            write_topic_name(&mut name, rig, signal, None)?;
            Ok(Topic { name, signal })
        }

        /// The status topic of `node` on `rig`: `sbw/<rig>/status/<node>`.
        pub fn status(rig: &str, node: &str) -> Result<Topic, TopicError> {
            let mut name = String::new();
            write_topic_name(&mut name, rig, Signal::Status, Some(node))?;
            Ok(Topic {
                name,
                signal: Signal::Status,
            })
        }

        /// Parses and validates a full topic name.
        pub fn parse(name: &str) -> Result<Topic, TopicError> {
            let (_, signal, _) = parse_topic_name(name)?;
            Ok(Topic {
                name: String::from(name),
                signal,
            })
        }

        /// The full name (iceoryx2 service name, Zenoh key expression).
        pub fn as_str(&self) -> &str {
            &self.name
        }

        /// The signal this topic carries.
        pub fn signal(&self) -> Signal {
            self.signal
        }
    }

    impl fmt::Display for Topic {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(&self.name)
        }
    }
}

#[cfg(feature = "std")]
pub use owned::Topic;

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn names_of_every_signal() {
        let names: std::vec::Vec<_> = Signal::ALL
            .iter()
            .filter(|s| **s != Signal::Status)
            .map(|s| Topic::new("rig1", *s).unwrap().as_str().to_owned())
            .collect();
        assert_eq!(
            names,
            [
                "sbw/rig1/sensor",
                "sbw/rig1/command",
                "sbw/rig1/reference",
                "sbw/rig1/telemetry",
                "sbw/rig1/control"
            ]
        );
        assert_eq!(
            Topic::status("rig1", "plant").unwrap().as_str(),
            "sbw/rig1/status/plant"
        );
    }

    #[test]
    fn data_ids_round_trip_and_are_distinct() {
        for s in Signal::ALL {
            assert_eq!(Signal::from_data_id(s.data_id()), Some(s));
        }
        assert_eq!(Signal::from_data_id(0), None);
        assert_eq!(Signal::from_data_id(7), None);
    }

    #[test]
    fn rejects_bad_names() {
        assert_eq!(
            Topic::new("", Signal::Sensor),
            Err(TopicError::Empty { field: "rig" })
        );
        assert!(matches!(
            Topic::new("a/b", Signal::Sensor),
            Err(TopicError::BadChar { ch: '/', .. })
        ));
        assert!(matches!(
            Topic::new("a*", Signal::Sensor),
            Err(TopicError::BadChar { ch: '*', .. })
        ));
        assert!(matches!(
            Topic::new(&"x".repeat(33), Signal::Sensor),
            Err(TopicError::TooLong { len: 33, .. })
        ));
        assert_eq!(
            Topic::new("r", Signal::Status),
            Err(TopicError::NodePart {
                signal: Signal::Status
            })
        );
        assert!(Topic::parse("sbw/r/sensor/x").is_err());
        assert!(Topic::parse("sbw/r/status").is_err());
        assert!(Topic::parse("sbx/r/sensor").is_err());
        assert!(Topic::parse("sbw/r/nonsense").is_err());
        let msg = std::format!("{}", Topic::new("a b", Signal::Sensor).unwrap_err());
        assert!(msg.contains("rig") && msg.contains("' '"), "{msg}");
    }

    proptest! {
        #[test]
        fn parse_inverts_new(rig in "[A-Za-z0-9_-]{1,32}", node in "[A-Za-z0-9_-]{1,32}", i in 0usize..6) {
            let signal = Signal::ALL[i];
            let topic = if signal == Signal::Status {
                Topic::status(&rig, &node).unwrap()
            } else {
                Topic::new(&rig, signal).unwrap()
            };
            let (r, s, n) = parse_topic_name(topic.as_str()).unwrap();
            prop_assert_eq!(r, rig.as_str());
            prop_assert_eq!(s, signal);
            prop_assert_eq!(n, (signal == Signal::Status).then_some(node.as_str()));
        }

        #[test]
        fn parse_never_panics(s in ".{0,80}") {
            let _ = Topic::parse(&s);
        }
    }
}
