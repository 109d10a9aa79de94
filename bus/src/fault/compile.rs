//! A fault plan compiled for one topic and side: its faults in pipeline order, each with its
//! own reproducible random stream, and the windows that block the topic (stall, partition).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sbw_schemas::{Signal, Topic};

use super::config::{ApplySide, FaultPlan, pattern_matches};
use super::spec::FaultSpec;

const NS_PER_MS: f64 = 1e6;

pub(super) fn ms_to_ns(ms: f64) -> u64 {
    // validated finite and >= 0; `as` saturates
    (ms * NS_PER_MS) as u64
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Window {
    start: u64,
    end: u64,
}

impl Window {
    fn new(start_ms: f64, end_ms: Option<f64>) -> Window {
        Window {
            start: ms_to_ns(start_ms),
            end: end_ms.map_or(u64::MAX, ms_to_ns),
        }
    }
    pub(super) fn contains(&self, t: u64) -> bool {
        self.start <= t && t < self.end
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Kind {
    Drop {
        p: f64,
    },
    Burst {
        p_gb: f64,
        p_bg: f64,
        loss_good: f64,
        loss_bad: f64,
    },
    Stuck {
        value: Option<f64>,
    },
    Bias {
        offset: f64,
    },
    Spike {
        p: f64,
        amplitude: f64,
    },
    Truncate {
        p: f64,
    },
    Corrupt {
        p: f64,
        bits: u32,
    },
    Duplicate {
        p: f64,
    },
    Reorder {
        p: f64,
        window: u32,
        max_hold: u64,
    },
    Delay {
        p: f64,
        delay: u64,
        jitter: u64,
        keep_order: bool,
    },
}

impl Kind {
    /// Fixed pipeline stage (documented in FAULTS.md): losses first, then value faults on the
    /// intact frame, then damage, then multiplication and timing.
    pub(super) fn stage(&self) -> u8 {
        match self {
            Kind::Drop { .. } | Kind::Burst { .. } => 0,
            Kind::Stuck { .. } | Kind::Bias { .. } | Kind::Spike { .. } => 1,
            Kind::Truncate { .. } => 2,
            Kind::Corrupt { .. } => 3,
            Kind::Duplicate { .. } => 4,
            Kind::Reorder { .. } => 5,
            Kind::Delay { .. } => 6,
        }
    }
    pub(super) fn is_value(&self) -> bool {
        self.stage() == 1
    }
}

#[derive(Debug)]
pub(super) struct Fault {
    pub(super) window: Window,
    pub(super) kind: Kind,
    pub(super) rng: ChaCha8Rng,
    /// Gilbert-Elliott: in the bad state.
    pub(super) bad: bool,
    /// `stuck`: the frozen value while the window is active.
    pub(super) stuck_at: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Block {
    Stall,
    Partition,
    /// The port fails (`fail`): an error, not a silent loss.
    Fail,
}

/// What the current plan says for one topic and side.
#[derive(Debug)]
pub(super) struct Compiled {
    pub(super) faults: Vec<Fault>,
    pub(super) blocks: Vec<(Window, Block)>,
    pub(super) tracks_angle: bool,
}

impl Compiled {
    /// The block (stall or partition) in force at schedule time `t`, if any.
    pub(super) fn block_at(&self, t: u64) -> Option<Block> {
        self.blocks
            .iter()
            .find(|(w, b)| *b != Block::Fail && w.contains(t))
            .map(|(_, b)| *b)
    }

    /// Whether a `fail` window is in force at schedule time `t`.
    pub(super) fn fails_at(&self, t: u64) -> bool {
        self.blocks
            .iter()
            .any(|(w, b)| *b == Block::Fail && w.contains(t))
    }
}

/// FNV-1a 64 of a topic name: the topic's stream id.
fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream of fault `index` of `topic` under `seed`: depends on nothing else, so
/// streams are reproducible and independent of other topics and of other faults.
pub(super) fn fault_rng(seed: u64, topic: &str, index: usize) -> ChaCha8Rng {
    let mut st =
        seed ^ fnv1a(topic).rotate_left(17) ^ (index as u64).wrapping_mul(0xa076_1d64_78bd_642f);
    let mut key = [0u8; 32];
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix(&mut st).to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// The faults of `plan` for `topic` on `side`; None when nothing applies there.
pub(super) fn compile(plan: &FaultPlan, topic: &Topic, side: ApplySide) -> Option<Compiled> {
    let is_sensor = topic.signal() == Signal::Sensor;
    let rule = plan.rule_for(topic);
    let rule_side = rule.map_or(ApplySide::Publisher, |r| r.apply);
    if rule_side != side {
        return None;
    }
    let mut faults = Vec::new();
    let mut blocks = Vec::new();
    if let Some(rule) = rule {
        for (index, spec) in rule.fault.iter().enumerate() {
            let (start, end) = spec.window_ms();
            let window = Window::new(start, end);
            let kind = match *spec {
                FaultSpec::Drop { probability, .. } => Kind::Drop { p: probability },
                FaultSpec::BurstDrop {
                    p_good_to_bad,
                    p_bad_to_good,
                    loss_good,
                    loss_bad,
                    ..
                } => Kind::Burst {
                    p_gb: p_good_to_bad,
                    p_bg: p_bad_to_good,
                    loss_good,
                    loss_bad,
                },
                FaultSpec::Delay {
                    delay_ms,
                    jitter_ms,
                    probability,
                    keep_order,
                    ..
                } => Kind::Delay {
                    p: probability,
                    delay: ms_to_ns(delay_ms),
                    jitter: ms_to_ns(jitter_ms),
                    keep_order,
                },
                FaultSpec::Duplicate { probability, .. } => Kind::Duplicate { p: probability },
                FaultSpec::Reorder {
                    probability,
                    window,
                    max_hold_ms,
                    ..
                } => Kind::Reorder {
                    p: probability,
                    window,
                    max_hold: ms_to_ns(max_hold_ms),
                },
                FaultSpec::Corrupt {
                    probability, bits, ..
                } => Kind::Corrupt {
                    p: probability,
                    bits,
                },
                FaultSpec::Truncate { probability, .. } => Kind::Truncate { p: probability },
                FaultSpec::Stall { .. } => {
                    blocks.push((window, Block::Stall));
                    continue;
                }
                FaultSpec::Fail { .. } => {
                    blocks.push((window, Block::Fail));
                    continue;
                }
                FaultSpec::Stuck { value, .. } => Kind::Stuck { value },
                FaultSpec::Bias { offset, .. } => Kind::Bias { offset },
                FaultSpec::Spike {
                    probability,
                    amplitude,
                    ..
                } => Kind::Spike {
                    p: probability,
                    amplitude,
                },
            };
            if kind.is_value() && !is_sensor {
                continue; // `*` rules: value faults touch sensor topics only
            }
            faults.push(Fault {
                window,
                kind,
                rng: fault_rng(plan.seed, topic.as_str(), index),
                bad: false,
                stuck_at: None,
            });
        }
    }
    for p in &plan.partition {
        if p.topics.iter().any(|pat| pattern_matches(pat, topic)) {
            blocks.push((Window::new(p.start_ms, p.end_ms), Block::Partition));
        }
    }
    faults.sort_by_key(|f| f.kind.stage());
    if faults.is_empty() && blocks.is_empty() {
        return None;
    }
    let tracks_angle = faults
        .iter()
        .any(|f| matches!(f.kind, Kind::Stuck { value: None }));
    Some(Compiled {
        faults,
        blocks,
        tracks_angle,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_between_topics_seeds_and_faults() {
        let draw = |seed, topic: &str, i| fault_rng(seed, topic, i).random::<u64>();
        let a = draw(1, "sbw/a/sensor", 0);
        assert_eq!(a, draw(1, "sbw/a/sensor", 0));
        assert_ne!(a, draw(2, "sbw/a/sensor", 0));
        assert_ne!(a, draw(1, "sbw/b/sensor", 0));
        assert_ne!(a, draw(1, "sbw/a/sensor", 1));
    }
}
