//! The fault plan: serde + TOML, `deny_unknown_fields`, validated with errors naming the field
//! and the value. The schema is documented with an example per fault in `bus/FAULTS.md`.

use serde::{Deserialize, Serialize};

use sbw_schemas::{Signal, Topic};

use super::error::{FaultError, bad};
use super::spec::{FaultSpec, validate_window};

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
