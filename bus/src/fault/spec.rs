//! The kinds of fault a plan can apply, each with its parameters and its time window.

use serde::{Deserialize, Serialize};

use super::error::{FaultError, bad};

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
/// forever) relative to the [`Origin`](super::config::Origin).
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
    /// The bus is gone: in the window every publish and every receive of the port fails with
    /// [`crate::error::BusError::Disconnected`] (a transport that died under the node), nothing passes.
    Fail {
        /// Window start [ms].
        #[serde(default)]
        start_ms: f64,
        /// Window end [ms]; default: the bus never comes back.
        #[serde(default)]
        end_ms: Option<f64>,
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
            }
            | Fail { start_ms, end_ms } => (start_ms, end_ms),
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
            Fail { .. } => "fail",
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

    pub(super) fn validate(&self, at: &str) -> Result<(), FaultError> {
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
            Stall { .. } | Fail { .. } => Ok(()),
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

/// A window: `start_ms` finite and >= 0, `end_ms` (if any) finite and after it.
pub(super) fn validate_window(at: &str, start: f64, end: Option<f64>) -> Result<(), FaultError> {
    if !(start.is_finite() && start >= 0.0) {
        return Err(bad(
            format!("{at}.start_ms"),
            start,
            "must be finite and >= 0",
        ));
    }
    if let Some(e) = end
        && (!e.is_finite() || e <= start)
    {
        return Err(bad(
            format!("{at}.end_ms"),
            e,
            format!("must be finite and > start_ms = {start}"),
        ));
    }
    Ok(())
}
