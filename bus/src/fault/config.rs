//! The fault plan: serde + TOML, `deny_unknown_fields`, validated with errors naming the field
//! and the value. The schema is documented with an example per fault in `bus/FAULTS.md`.

use serde::{Deserialize, Serialize};

use sbw_schemas::{Signal, Topic};

/// A rejected fault plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// A value was rejected.
    #[error("fault plan: {field} = {value}: {reason}")]
    Config {
        /// Dotted field name, e.g. `topic[0].fault[2].probability`.
        field: String,
        /// The value found.
        value: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The TOML text did not parse (unknown field, wrong type, ...).
    #[error("fault plan does not parse: {0}")]
    Parse(String),
}

fn bad(field: String, value: impl std::fmt::Display, reason: impl Into<String>) -> FaultError {
    FaultError::Config {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Where a topic's faults are applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ApplySide {
    /// In the publisher, before the frame reaches the backend: every subscriber sees the same
    /// faulted stream (a faulty sender or link). Delayed frames leave with a later `publish`.
    #[default]
    Publisher,
    /// In each subscriber, after the backend: exact delays (released by the receive path at
    /// their due time), faults seen by this process only (a faulty receiver).
    Subscriber,
}

/// Origin of the time windows (`start_ms`, `end_ms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// Relative to the layer's start ([`crate::FaultTransport::new`], or
    /// [`crate::FaultHandle::restart_schedule`]).
    #[default]
    Start,
    /// Absolute readings of the layer's clock ([`crate::FaultClock::now_ns`]), e.g. a
    /// simulation clock.
    Clock,
}

/// The whole plan of one fault layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultPlan {
    /// Seed of every random stream (each topic and fault derives its own stream from it).
    pub seed: u64,
    /// Origin of the time windows.
    pub origin: Origin,
    /// Frames a port may hold at once (delays, reordering); each slot has `max_message_len`
    /// bytes, allocated when the port is created. A frame that finds the ring full is dropped
    /// and counted as `hold_overflow`.
    pub hold_capacity: usize,
    /// Per-topic rules; the first rule whose `match` fits a topic applies to it.
    pub topic: Vec<TopicRule>,
    /// Partitions: every frame of every listed topic is blocked during the window.
    pub partition: Vec<Partition>,
}

impl Default for FaultPlan {
    fn default() -> Self {
        FaultPlan {
            seed: 0,
            origin: Origin::Start,
            hold_capacity: 64,
            topic: Vec::new(),
            partition: Vec::new(),
        }
    }
}

/// Faults of the topics that `match` selects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicRule {
    /// A full topic name (`sbw/rig1/sensor`), a signal name (`sensor`, `command`, ...; `status`
    /// matches every node's status topic) or `*` (every topic).
    #[serde(rename = "match")]
    pub pattern: String,
    /// Publisher side (default) or subscriber side.
    #[serde(default)]
    pub apply: ApplySide,
    /// The faults, applied in the fixed pipeline order of `bus/FAULTS.md`.
    #[serde(default)]
    pub fault: Vec<FaultSpec>,
}

/// A partition: both directions of a set of topics blocked over a window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Partition {
    /// Topic patterns (as [`TopicRule::pattern`]).
    pub topics: Vec<String>,
    /// Window start [ms].
    #[serde(default)]
    pub start_ms: f64,
    /// Window end [ms]; absent: forever.
    #[serde(default)]
    pub end_ms: Option<f64>,
}

fn one() -> f64 {
    1.0
}
fn one_u32() -> u32 {
    1
}
fn hundred() -> f64 {
    100.0
}
fn yes() -> bool {
    true
}

