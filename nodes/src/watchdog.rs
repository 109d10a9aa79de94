//! The controller's input monitors, pure state machines on the monotonic time: the missing-sample
//! watchdog ([`SampleWatchdog`]) and the frozen-sensor plausibility monitor ([`FrozenSensor`]).

use std::time::{Duration, Instant};

/// Where the controller stands with respect to its samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchState {
    /// Samples come every period (or the loop has not started).
    Running,
    /// At least one period passed without the expected sample.
    Degraded,
    /// `safe_after_missed` periods without a sample: SafeStop commands are being sent.
    SafeState,
}

/// What the node must do now ([`SampleWatchdog::poll`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchAction {
    /// Nothing.
    None,
    /// Report Degraded.
    Degraded,
    /// Publish a SafeStop command (and report SafeState when `first`).
    SafeStop {
        /// First SafeStop of this outage.
        first: bool,
    },
}

/// The frozen-sensor plausibility monitor (`controller.frozen_after` = N, 0 = off): the angle
/// is taken as stuck once N consecutive readings are the same bit for bit, until it changes.
#[derive(Clone, Debug)]
pub struct FrozenSensor {
    n: u32,
    last: Option<u64>,
    same: u32,
    frozen: bool,
    episodes: u64,
}

impl FrozenSensor {
    /// A monitor for N identical readings (0: never frozen).
    pub fn new(n: u32) -> Self {
        Self {
            n,
            last: None,
            same: 0,
            frozen: false,
            episodes: 0,
        }
    }

    /// One reading; `Some(frozen)` when the verdict changed with it.
    pub fn observe(&mut self, angle: f64) -> Option<bool> {
        let bits = angle.to_bits();
        self.same = if self.last == Some(bits) {
            self.same.saturating_add(1)
        } else {
            1
        };
        self.last = Some(bits);
        let frozen = self.n > 0 && self.same >= self.n;
        if frozen == self.frozen {
            return None;
        }
        self.frozen = frozen;
        self.episodes += u64::from(frozen);
        Some(frozen)
    }

    /// Whether the reading is frozen now.
    pub fn is_frozen(&self) -> bool {
        self.frozen
    }

    /// Times the reading froze so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
}

/// The missing-sample reaction of the controller, a pure state machine on the
/// monotonic time: the node tells it when samples come and asks it what to do when none came.
///
/// With period Ts and N = `safe_after_missed`: the sample after the one at t_s is due at
/// t_s + Ts; at t_s + 2·Ts one sample is missing (Degraded); at t_s + (N + 1)·Ts, N are
/// missing (SafeStop, SafeState), then one SafeStop per further period.
#[derive(Clone, Debug)]
pub struct SampleWatchdog {
    period: Duration,
    n: u32,
    last: Option<Instant>,
    state: WatchState,
    next: Option<Instant>,
    timeouts: u64,
    missed: u64,
}

impl SampleWatchdog {
    /// A watchdog for period `period`, SafeStop after `n` missed periods (0: never react).
    pub fn new(period: Duration, n: u32) -> Self {
        Self {
            period,
            n,
            last: None,
            state: WatchState::Running,
            next: None,
            timeouts: 0,
            missed: 0,
        }
    }

    /// A sample arrived at `now`; returns the state it ends (Running: none ended).
    pub fn sample(&mut self, now: Instant) -> WatchState {
        let was = self.state;
        self.last = Some(now);
        self.state = WatchState::Running;
        self.next = (self.n > 0).then(|| now + self.period * 2);
        was
    }

    /// When the node must call [`SampleWatchdog::poll`] at the latest (none: nothing pending).
    pub fn next_deadline(&self) -> Option<Instant> {
        self.next
    }

    /// What to do at `now` (call when no sample came).
    pub fn poll(&mut self, now: Instant) -> WatchAction {
        let (Some(last), Some(next)) = (self.last, self.next) else {
            return WatchAction::None;
        };
        if now < next {
            return WatchAction::None;
        }
        let since = now.saturating_duration_since(last);
        let missing = (since.as_nanos() / self.period.as_nanos().max(1)).saturating_sub(1) as u64;
        match self.state {
            WatchState::Running => {
                self.missed += 1;
                if missing >= u64::from(self.n) {
                    self.enter_safe(last, missing)
                } else {
                    self.state = WatchState::Degraded;
                    self.next = Some(last + self.period * (self.n + 1));
                    WatchAction::Degraded
                }
            }
            WatchState::Degraded => {
                if missing >= u64::from(self.n) {
                    self.enter_safe(last, missing)
                } else {
                    self.next = Some(last + self.period * (self.n + 1));
                    WatchAction::None
                }
            }
            WatchState::SafeState => {
                self.timeouts += 1;
                self.next = Some(last + self.period * (missing as u32).saturating_add(2));
                WatchAction::SafeStop { first: false }
            }
        }
    }

