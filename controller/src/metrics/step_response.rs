//! Step-response metrics of Table 6: overshoot and settling time of each step of a schedule.

use sbw_config::{FieldError, finite, positive, require};
use serde::{Deserialize, Serialize};

use super::tolerance::TIME_TOL;

/// The band around the final value within which a response counts as settled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Band {
    /// |y − target| ≤ `rad`.
    Absolute {
        /// Half-width (rad), > 0.
        rad: f64,
    },
    /// |y − target| ≤ `fraction` · |step size|.
    Relative {
        /// Fraction of the step size, > 0 (0.02 = the usual 2 % band).
        fraction: f64,
    },
}

impl Default for Band {
    /// 2 % of the step size (the textbook settling band; the paper does not state its band).
    fn default() -> Self {
        Self::Relative { fraction: 0.02 }
    }
}

impl Band {
    /// Rejects non-positive or non-finite widths.
    pub fn validate(&self) -> Result<(), FieldError> {
        let (field, v) = match *self {
            Self::Absolute { rad } => ("rad", rad),
            Self::Relative { fraction } => ("fraction", fraction),
        };
        positive(field, v)?;
        Ok(())
    }

    /// Half-width of the band for a step of `size`.
    pub fn half_width(&self, size: f64) -> f64 {
        match *self {
            Self::Absolute { rad } => rad,
            Self::Relative { fraction } => fraction * size.abs(),
        }
    }
}

/// Overshoot and settling time of one step (serialised in reports).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// Switching time (s).
    pub switch_s: f64,
    /// Set-point before the step (rad).
    pub from: f64,
    /// Set-point after the step (rad).
    pub to: f64,
    /// Overshoot beyond the new set-point in the direction of the step (rad, ≥ 0), as Table 6
    /// reports it.
    pub overshoot: f64,
    /// Overshoot as a fraction of |to − from|.
    pub overshoot_relative: f64,
    /// Settling time (s after the switch); `None` when the response had not settled by the end
    /// of its analysis window.
    pub settling_time_s: Option<f64>,
    /// Half-width of the band used (rad).
    pub band: f64,
    /// Number of samples analysed.
    pub samples: u64,
}

/// Incremental step-response analysis of one step from `from` to `to` at `switch_s`.
///
/// - **Overshoot**: max over the analysis window of sign(to − from)·(y − to), floored at 0.
/// - **Settling time**: the time from the switch to the first sample after which every sample
///   of the analysis window stays within the band |y − to| ≤ band; 0 when no sample was ever
///   outside it; `None` when the last sample is outside it. The analysis window runs from the
///   switch until the next switch (in a [`StepMetrics`]) or the last sample fed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResponse {
    switch_s: f64,
    from: f64,
    to: f64,
    band: f64,
    max_excess: f64,
    /// Time of the first in-band sample after the last out-of-band one.
    entered: Option<f64>,
    last_in_band: bool,
    any_out: bool,
    samples: u64,
}

impl StepResponse {
    /// A step of non-zero size from `from` to `to` at `switch_s`.
    pub fn new(switch_s: f64, from: f64, to: f64, band: Band) -> Result<Self, FieldError> {
        band.validate()?;
        for (f, v) in [("switch_s", switch_s), ("from", from), ("to", to)] {
            finite(f, v)?;
        }
        require(from != to, "to", to, "a step must change the set-point")?;
        Ok(Self {
            switch_s,
            from,
            to,
            band: band.half_width(to - from),
            max_excess: 0.0,
            entered: None,
            last_in_band: false,
            any_out: false,
            samples: 0,
        })
    }

    /// Feeds the response `y` at time `t` (samples before the switch are ignored).
    #[inline]
    pub fn push(&mut self, t: f64, y: f64) {
        if t < self.switch_s - TIME_TOL {
            return;
        }
        self.samples += 1;
        let dir = (self.to - self.from).signum();
        self.max_excess = self.max_excess.max(dir * (y - self.to));
        let in_band = (y - self.to).abs() <= self.band;
        if in_band {
            if !self.last_in_band {
                self.entered = Some(t);
            }
        } else {
            self.any_out = true;
            self.entered = None;
        }
        self.last_in_band = in_band;
    }

    /// The result so far.
    pub fn result(&self) -> StepResult {
        let settling_time_s = if !self.any_out && self.samples > 0 {
            Some(0.0)
        } else {
            self.entered.map(|t| (t - self.switch_s).max(0.0))
        };
        StepResult {
            switch_s: self.switch_s,
            from: self.from,
            to: self.to,
            overshoot: self.max_excess,
            overshoot_relative: self.max_excess / (self.to - self.from).abs(),
            settling_time_s,
            band: self.band,
            samples: self.samples,
        }
    }
}

/// Step-response metrics for a whole schedule: each sample goes to the step whose interval
/// [switch_i, switch_{i+1}) contains it.
#[derive(Clone, Debug, PartialEq)]
pub struct StepMetrics {
    steps: Vec<StepResponse>,
}

impl StepMetrics {
    /// `switches`: `(time, from, to)` in increasing time (e.g. from
    /// [`crate::reference::StepSchedule::switches`]); steps that do not change the set-point
    /// are skipped.
    pub fn new(
        switches: impl IntoIterator<Item = (f64, f64, f64)>,
        band: Band,
    ) -> Result<Self, FieldError> {
        band.validate()?;
        let mut steps: Vec<StepResponse> = Vec::new();
        for (t, from, to) in switches {
            if from == to {
                continue;
            }
            if let Some(prev) = steps.last() {
                require(
                    t > prev.switch_s,
                    "switch_s",
                    t,
                    "switching times must be strictly increasing",
                )?;
            }
            steps.push(StepResponse::new(t, from, to, band)?);
        }
        Ok(Self { steps })
    }

    /// Feeds the response `y` at time `t`.
    #[inline]
    pub fn push(&mut self, t: f64, y: f64) {
        let n = self.steps.partition_point(|s| s.switch_s <= t + TIME_TOL);
        if n > 0 {
            self.steps[n - 1].push(t, y);
        }
    }

    /// Results of every step, in order (no allocation).
    pub fn results(&self) -> impl Iterator<Item = StepResult> + '_ {
        self.steps.iter().map(StepResponse::result)
    }

    /// Number of steps analysed.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// True when the schedule has no step.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }
}