/// One fault with its window. Every kind has `start_ms` (default 0) and `end_ms` (default:
/// forever) relative to the [`Origin`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultSpec {
    /// Independent loss: each frame is dropped with `probability`.
    Drop {
        /// Loss probability per frame.
        probability: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Bursty loss, Gilbert-Elliott: a good and a bad state with their own loss probability;
    /// per frame the loss is drawn in the current state, then the state moves.
    BurstDrop {
        /// P(good → bad) per frame.
        p_good_to_bad: f64,
        /// P(bad → good) per frame (mean burst length 1/p when `loss_bad` = 1).
        p_bad_to_good: f64,
        /// Loss probability in the good state.
        #[serde(default)]
        loss_good: f64,
        /// Loss probability in the bad state.
        #[serde(default = "one")]
        loss_bad: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Delay by `delay_ms` plus a uniform jitter in [0, `jitter_ms`].
    Delay {
        /// Fixed part [ms].
        delay_ms: f64,
        /// Uniform jitter [ms].
        #[serde(default)]
        jitter_ms: f64,
        /// Fraction of frames delayed.
        #[serde(default = "one")]
        probability: f64,
        /// Keep publication order (a frame never overtakes an earlier one). `false` lets the
        /// jitter reorder frames.
        #[serde(default = "yes")]
        keep_order: bool,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Send a frame twice.
    Duplicate {
        /// Probability per frame.
        probability: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Hold a frame back until `window` later frames have passed (1: swap with the next), or
    /// at most `max_hold_ms`.
    Reorder {
        /// Probability per frame (one frame held back at a time).
        probability: f64,
        /// Later frames that overtake it.
        #[serde(default = "one_u32")]
        window: u32,
        /// Longest hold when no later frame comes [ms].
        #[serde(default = "hundred")]
        max_hold_ms: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Flip `bits` distinct random bits of the frame.
    Corrupt {
        /// Probability per frame.
        probability: f64,
        /// Bits flipped (1..=64).
        #[serde(default = "one_u32")]
        bits: u32,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Cut the frame to a uniform random length in [0, len − 1].
    Truncate {
        /// Probability per frame.
        probability: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// No frame passes during the window (they are discarded: the sender is silent).
    Stall {
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms] (required: a stall must end).
        end_ms: f64,
    },
    /// Sensor value fault: the steering angle is frozen (at `value`, or at the last angle seen
    /// before the window), CRC recomputed.
    Stuck {
        /// Frozen value [rad]; absent: the last angle before the window.
        #[serde(default)]
        value: Option<f64>,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Sensor value fault: `offset` added to the steering angle, CRC recomputed.
    Bias {
        /// Offset [rad].
        offset: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
    /// Sensor value fault: with `probability`, ±`amplitude` (random sign) added to the angle,
    /// CRC recomputed.
    Spike {
        /// Probability per frame.
        probability: f64,
        /// Spike height [rad].
        amplitude: f64,
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms].
        #[serde(default)]
        end_ms: Option<f64>,
    },
}

impl FaultSpec {
    /// The window `(start_ms, end_ms)`.
    pub fn window_ms(&self) -> (f64, Option<f64>) {
        use FaultSpec::*;
        match *self {
            Drop {
                start_ms, end_ms, ..
            }
            | BurstDrop {
                start_ms, end_ms, ..
            }
            | Delay {
                start_ms, end_ms, ..
            }
            | Duplicate {
                start_ms, end_ms, ..
            }
            | Reorder {
                start_ms, end_ms, ..
            }
            | Corrupt {
                start_ms, end_ms, ..
            }
            | Truncate {
                start_ms, end_ms, ..
            }
            | Stuck {
                start_ms, end_ms, ..
            }
            | Bias {
                start_ms, end_ms, ..
            }
            | Spike {
                start_ms, end_ms, ..
            } => (start_ms, end_ms),
            Stall { start_ms, end_ms } => (start_ms, Some(end_ms)),
        }
    }

    /// The `kind` name as written in TOML.
    pub fn kind(&self) -> &'static str {
        use FaultSpec::*;
        match self {
            Drop { .. } => "drop",
            BurstDrop { .. } => "burst_drop",
            Delay { .. } => "delay",
            Duplicate { .. } => "duplicate",
            Reorder { .. } => "reorder",
            Corrupt { .. } => "corrupt",
            Truncate { .. } => "truncate",
            Stall { .. } => "stall",
            Stuck { .. } => "stuck",
            Bias { .. } => "bias",
            Spike { .. } => "spike",
        }
    }

    /// Whether it changes sensor values (applies to `sensor` topics only).
    pub fn is_value_fault(&self) -> bool {
        matches!(
            self,
            FaultSpec::Stuck { .. } | FaultSpec::Bias { .. } | FaultSpec::Spike { .. }
        )
    }

    fn validate(&self, at: &str) -> Result<(), FaultError> {
        use FaultSpec::*;
        let prob = |name: &str, p: f64| {
            if p.is_finite() && (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(bad(
                    format!("{at}.{name}"),
                    p,
                    "must be a probability in [0, 1]",
                ))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(format!("{at}.{name}"), v, "must be finite and >= 0"))
            }
        };
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(bad(format!("{at}.{name}"), v, "must be finite"))
            }
        };
        let (start, end) = self.window_ms();
        validate_window(at, start, end)?;
        match *self {
            Drop { probability, .. }
            | Duplicate { probability, .. }
            | Truncate { probability, .. } => prob("probability", probability),
            BurstDrop {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
                ..
            } => {
                prob("p_good_to_bad", p_good_to_bad)?;
                prob("p_bad_to_good", p_bad_to_good)?;
                prob("loss_good", loss_good)?;
                prob("loss_bad", loss_bad)
            }
            Delay {
                delay_ms,
                jitter_ms,
                probability,
                ..
            } => {
                nonneg("delay_ms", delay_ms)?;
                nonneg("jitter_ms", jitter_ms)?;
                prob("probability", probability)
            }
            Reorder {
                probability,
                window,
                max_hold_ms,
                ..
            } => {
                prob("probability", probability)?;
                if window == 0 {
                    return Err(bad(format!("{at}.window"), window, "must be at least 1"));
                }
                nonneg("max_hold_ms", max_hold_ms)
            }
            Corrupt {
                probability, bits, ..
            } => {
                prob("probability", probability)?;
                if !(1..=64).contains(&bits) {
                    return Err(bad(format!("{at}.bits"), bits, "must be in 1..=64"));
                }
                Ok(())
            }
            Stall { .. } => Ok(()),
            Stuck { value, .. } => value.map_or(Ok(()), |v| finite("value", v)),
            Bias { offset, .. } => finite("offset", offset),
            Spike {
                probability,
                amplitude,
                ..
            } => {
                prob("probability", probability)?;
                finite("amplitude", amplitude)
            }
        }
    }
}

fn validate_window(at: &str, start: f64, end: Option<f64>) -> Result<(), FaultError> {
    if !(start.is_finite() && start >= 0.0) {
        return Err(bad(
            format!("{at}.start_ms"),
            start,
            "must be finite and >= 0",
        ));
    }
    if let Some(e) = end {
        if !e.is_finite() || e <= start {
            return Err(bad(
                format!("{at}.end_ms"),
                e,
                format!("must be finite and > start_ms = {start}"),
            ));
        }
    }
    Ok(())
}

/// Whether `pattern` selects `topic`: a full name, a signal name or `*`.
pub fn pattern_matches(pattern: &str, topic: &Topic) -> bool {
    pattern == "*" || pattern == topic.as_str() || pattern == topic.signal().name()
}

fn validate_pattern(field: String, pattern: &str) -> Result<(), FaultError> {
    if pattern == "*"
        || Signal::ALL.iter().any(|s| s.name() == pattern)
        || Topic::parse(pattern).is_ok()
    {
        Ok(())
    } else {
        Err(bad(
            field,
            format!("{pattern:?}"),
            "must be `*`, a signal name (sensor, command, reference, telemetry, control, status) \
             or a full topic name sbw/<rig>/<signal>",
        ))
    }
}

/// Largest `hold_capacity`.
pub const MAX_HOLD_CAPACITY: usize = 65_536;

impl FaultPlan {
    /// Parses TOML and validates.
    pub fn from_toml(text: &str) -> Result<FaultPlan, FaultError> {
        let p: FaultPlan = toml::from_str(text).map_err(|e| FaultError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Serialises to TOML.
    pub fn to_toml(&self) -> Result<String, FaultError> {
        toml::to_string(self).map_err(|e| FaultError::Parse(e.to_string()))
    }

    /// Rejects values that cannot work, naming the field and the value.
    pub fn validate(&self) -> Result<(), FaultError> {
        if !(1..=MAX_HOLD_CAPACITY).contains(&self.hold_capacity) {
            return Err(bad(
                "hold_capacity".into(),
                self.hold_capacity,
                format!("must be in 1..={MAX_HOLD_CAPACITY}"),
            ));
        }
        for (i, rule) in self.topic.iter().enumerate() {
            validate_pattern(format!("topic[{i}].match"), &rule.pattern)?;
            for (j, f) in rule.fault.iter().enumerate() {
                let at = format!("topic[{i}].fault[{j}]");
                f.validate(&at)?;
                if f.is_value_fault()
                    && rule.pattern != "*"
                    && rule.pattern != "sensor"
                    && Topic::parse(&rule.pattern).map(|t| t.signal()) != Ok(Signal::Sensor)
                {
                    return Err(bad(
                        format!("{at}.kind"),
                        f.kind(),
                        format!(
                            "value faults apply to sensor topics only, not to {:?}",
                            rule.pattern
                        ),
                    ));
                }
            }
        }
        for (i, p) in self.partition.iter().enumerate() {
            let at = format!("partition[{i}]");
            if p.topics.is_empty() {
                return Err(bad(
                    format!("{at}.topics"),
                    "[]",
                    "must name at least one topic",
                ));
            }
            for (j, t) in p.topics.iter().enumerate() {
                validate_pattern(format!("{at}.topics[{j}]"), t)?;
            }
            validate_window(&at, p.start_ms, p.end_ms)?;
        }
        Ok(())
    }

    /// The rule that applies to `topic` (the first that matches).
    pub fn rule_for(&self, topic: &Topic) -> Option<&TopicRule> {
        self.topic
            .iter()
            .find(|r| pattern_matches(&r.pattern, topic))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses_and_round_trips() {
        let text = r#"
seed = 7
origin = "clock"
[[topic]]
match = "sensor"
apply = "subscriber"
fault = [
  { kind = "drop", probability = 0.05 },
  { kind = "burst_drop", p_good_to_bad = 0.01, p_bad_to_good = 0.25 },
  { kind = "delay", delay_ms = 5, jitter_ms = 1.5, keep_order = false },
  { kind = "duplicate", probability = 0.1, start_ms = 10, end_ms = 20 },
  { kind = "reorder", probability = 0.1, window = 2 },
  { kind = "corrupt", probability = 0.1, bits = 3 },
  { kind = "truncate", probability = 0.1 },
  { kind = "stall", start_ms = 100, end_ms = 300 },
  { kind = "stuck" },
  { kind = "bias", offset = 0.01 },
  { kind = "spike", probability = 0.01, amplitude = 0.2 },
]
[[partition]]
topics = ["sensor", "command"]
start_ms = 1000
end_ms = 1200
"#;
        let p = FaultPlan::from_toml(text).unwrap();
        assert_eq!(p.topic[0].fault.len(), 11);
        assert_eq!(p.origin, Origin::Clock);
        let back = FaultPlan::from_toml(&p.to_toml().unwrap()).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn rejections_name_the_field_and_value() {
        let cases = [
            (
                "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"drop\", probability = 1.5 }]",
                "topic[0].fault[0].probability = 1.5",
            ),
            (
                "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"delay\", delay_ms = nan }]",
                "topic[0].fault[0].delay_ms = NaN",
            ),
            ("[[topic]]\nmatch = \"sensr\"", "topic[0].match = \"sensr\""),
            (
                "[[topic]]\nmatch = \"command\"\nfault = [{ kind = \"bias\", offset = 0.1 }]",
                "topic[0].fault[0].kind = bias",
            ),
            (
                "[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"stall\", start_ms = 5, end_ms = 5 }]",
                "topic[0].fault[0].end_ms = 5",
            ),
            (
                "[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"corrupt\", probability = 1, bits = 0 }]",
                "topic[0].fault[0].bits = 0",
            ),
            ("hold_capacity = 0", "hold_capacity = 0"),
            ("[[partition]]\ntopics = []", "partition[0].topics = []"),
        ];
        for (text, want) in cases {
            let e = FaultPlan::from_toml(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}\n→ {e}\nwanted {want}");
        }
    }

    #[test]
    fn unknown_fields_and_kinds_are_rejected() {
        for text in [
            "sede = 1",
            "[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"drop\", probability = 0.1, bits = 2 }]",
            "[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"explode\" }]",
            "[[topic]]\nmatch = \"*\"\nside = \"publisher\"",
        ] {
            assert!(
                matches!(FaultPlan::from_toml(text), Err(FaultError::Parse(_))),
                "{text}"
            );
        }
    }

    #[test]
    fn first_matching_rule_wins() {
        let p = FaultPlan::from_toml(
            "[[topic]]\nmatch = \"sbw/a/sensor\"\n[[topic]]\nmatch = \"sensor\"\napply = \"subscriber\"",
        )
        .unwrap();
        let a = Topic::new("a", Signal::Sensor).unwrap();
        let b = Topic::new("b", Signal::Sensor).unwrap();
        let c = Topic::new("b", Signal::Command).unwrap();
        assert_eq!(p.rule_for(&a).unwrap().apply, ApplySide::Publisher);
        assert_eq!(p.rule_for(&b).unwrap().apply, ApplySide::Subscriber);
        assert!(p.rule_for(&c).is_none());
    }
}
