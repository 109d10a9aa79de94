//! The per-port fault engine: decides, per frame, what happens to it, and holds the frames
//! that leave later. Pure and allocation-free per frame; allocates only when a (new) plan is
//! compiled for its topic.

use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use sbw_schemas::{FrameMeta, MAX_FRAME_LEN, SensorSample, Topic, decode, encode};

use super::compile::{Block, Compiled, Fault, Kind, compile};
use super::config::{ApplySide, FaultPlan, Origin};
use super::counters::{Counters, bump};
use super::ring::HoldRing;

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

    /// Whether a `fail` window is in force now (counted): the port must return an error.
    pub fn failing(&self, now: u64, origin_ns: u64, enabled: bool) -> bool {
        let t = self.schedule_time(now, origin_ns);
        let fails = enabled && self.compiled.as_ref().is_some_and(|c| c.fails_at(t));
        if fails {
            bump(&self.counters.failed);
        }
        fails
    }

    /// The error a port returns in a `fail` window.
    pub fn disconnected(&self) -> crate::error::BusError {
        crate::error::BusError::Disconnected {
            backend: "fault layer (fail)",
            topic: self.topic.as_str().to_owned(),
        }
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
        if let Some(b) = c.block_at(t) {
            bump(match b {
                Block::Stall => &self.counters.stalled,
                Block::Partition => &self.counters.partitioned,
                Block::Fail => &self.counters.failed,
            });
            return;
        }
        let len = frame.len().min(self.work.len());
        self.work[..len].copy_from_slice(&frame[..len]);
        let mut fate = Fate {
            len,
            full: full_len,
            release: now,
            keep_order: true,
            copies: 1,
            hold_back: None,
        };
        // Nothing enters the ring before the frame is released: whether a frame already waits
        // for its reorder partner is the same for every fault of this frame.
        let waiting = self.ring.has_waiting();
        let mut value_done = false;
        for i in 0..c.faults.len() {
            let f = &mut c.faults[i];
            if !f.window.contains(t) {
                if let Kind::Stuck { .. } = f.kind {
                    f.stuck_at = None;
                }
                continue;
            }
            if !f.kind.is_value() {
                if f.draw(&mut fate, &mut self.work, waiting, &self.counters) == Verdict::Lost {
                    return;
                }
                continue;
            }
            if !value_done {
                value_done = true;
                if let ValueOutcome::Changed(n) = Self::value_faults(
                    c,
                    i,
                    t,
                    &mut self.last_angle,
                    &self.work[..fate.len],
                    &mut self.value_buf,
                ) {
                    self.work[..n].copy_from_slice(&self.value_buf[..n]);
                    fate.len = n;
                    fate.full = n;
                    bump(&self.counters.value_faulted);
                }
            }
        }
        if c.tracks_angle && !value_done {
            // remember the angle a later `stuck` window freezes
            if let Ok((_, s)) = decode::<SensorSample>(&self.work[..fate.len]) {
                self.last_angle = Some(s.steering_angle);
            }
        }
        self.release(&fate, now);
    }

    /// Puts the frame in the work buffer (and its duplicate) into the hold ring as `fate` says.
    fn release(&mut self, fate: &Fate, now: u64) {
        let len = fate.len;
        if fate.release > now {
            bump(&self.counters.delayed);
        }
        if fate.copies == 2 {
            bump(&self.counters.duplicated);
        }
        for k in 0..fate.copies {
            // the duplicate of a held-back frame goes out in order: only the original is held
            let wait = if k == 0 { fate.hold_back } else { None };
            match wait {
                Some((window, max_hold)) => {
                    bump(&self.counters.reordered);
                    let at = fate.release.saturating_add(max_hold);
                    if !self.ring.insert(&self.work[..len], fate.full, at, window) {
                        bump(&self.counters.hold_overflow);
                    }
                }
                None => {
                    let (work, ring, counters) = (&self.work, &mut self.ring, &self.counters);
                    push_to(
                        ring,
                        counters,
                        &work[..len],
                        fate.full,
                        fate.release,
                        fate.keep_order,
                    );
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

/// What the faults decided so far for the frame in the work buffer.
#[derive(Debug)]
struct Fate {
    /// Bytes of the work buffer that are the frame.
    len: usize,
    /// The length to report (the backend's, or `len` once a fault rewrote the frame).
    full: usize,
    /// Clock time it leaves.
    release: u64,
    /// Whether it must not overtake the frames before it.
    keep_order: bool,
    /// 1, or 2 when duplicated.
    copies: u32,
    /// Reorder: (window, longest hold) when it waits for later frames to pass it.
    hold_back: Option<(u32, u64)>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Kept,
    Lost,
}

impl Fault {
    /// Draws this fault's decision for the frame in `work` (losses, damage, multiplication and
    /// timing; value faults go through [`Engine::value_faults`]). `waiting`: a held-back frame
    /// already waits in the hold ring.
    fn draw(
        &mut self,
        fate: &mut Fate,
        work: &mut [u8],
        waiting: bool,
        counters: &Counters,
    ) -> Verdict {
        match self.kind {
            Kind::Drop { p } => {
                if self.rng.random::<f64>() < p {
                    bump(&counters.dropped);
                    return Verdict::Lost;
                }
            }
            Kind::Burst {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => {
                let loss = if self.bad { loss_bad } else { loss_good };
                let lost = self.rng.random::<f64>() < loss;
                let flip = self.rng.random::<f64>() < if self.bad { p_bg } else { p_gb };
                if flip {
                    self.bad = !self.bad;
                }
                if lost {
                    bump(&counters.dropped);
                    bump(&counters.burst_dropped);
                    return Verdict::Lost;
                }
            }
            Kind::Stuck { .. } | Kind::Bias { .. } | Kind::Spike { .. } => {}
            Kind::Truncate { p } => {
                if fate.len > 0 && self.rng.random::<f64>() < p {
                    fate.len = self.rng.random_range(0..fate.len);
                    fate.full = fate.len;
                    bump(&counters.truncated);
                }
            }
            Kind::Corrupt { p, bits } => {
                if fate.len > 0 && self.rng.random::<f64>() < p {
                    flip_bits(&mut self.rng, &mut work[..fate.len], bits);
                    bump(&counters.corrupted);
                }
            }
            Kind::Duplicate { p } => {
                if self.rng.random::<f64>() < p {
                    fate.copies = 2;
                }
            }
            Kind::Reorder {
                p,
                window,
                max_hold,
            } => {
                if !waiting && self.rng.random::<f64>() < p {
                    fate.hold_back = Some((window, max_hold));
                }
            }
            Kind::Delay {
                p,
                delay,
                jitter,
                keep_order,
            } => {
                if self.rng.random::<f64>() < p {
                    let j = if jitter > 0 {
                        self.rng.random_range(0..=jitter)
                    } else {
                        0
                    };
                    fate.release = fate.release.saturating_add(delay).saturating_add(j);
                    fate.keep_order &= keep_order;
                }
            }
        }
        Verdict::Kept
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
    use sbw_schemas::Signal;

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
}
