//! The per-port fault engine: decides, per frame, what happens to it, and holds the frames
//! that leave later. Pure and allocation-free per frame; allocates only when a (new) plan is
//! compiled for its topic.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sbw_schemas::{FrameMeta, MAX_FRAME_LEN, SensorSample, Signal, Topic, decode, encode};

use super::config::{ApplySide, FaultPlan, FaultSpec, Origin, pattern_matches};
use super::counters::{Counters, bump};
use super::ring::HoldRing;

const NS_PER_MS: f64 = 1e6;

fn ms_to_ns(ms: f64) -> u64 {
    // validated finite and >= 0; `as` saturates
    (ms * NS_PER_MS) as u64
}

#[derive(Debug, Clone, Copy)]
struct Window {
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
    fn contains(&self, t: u64) -> bool {
        self.start <= t && t < self.end
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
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
    fn stage(&self) -> u8 {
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
    fn is_value(&self) -> bool {
        self.stage() == 1
    }
}

#[derive(Debug)]
struct Fault {
    window: Window,
    kind: Kind,
    rng: ChaCha8Rng,
    /// Gilbert-Elliott: in the bad state.
    bad: bool,
    /// `stuck`: the frozen value while the window is active.
    stuck_at: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Block {
    Stall,
    Partition,
}

/// What the current plan says for one topic and side.
#[derive(Debug)]
struct Compiled {
    faults: Vec<Fault>,
    blocks: Vec<(Window, Block)>,
    tracks_angle: bool,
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
pub(crate) fn fault_rng(seed: u64, topic: &str, index: usize) -> ChaCha8Rng {
    let mut st =
        seed ^ fnv1a(topic).rotate_left(17) ^ (index as u64).wrapping_mul(0xa076_1d64_78bd_642f);
    let mut key = [0u8; 32];
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix(&mut st).to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

fn compile(plan: &FaultPlan, topic: &Topic, side: ApplySide) -> Option<Compiled> {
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

/// The engine of one port (one publisher, or one subscriber).
#[derive(Debug)]
pub(crate) struct Engine {
    topic: Topic,
    side: ApplySide,
    origin: Origin,
    generation: u64,
    compiled: Option<Compiled>,
    pub ring: HoldRing,
    work: Vec<u8>,
    value_buf: [u8; MAX_FRAME_LEN],
    last_angle: Option<f64>,
    pub counters: Arc<Counters>,
}

/// Outcome of value faults on the work buffer.
enum ValueOutcome {
    Unchanged,
    Changed(usize),
}

impl Engine {
    pub fn new(
        topic: &Topic,
        side: ApplySide,
        plan: &FaultPlan,
        generation: u64,
        max_len: usize,
        counters: Arc<Counters>,
    ) -> Engine {
        Engine {
            topic: topic.clone(),
            side,
            origin: plan.origin,
            generation,
            compiled: compile(plan, topic, side),
            ring: HoldRing::new(plan.hold_capacity, max_len),
            work: vec![0; max_len],
            value_buf: [0; MAX_FRAME_LEN],
            last_angle: None,
            counters,
        }
    }

    /// Recompiles if the plan changed (`generation` differs). Allocates only then.
    pub fn refresh(&mut self, generation: u64, plan: impl FnOnce() -> Arc<FaultPlan>) {
        if generation != self.generation {
            let plan = plan();
            self.origin = plan.origin;
            self.compiled = compile(&plan, &self.topic, self.side);
            self.generation = generation;
        }
    }

    /// Whether frames must go through [`Engine::process`] (a plan is active or frames are held).
    pub fn busy(&self, enabled: bool) -> bool {
        (enabled && self.compiled.is_some()) || !self.ring.is_empty()
    }

    /// Time within the schedule.
    fn schedule_time(&self, now: u64, origin_ns: u64) -> u64 {
        match self.origin {
            Origin::Start => now.saturating_sub(origin_ns),
            Origin::Clock => now,
        }
    }

    /// Runs one frame through the faults at clock time `now`; what survives is put into the
    /// hold ring with its release time. `full_len` is the length the backend reported (it
    /// exceeds `frame.len()` only for frames truncated by a too-small buffer).
    pub fn process(
        &mut self,
        now: u64,
        origin_ns: u64,
        enabled: bool,
        frame: &[u8],
        full_len: usize,
    ) {
        bump(&self.counters.frames_in);
        let t = self.schedule_time(now, origin_ns);
        let Some(c) = self.compiled.as_mut().filter(|_| enabled) else {
            push_to(&mut self.ring, &self.counters, frame, full_len, now, true);
            return;
        };
        for (w, b) in &c.blocks {
            if w.contains(t) {
                bump(match b {
                    Block::Stall => &self.counters.stalled,
                    Block::Partition => &self.counters.partitioned,
                });
                return;
            }
        }
        let mut len = frame.len().min(self.work.len());
        self.work[..len].copy_from_slice(&frame[..len]);
        let mut full = full_len;
        let mut release = now;
        let mut keep_order = true;
        let mut copies = 1u32;
        let mut hold_back = None;
        let mut value_done = false;
        for i in 0..c.faults.len() {
            let f = &mut c.faults[i];
            if !f.window.contains(t) {
                if let Kind::Stuck { .. } = f.kind {
                    f.stuck_at = None;
                }
                continue;
            }
            match f.kind {
                Kind::Drop { p } => {
                    if f.rng.random::<f64>() < p {
                        bump(&self.counters.dropped);
                        return;
                    }
                }
                Kind::Burst {
                    p_gb,
                    p_bg,
                    loss_good,
                    loss_bad,
                } => {
                    let loss = if f.bad { loss_bad } else { loss_good };
                    let lost = f.rng.random::<f64>() < loss;
                    let flip = f.rng.random::<f64>() < if f.bad { p_bg } else { p_gb };
                    if flip {
                        f.bad = !f.bad;
                    }
                    if lost {
                        bump(&self.counters.dropped);
                        bump(&self.counters.burst_dropped);
                        return;
                    }
                }
                Kind::Stuck { .. } | Kind::Bias { .. } | Kind::Spike { .. } => {
                    if !value_done {
                        value_done = true;
                        if let ValueOutcome::Changed(n) = Self::value_faults(
                            c,
                            i,
                            t,
                            &mut self.last_angle,
                            &self.work[..len],
                            &mut self.value_buf,
                        ) {
                            self.work[..n].copy_from_slice(&self.value_buf[..n]);
                            len = n;
                            full = n;
                            bump(&self.counters.value_faulted);
                        }
                    }
                }
                Kind::Truncate { p } => {
                    if len > 0 && f.rng.random::<f64>() < p {
                        len = f.rng.random_range(0..len);
                        full = len;
                        bump(&self.counters.truncated);
                    }
                }
                Kind::Corrupt { p, bits } => {
                    if len > 0 && f.rng.random::<f64>() < p {
                        flip_bits(&mut f.rng, &mut self.work[..len], bits);
                        bump(&self.counters.corrupted);
                    }
                }
                Kind::Duplicate { p } => {
                    if f.rng.random::<f64>() < p {
                        copies = 2;
                    }
                }
                Kind::Reorder {
                    p,
                    window,
                    max_hold,
                } => {
                    if !self.ring.has_waiting() && f.rng.random::<f64>() < p {
                        hold_back = Some((window, max_hold));
                    }
                }
                Kind::Delay {
                    p,
                    delay,
                    jitter,
                    keep_order: ko,
                } => {
                    if f.rng.random::<f64>() < p {
                        let j = if jitter > 0 {
                            f.rng.random_range(0..=jitter)
                        } else {
                            0
                        };
                        release = release.saturating_add(delay).saturating_add(j);
                        keep_order &= ko;
                    }
                }
            }
        }
        if c.tracks_angle && !value_done {
            // remember the angle a later `stuck` window freezes
            if let Ok((_, s)) = decode::<SensorSample>(&self.work[..len]) {
                self.last_angle = Some(s.steering_angle);
            }
        }
        if release > now {
            bump(&self.counters.delayed);
        }
        if copies == 2 {
            bump(&self.counters.duplicated);
        }
        for k in 0..copies {
            // the duplicate of a held-back frame goes out in order: only the original is held
            let wait = if k == 0 { hold_back } else { None };
            match wait {
                Some((window, max_hold)) => {
                    bump(&self.counters.reordered);
                    let at = release.saturating_add(max_hold);
                    if !self.ring.insert(&self.work[..len], full, at, window) {
                        bump(&self.counters.hold_overflow);
                    }
                }
                None => {
                    let (work, ring, counters) = (&self.work, &mut self.ring, &self.counters);
                    push_to(ring, counters, &work[..len], full, release, keep_order);
                }
            }
        }
    }

    /// Applies every active value fault of the sensor frame in `frame` at schedule time `t`
    /// (faults from index `from` on) and re-encodes it into `out` with the same header fields
    /// and a fresh, valid CRC.
    fn value_faults(
        c: &mut Compiled,
        from: usize,
        t: u64,
        last_angle: &mut Option<f64>,
        frame: &[u8],
        out: &mut [u8; MAX_FRAME_LEN],
    ) -> ValueOutcome {
        let Ok((h, mut s)) = decode::<SensorSample>(frame) else {
            return ValueOutcome::Unchanged; // not a valid sensor frame: nothing to change
        };
        let seen = s.steering_angle;
        let mut changed = false;
        for f in c.faults[from..].iter_mut() {
            if !f.kind.is_value() {
                break;
            }
            if !f.window.contains(t) {
                if let Kind::Stuck { .. } = f.kind {
                    f.stuck_at = None;
                }
                continue;
            }
            match f.kind {
                Kind::Stuck { value } => {
                    let v = *f
                        .stuck_at
                        .get_or_insert(value.or(*last_angle).unwrap_or(seen));
                    s.steering_angle = v;
                    changed = true;
                }
                Kind::Bias { offset } => {
                    s.steering_angle += offset;
                    changed = true;
                }
                // the guard draws the spike decision; the sign is drawn only for a spike
                Kind::Spike { p, amplitude } if f.rng.random::<f64>() < p => {
                    let sign = if f.rng.random::<bool>() { 1.0 } else { -1.0 };
                    s.steering_angle += sign * amplitude;
                    changed = true;
                }
                _ => {}
            }
        }
        // the angle before any value fault, outside stuck windows, is the one `stuck` freezes
        if c.faults
            .iter()
            .all(|f| !matches!(f.kind, Kind::Stuck { .. }) || !f.window.contains(t))
        {
            *last_angle = Some(seen);
        }
        if !changed || !s.steering_angle.is_finite() {
            return ValueOutcome::Unchanged;
        }
        let meta = FrameMeta {
            source: h.source,
            sequence: h.sequence,
            sim_time_ns: h.sim_time_ns,
            mono_time_ns: h.mono_time_ns,
        };
        match encode(&s, &meta, out) {
            Ok(n) => ValueOutcome::Changed(n),
            Err(_) => ValueOutcome::Unchanged,
        }
    }
}

fn push_to(
    ring: &mut HoldRing,
    counters: &Counters,
    frame: &[u8],
    full: usize,
    release: u64,
    keep_order: bool,
) {
    let release = if keep_order {
        let r = release.max(ring.last_release);
        ring.last_release = r;
        r
    } else {
        release
    };
    if !ring.insert(frame, full, release, 0) {
        bump(&counters.hold_overflow);
    }
}

/// Flips `bits` distinct random bits of `frame` (fewer if the frame has fewer bits).
fn flip_bits(rng: &mut ChaCha8Rng, frame: &mut [u8], bits: u32) {
    let total = frame.len().saturating_mul(8);
    let n = (bits as usize).min(total).min(64);
    let mut chosen = [usize::MAX; 64];
    let mut k = 0;
    while k < n {
        let b = rng.random_range(0..total);
        if chosen[..k].contains(&b) {
            continue;
        }
        chosen[k] = b;
        k += 1;
        frame[b / 8] ^= 1 << (b % 8);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn plan(p: [f64; 6], bits: u32, window: u32, delay: f64, jitter: f64, keep: bool) -> FaultPlan {
        let text = format!(
            r#"seed = 1
hold_capacity = 16
[[topic]]
match = "*"
fault = [
  {{ kind = "drop", probability = {} }},
  {{ kind = "burst_drop", p_good_to_bad = {}, p_bad_to_good = 0.5 }},
  {{ kind = "spike", probability = {}, amplitude = 1e300 }},
  {{ kind = "bias", offset = 1e-3, start_ms = 5 }},
  {{ kind = "stuck", start_ms = 10, end_ms = 20 }},
  {{ kind = "truncate", probability = {} }},
  {{ kind = "corrupt", probability = {}, bits = {bits} }},
  {{ kind = "duplicate", probability = {} }},
  {{ kind = "reorder", probability = 0.2, window = {window}, max_hold_ms = 3 }},
  {{ kind = "delay", delay_ms = {delay}, jitter_ms = {jitter}, keep_order = {keep} }},
  {{ kind = "stall", start_ms = 30, end_ms = 32 }},
]
[[partition]]
topics = ["*"]
start_ms = 40
end_ms = 41
"#,
            p[0], p[1], p[2], p[3], p[4], p[5]
        );
        FaultPlan::from_toml(&text).unwrap()
    }

    proptest! {
        /// Whatever the probabilities and bytes: no panic, frames never grow beyond the slot
        /// size, and every frame is accounted for:
        /// in + duplicated = out + dropped + stalled + partitioned + overflow + held.
        #[test]
        fn every_frame_is_accounted_for(
            p in proptest::array::uniform6(0.0f64..=1.0),
            bits in 1u32..=64,
            window in 1u32..4,
            delay in 0.0f64..3.0,
            jitter in 0.0f64..3.0,
            keep in any::<bool>(),
            frames in proptest::collection::vec((proptest::collection::vec(any::<u8>(), 0..64), 0u64..2_000_000), 1..200),
            sensor_frames in any::<bool>(),
        ) {
            let topic = Topic::new("p", Signal::Sensor).unwrap();
            let counters = Arc::new(Counters::default());
            let plan = plan(p, bits, window, delay, jitter, keep);
            let mut e = Engine::new(&topic, ApplySide::Publisher, &plan, 0, 64, counters.clone());
            let mut now = 0u64;
            let mut out = 0u64;
            let mut buf = [0u8; MAX_FRAME_LEN];
            for (k, (bytes, dt)) in frames.iter().enumerate() {
                let frame: &[u8] = if sensor_frames {
                    let s = SensorSample { steering_angle: k as f64, ..Default::default() };
                    let n = encode(&s, &FrameMeta { sequence: k as u32, ..Default::default() }, &mut buf).unwrap();
                    &buf[..n]
                } else {
                    bytes
                };
                let frame = frame.to_vec();
                e.process(now, 0, true, &frame, frame.len());
                while let Some(i) = e.ring.next_due(now) {
                    let (b, full) = e.ring.get(i);
                    prop_assert!(b.len() <= 64 && full <= 64);
                    e.ring.remove(i);
                    out += 1;
                }
                now += dt;
            }
            let c = counters.snapshot();
            prop_assert_eq!(
                c.frames_in + c.duplicated,
                out + c.dropped + c.stalled + c.partitioned + c.hold_overflow + e.ring.len() as u64
            );
        }
    }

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
