//! Step schedules (Fig. 13, Table 6) with an optional transition shape between set-points.

use sbw_config::{finite, positive, require};
use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// How a step schedule moves from one set-point to the next.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Transition {
    /// Ideal steps (the paper's).
    #[default]
    None,
    /// Move at a constant rate (rad/s) toward the new set-point.
    RateLimit {
        /// Maximum |δ̇_d| (rad/s), > 0.
        rate: f64,
    },
    /// Quintic minimum-jerk blend 10τ³ − 15τ⁴ + 6τ⁵ over `duration_s`: δ̇_d and δ̈_d are
    /// continuous (zero at both ends).
    Smoothstep {
        /// Duration of the transition (s), > 0.
        duration_s: f64,
    },
}

/// A schedule of set-points: `initial` until the first step, then `steps[i].1` from time
/// `steps[i].0` on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepsConfig {
    /// Value before the first step (rad).
    pub initial: f64,
    /// `[time_s, value]` pairs, times strictly increasing.
    pub steps: Vec<(f64, f64)>,
    /// Transition shape.
    pub transition: Transition,
}

impl Default for StepsConfig {
    fn default() -> Self {
        Self::table6()
    }
}

impl StepsConfig {
    /// Fig. 13 as Table 6 reads it (ideal steps).
    pub fn table6() -> Self {
        Self {
            initial: 0.0,
            steps: vec![(53.0, -0.3), (124.0, 0.0), (233.0, 0.3), (304.0, 0.0)],
            transition: Transition::None,
        }
    }
}

/// One precomputed transition of a step schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    /// Switching time.
    t0: f64,
    /// Position at the switching time.
    from: f64,
    /// New set-point.
    to: f64,
    /// Duration of the transition (0 for ideal steps).
    duration: f64,
}

/// A step schedule with an optional transition shape.
#[derive(Clone, Debug, PartialEq)]
pub struct StepSchedule {
    initial: f64,
    transition: Transition,
    segments: Vec<Segment>,
}

impl StepSchedule {
    /// Validates the schedule (finite values, strictly increasing times) and precomputes the
    /// transitions.
    pub fn new(config: &StepsConfig) -> Result<Self, ReferenceError> {
        finite("initial", config.initial)?;
        match config.transition {
            Transition::None => {}
            Transition::RateLimit { rate } => {
                positive("transition.rate", rate)?;
            }
            Transition::Smoothstep { duration_s } => {
                positive("transition.duration_s", duration_s)?;
            }
        }
        let mut segments = Vec::with_capacity(config.steps.len());
        let mut prev_time = f64::NEG_INFINITY;
        for (index, &(time, value)) in config.steps.iter().enumerate() {
            let (field, pair) = (format!("steps[{index}]"), format!("[{time}, {value}]"));
            require(
                time.is_finite() && value.is_finite(),
                &field,
                &pair,
                "time and value must be finite numbers",
            )?;
            require(
                time > prev_time,
                &field,
                &pair,
                "times must be strictly increasing",
            )?;
            prev_time = time;
            let partial = Self {
                initial: config.initial,
                transition: config.transition,
                segments: Vec::new(),
            };
            // Position at the switching instant, from the segments so far.
            let from = partial.position_with(&segments, time);
            let duration = match config.transition {
                Transition::None => 0.0,
                Transition::RateLimit { rate } => (value - from).abs() / rate,
                Transition::Smoothstep { duration_s } => duration_s,
            };
            segments.push(Segment {
                t0: time,
                from,
                to: value,
                duration,
            });
        }
        Ok(Self {
            initial: config.initial,
            transition: config.transition,
            segments,
        })
    }

    fn position_with(&self, segments: &[Segment], t: f64) -> f64 {
        let n = segments.partition_point(|s| s.t0 <= t);
        if n == 0 {
            self.initial
        } else {
            Self::eval(self.transition, &segments[n - 1], t).delta_d
        }
    }

    #[inline]
    fn eval(transition: Transition, seg: &Segment, t: f64) -> Reference {
        let dt = t - seg.t0;
        if dt >= seg.duration {
            return Reference {
                delta_d: seg.to,
                ..Reference::default()
            };
        }
        let delta = seg.to - seg.from;
        match transition {
            Transition::None => Reference {
                delta_d: seg.to,
                ..Reference::default()
            },
            Transition::RateLimit { rate } => {
                let v = rate.copysign(delta);
                Reference {
                    delta_d: seg.from + v * dt,
                    delta_d_dot: v,
                    delta_d_ddot: 0.0,
                }
            }
            Transition::Smoothstep { .. } => {
                let d = seg.duration;
                let tau = dt / d;
                let tau2 = tau * tau;
                let s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2);
                let s1 = 30.0 * tau2 * (1.0 - 2.0 * tau + tau2);
                let s2 = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau2);
                Reference {
                    delta_d: seg.from + delta * s,
                    delta_d_dot: delta * s1 / d,
                    delta_d_ddot: delta * s2 / (d * d),
                }
            }
        }
    }

    /// δ_d, δ̇_d, δ̈_d at `t` (binary search over the steps; no allocation).
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let n = self.segments.partition_point(|s| s.t0 <= t);
        if n == 0 {
            Reference {
                delta_d: self.initial,
                ..Reference::default()
            }
        } else {
            Self::eval(self.transition, &self.segments[n - 1], t)
        }
    }

    /// The switching times and set-points `(t, from, to)`, for step-response metrics.
    pub fn switches(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let mut prev = self.initial;
        self.segments.iter().map(move |s| {
            let from = prev;
            prev = s.to;
            (s.t0, from, s.to)
        })
    }
}