    fn enter_safe(&mut self, last: Instant, missing: u64) -> WatchAction {
        self.state = WatchState::SafeState;
        self.timeouts += 1;
        self.next = Some(last + self.period * (missing as u32).saturating_add(2));
        WatchAction::SafeStop { first: true }
    }

    /// The state.
    pub fn state(&self) -> WatchState {
        self.state
    }

    /// SafeStop commands asked for so far (`NodeStatus.timeouts`).
    pub fn timeouts(&self) -> u64 {
        self.timeouts
    }

    /// Outages seen (a sample overdue by at least one period), for `deadline_misses`.
    pub fn missed_periods(&self) -> u64 {
        self.missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TS: Duration = Duration::from_millis(1);

    #[test]
    fn frozen_sensor_after_n_identical_readings_until_it_moves() {
        let mut f = FrozenSensor::new(3);
        assert_eq!(f.observe(0.1), None);
        assert_eq!(f.observe(0.1), None);
        assert_eq!(f.observe(0.1), Some(true));
        assert_eq!(f.observe(0.1), None);
        // One bit of change is movement.
        assert_eq!(f.observe(f64::from_bits(0.1f64.to_bits() + 1)), Some(false));
        assert_eq!(f.observe(0.2), None);
        assert_eq!(f.episodes(), 1);
        let mut off = FrozenSensor::new(0);
        assert!((0..1000).all(|_| off.observe(0.0).is_none()));
    }

    #[test]
    fn degraded_then_safe_state_then_recovery() {
        let t0 = Instant::now();
        let mut w = SampleWatchdog::new(TS, 3);
        // Nothing before the first sample.
        assert_eq!(w.poll(t0 + TS * 100), WatchAction::None);
        assert_eq!(w.next_deadline(), None);
        assert_eq!(w.sample(t0), WatchState::Running);
        assert_eq!(
            w.poll(t0 + TS),
            WatchAction::None,
            "the next sample is not late yet"
        );
        assert_eq!(w.next_deadline(), Some(t0 + TS * 2));
        assert_eq!(w.poll(t0 + TS * 2), WatchAction::Degraded);
        assert_eq!(w.state(), WatchState::Degraded);
        assert_eq!(w.poll(t0 + TS * 3), WatchAction::None);
        assert_eq!(w.next_deadline(), Some(t0 + TS * 4));
        assert_eq!(w.poll(t0 + TS * 4), WatchAction::SafeStop { first: true });
        assert_eq!(w.state(), WatchState::SafeState);
        assert_eq!(w.timeouts(), 1);
        // One SafeStop per further period.
        let next = w.next_deadline().unwrap();
        assert_eq!(next, t0 + TS * 5);
        assert_eq!(w.poll(next), WatchAction::SafeStop { first: false });
        assert_eq!(w.timeouts(), 2);
        // Samples return: Running, the outage is over.
        assert_eq!(w.sample(t0 + TS * 6), WatchState::SafeState);
        assert_eq!(w.state(), WatchState::Running);
        assert_eq!(w.poll(t0 + TS * 7), WatchAction::None);
        assert_eq!(w.missed_periods(), 1);
    }

    #[test]
    fn zero_never_reacts() {
        let t0 = Instant::now();
        let mut w = SampleWatchdog::new(TS, 0);
        w.sample(t0);
        assert_eq!(w.next_deadline(), None);
        assert_eq!(w.poll(t0 + TS * 1000), WatchAction::None);
        assert_eq!(w.timeouts(), 0);
    }

    proptest! {
        /// However the node is woken, the first SafeStop comes once N periods are missing and
        /// never before; SafeStops are counted one each.
        #[test]
        fn safe_stop_exactly_after_n_missed(n in 1u32..20, wakes in proptest::collection::vec(1u64..3000, 1..60)) {
            let t0 = Instant::now();
            let mut w = SampleWatchdog::new(TS, n);
            w.sample(t0);
            let mut t = t0;
            let mut stops = 0u64;
            for dt in wakes {
                t += Duration::from_micros(dt);
                let missing = (t - t0).as_micros() / 1000;
                let missing = missing.saturating_sub(1);
                match w.poll(t) {
                    WatchAction::SafeStop { first } => {
                        prop_assert!(missing >= u128::from(n), "SafeStop with {missing} missing < {n}");
                        prop_assert_eq!(first, stops == 0);
                        stops += 1;
                    }
                    WatchAction::Degraded => prop_assert!(missing >= 1),
                    WatchAction::None => {}
                }
                if missing >= u128::from(n) {
                    prop_assert_eq!(w.state(), WatchState::SafeState);
                }
            }
            prop_assert_eq!(w.timeouts(), stops);
        }
    }
}
