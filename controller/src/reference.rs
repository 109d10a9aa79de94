//! Reference trajectories: δ_d(t) with δ̇_d(t) and δ̈_d(t), analytic wherever possible.
//!
//! One serde-tagged enum, [`ReferenceConfig`], describes a reference in TOML
//! (`kind = "sine" | "steps" | "ramp" | "chirp" | "csv" | "preset"`); a
//! [`ReferenceGenerator`] built from it answers [`ReferenceGenerator::sample`] at any time
//! without allocating (every table is built at construction).
//!
//! Choices where the paper says nothing (documented here and in the crate README):
//! - Before its start and after its end, every reference holds its value with zero derivatives
//!   (except the sine, defined for all t, and the chirp, which keeps its end frequency).
//! - A step is right-continuous: at the switching instant the new value holds. The Dirac
//!   derivatives of an ideal step are not represented (δ̇_d = δ̈_d = 0).
//! - A transition that is interrupted by the next step starts the next one from the current
//!   position (so with `smoothstep` or `rate_limit` the velocity may jump there).
//! - The Fig. 13 / Table 6 preset follows **Table 6**: 0 → −0.3 rad at 53 s, → 0 at 124 s,
//!   → 0.3 at 233 s, → 0 at 304 s (the text of Fig. 13 says "between 0.3 and −0.3").
//! - CSV without derivative columns: derivatives at the nodes by the second-order three-point
//!   formula on the (possibly non-uniform) grid, one-sided differences at both ends; δ̈_d is the
//!   same operator applied to δ̇_d. Between nodes every column is interpolated linearly.

use std::path::PathBuf;

use sbw_config::{FieldError, finite, positive, require};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::Reference;

/// Why a reference could not be built.
#[derive(Debug, Error)]
pub enum ReferenceError {
    /// A parameter is outside its range or not finite (its path is relative to the reference
    /// table: `omega`, `transition.rate`, `steps[2]`).
    #[error("reference: {0}")]
    Field(#[from] FieldError),
    /// A line of a CSV reference could not be used.
    #[error("reference CSV, line {line}: {message}")]
    Csv {
        /// 1-based line number in the file.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The CSV file could not be read.
    #[error("reference CSV {}: {source}", path.display())]
    Io {
        /// The path as configured.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// A reference in TOML, tagged by `kind`.
///
/// ```toml
/// kind = "sine"          # amplitude = 0.3, omega = 0.4, phase = 0, offset = 0 by default
///
/// kind = "steps"
/// initial = 0.0
/// steps = [[53.0, -0.3], [124.0, 0.0]]      # [time_s, value]
/// transition = { kind = "smoothstep", duration_s = 0.5 }
///
/// kind = "preset"
/// name = "table6_steps"
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceConfig {
    /// offset + amplitude · sin(ω t + phase).
    Sine(SineConfig),
    /// A schedule of set-points.
    Steps(StepsConfig),
    /// A ramp.
    Ramp(RampConfig),
    /// A linear frequency sweep.
    Chirp(ChirpConfig),
    /// Samples from a CSV file.
    Csv(CsvConfig),
    /// A named reference of the paper.
    Preset {
        /// Which one.
        name: ReferencePreset,
    },
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self::Sine(SineConfig::default())
    }
}

/// The paper's references.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferencePreset {
    /// δ_d = 0.3 sin(0.4 t) (Sections 5 and 6).
    Section5Sine,
    /// Fig. 13 as Table 6 reads: 0 → −0.3 (53 s) → 0 (124 s) → 0.3 (233 s) → 0 (304 s).
    Table6Steps,
}

impl ReferencePreset {
    /// The configuration the preset stands for.
    pub fn config(self) -> ReferenceConfig {
        match self {
            Self::Section5Sine => ReferenceConfig::Sine(SineConfig::default()),
            Self::Table6Steps => ReferenceConfig::Steps(StepsConfig::table6()),
        }
    }
}

/// offset + amplitude · sin(omega · t + phase).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineConfig {
    /// Amplitude (rad). Default 0.3.
    pub amplitude: f64,
    /// Angular frequency ω (rad/s). Default 0.4.
    pub omega: f64,
    /// Phase (rad). Default 0.
    pub phase: f64,
    /// Offset (rad). Default 0.
    pub offset: f64,
}

impl Default for SineConfig {
    fn default() -> Self {
        Self {
            amplitude: 0.3,
            omega: 0.4,
            phase: 0.0,
            offset: 0.0,
        }
    }
}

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

/// `start_value` until `start_s`, then slope · (t − start_s) added until `end_s` (if any),
/// then held.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RampConfig {
    /// Start time (s). Default 0.
    pub start_s: f64,
    /// Value before the start (rad). Default 0.
    pub start_value: f64,
    /// Slope (rad/s). Default 0.1.
    pub slope: f64,
    /// End time (s), after which the value is held. Default: never.
    pub end_s: Option<f64>,
}

impl Default for RampConfig {
    fn default() -> Self {
        Self {
            start_s: 0.0,
            start_value: 0.0,
            slope: 0.1,
            end_s: None,
        }
    }
}

/// offset + amplitude · sin(φ(t)) with the instantaneous frequency sweeping linearly from
/// `omega_start` to `omega_end` over [0, duration_s]: φ(t) = phase + ω0 t + (ω1 − ω0) t² / (2T).
/// After `duration_s` the frequency stays at ω1 (phase continuous); before 0 it is ω0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChirpConfig {
    /// Amplitude (rad). Default 0.3.
    pub amplitude: f64,
    /// Start angular frequency ω0 (rad/s). Default 0.1.
    pub omega_start: f64,
    /// End angular frequency ω1 (rad/s). Default 10.
    pub omega_end: f64,
    /// Sweep duration T (s), > 0. Default 100.
    pub duration_s: f64,
    /// Phase at t = 0 (rad). Default 0.
    pub phase: f64,
    /// Offset (rad). Default 0.
    pub offset: f64,
}

impl Default for ChirpConfig {
    fn default() -> Self {
        Self {
            amplitude: 0.3,
            omega_start: 0.1,
            omega_end: 10.0,
            duration_s: 100.0,
            phase: 0.0,
            offset: 0.0,
        }
    }
}

/// A CSV file: columns `time, delta_d[, delta_d_dot[, delta_d_ddot]]`.
///
/// Lines that are empty or start with `#` are skipped. An optional header line names the
/// columns (`time` or `t` or `time_s`, `delta_d`, `delta_d_dot`, `delta_d_ddot`, in any order;
/// other columns are ignored); without a header the columns are positional. Fields are
/// separated by commas.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvConfig {
    /// Path of the file (relative paths are relative to the working directory).
    pub path: PathBuf,
}

/// A sine reference (analytic derivatives).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sine {
    config: SineConfig,
}

impl Sine {
    /// Validates and builds.
    pub fn new(config: SineConfig) -> Result<Self, ReferenceError> {
        finite("amplitude", config.amplitude)?;
        finite("omega", config.omega)?;
        finite("phase", config.phase)?;
        finite("offset", config.offset)?;
        Ok(Self { config })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let SineConfig {
            amplitude: a,
            omega: w,
            phase,
            offset,
        } = self.config;
        let (s, c) = (w * t + phase).sin_cos();
        Reference {
            delta_d: offset + a * s,
            delta_d_dot: a * w * c,
            delta_d_ddot: -a * w * w * s,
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

/// A ramp (see [`RampConfig`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ramp {
    config: RampConfig,
}

impl Ramp {
    /// Validates and builds.
    pub fn new(config: RampConfig) -> Result<Self, ReferenceError> {
        finite("start_s", config.start_s)?;
        finite("start_value", config.start_value)?;
        finite("slope", config.slope)?;
        if let Some(end) = config.end_s {
            finite("end_s", end)?;
            require(end >= config.start_s, "end_s", end, "must be >= start_s")?;
        }
        Ok(Self { config })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`. On [start_s, end_s) the slope is the derivative.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let c = self.config;
        let end = c.end_s.unwrap_or(f64::INFINITY);
        if t < c.start_s {
            Reference {
                delta_d: c.start_value,
                ..Reference::default()
            }
        } else if t < end {
            Reference {
                delta_d: c.start_value + c.slope * (t - c.start_s),
                delta_d_dot: c.slope,
                delta_d_ddot: 0.0,
            }
        } else {
            Reference {
                delta_d: c.start_value + c.slope * (end - c.start_s),
                ..Reference::default()
            }
        }
    }
}

/// A linear chirp (see [`ChirpConfig`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chirp {
    config: ChirpConfig,
    /// (ω1 − ω0) / T.
    beta: f64,
}

impl Chirp {
    /// Validates and builds.
    pub fn new(config: ChirpConfig) -> Result<Self, ReferenceError> {
        finite("amplitude", config.amplitude)?;
        finite("omega_start", config.omega_start)?;
        finite("omega_end", config.omega_end)?;
        positive("duration_s", config.duration_s)?;
        finite("phase", config.phase)?;
        finite("offset", config.offset)?;
        Ok(Self {
            config,
            beta: (config.omega_end - config.omega_start) / config.duration_s,
        })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let c = self.config;
        let w0 = c.omega_start;
        let big_t = c.duration_s;
        // Phase φ, instantaneous frequency φ̇ and its derivative φ̈ on the three pieces.
        let (phi, w, dw) = if t <= 0.0 {
            (c.phase + w0 * t, w0, 0.0)
        } else if t <= big_t {
            (
                c.phase + w0 * t + 0.5 * self.beta * t * t,
                w0 + self.beta * t,
                self.beta,
            )
        } else {
            let phi_t = c.phase + w0 * big_t + 0.5 * self.beta * big_t * big_t;
            (phi_t + c.omega_end * (t - big_t), c.omega_end, 0.0)
        };
        let (s, co) = phi.sin_cos();
        let a = c.amplitude;
        Reference {
            delta_d: c.offset + a * s,
            delta_d_dot: a * w * co,
            delta_d_ddot: a * (dw * co - w * w * s),
        }
    }
}

/// A tabulated reference (from CSV), linearly interpolated.
#[derive(Clone, Debug, PartialEq)]
pub struct TableReference {
    t: Vec<f64>,
    y: Vec<f64>,
    dy: Vec<f64>,
    ddy: Vec<f64>,
}

/// Nodal derivative of `y` on the grid `t` (at least two points): three-point second-order
/// formula inside, one-sided first differences at the ends.
fn nodal_derivative(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let mut d = vec![0.0; n];
    d[0] = (y[1] - y[0]) / (t[1] - t[0]);
    d[n - 1] = (y[n - 1] - y[n - 2]) / (t[n - 1] - t[n - 2]);
    for i in 1..n - 1 {
        let h0 = t[i] - t[i - 1];
        let h1 = t[i + 1] - t[i];
        d[i] = (h0 * h0 * y[i + 1] - h1 * h1 * y[i - 1] + (h1 * h1 - h0 * h0) * y[i])
            / (h0 * h1 * (h0 + h1));
    }
    d
}

impl TableReference {
    /// Builds from columns; derivatives computed when absent (see the module docs).
    /// `t` must be strictly increasing with at least two points and all values finite.
    pub fn from_columns(
        t: Vec<f64>,
        y: Vec<f64>,
        dy: Option<Vec<f64>>,
        ddy: Option<Vec<f64>>,
    ) -> Result<Self, ReferenceError> {
        let n = t.len();
        let row_err = |i: usize, message: String| ReferenceError::Csv {
            line: i + 1,
            message,
        };
        if n < 2 {
            return Err(row_err(n, format!("need at least two samples, found {n}")));
        }
        let len_ok = |v: &Option<Vec<f64>>| v.as_ref().is_none_or(|v| v.len() == n);
        if y.len() != n || !len_ok(&dy) || !len_ok(&ddy) {
            return Err(row_err(0, "columns have different lengths".into()));
        }
        for i in 1..n {
            if t[i] <= t[i - 1] {
                return Err(row_err(
                    i,
                    format!(
                        "time {} is not greater than the previous time {}",
                        t[i],
                        t[i - 1]
                    ),
                ));
            }
        }
        let dy = dy.unwrap_or_else(|| nodal_derivative(&t, &y));
        let ddy = ddy.unwrap_or_else(|| nodal_derivative(&t, &dy));
        Ok(Self { t, y, dy, ddy })
    }

    /// Parses CSV text (see [`CsvConfig`] for the format). Errors give the 1-based line.
    pub fn parse_csv(text: &str) -> Result<Self, ReferenceError> {
        // Column indices of time, δ_d, δ̇_d, δ̈_d.
        let mut cols: Option<(usize, usize, Option<usize>, Option<usize>)> = None;
        let (mut t, mut y, mut dy, mut ddy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut lines_of_rows = Vec::new();
        for (idx, raw) in text.lines().enumerate() {
            let line = idx + 1;
            let s = raw.trim();
            if s.is_empty() || s.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = s.split(',').map(str::trim).collect();
            let csv_err = |message: String| ReferenceError::Csv { line, message };
            let Some(layout) = cols else {
                if fields.iter().any(|f| f.parse::<f64>().is_err()) {
                    // A header.
                    let find = |names: &[&str]| {
                        fields
                            .iter()
                            .position(|f| names.contains(&f.to_ascii_lowercase().as_str()))
                    };
                    let tc = find(&["time", "t", "time_s"])
                        .ok_or_else(|| csv_err(format!("header `{s}` has no `time` column")))?;
                    let yc = find(&["delta_d"])
                        .ok_or_else(|| csv_err(format!("header `{s}` has no `delta_d` column")))?;
                    let dc = find(&["delta_d_dot"]);
                    let ddc = find(&["delta_d_ddot"]);
                    if ddc.is_some() && dc.is_none() {
                        return Err(csv_err(
                            "a `delta_d_ddot` column needs a `delta_d_dot` column".into(),
                        ));
                    }
                    cols = Some((tc, yc, dc, ddc));
                    continue;
                }
                let layout = match fields.len() {
                    2 => (0, 1, None, None),
                    3 => (0, 1, Some(2), None),
                    4 => (0, 1, Some(2), Some(3)),
                    k => {
                        return Err(csv_err(format!(
                            "expected 2 to 4 columns (time, delta_d[, delta_d_dot[, delta_d_ddot]]), found {k}"
                        )));
                    }
                };
                cols = Some(layout);
                // Fall through to parse this first data line with the layout.
                Self::push_row(&fields, layout, line, &mut t, &mut y, &mut dy, &mut ddy)?;
                lines_of_rows.push(line);
                continue;
            };
            Self::push_row(&fields, layout, line, &mut t, &mut y, &mut dy, &mut ddy)?;
            lines_of_rows.push(line);
        }
        let Some((_, _, dc, ddc)) = cols else {
            return Err(ReferenceError::Csv {
                line: text.lines().count().max(1),
                message: "no data rows".into(),
            });
        };
        if t.len() < 2 {
            return Err(ReferenceError::Csv {
                line: lines_of_rows.last().copied().unwrap_or(1),
                message: format!("need at least two data rows, found {}", t.len()),
            });
        }
        for i in 1..t.len() {
            if t[i] <= t[i - 1] {
                return Err(ReferenceError::Csv {
                    line: lines_of_rows[i],
                    message: format!(
                        "time {} is not greater than the previous time {}",
                        t[i],
                        t[i - 1]
                    ),
                });
            }
        }
        Self::from_columns(t, y, dc.map(|_| dy), ddc.map(|_| ddy))
    }

    #[allow(clippy::too_many_arguments)]
    fn push_row(
        fields: &[&str],
        (tc, yc, dc, ddc): (usize, usize, Option<usize>, Option<usize>),
        line: usize,
        t: &mut Vec<f64>,
        y: &mut Vec<f64>,
        dy: &mut Vec<f64>,
        ddy: &mut Vec<f64>,
    ) -> Result<(), ReferenceError> {
        let get = |col: usize, name: &str| -> Result<f64, ReferenceError> {
            let text = fields.get(col).ok_or_else(|| ReferenceError::Csv {
                line,
                message: format!(
                    "missing column {} (`{name}`): the row has {} fields",
                    col + 1,
                    fields.len()
                ),
            })?;
            let v: f64 = text.parse().map_err(|_| ReferenceError::Csv {
                line,
                message: format!("column {} (`{name}`): `{text}` is not a number", col + 1),
            })?;
            if !v.is_finite() {
                return Err(ReferenceError::Csv {
                    line,
                    message: format!("column {} (`{name}`): `{text}` is not finite", col + 1),
                });
            }
            Ok(v)
        };
        t.push(get(tc, "time")?);
        y.push(get(yc, "delta_d")?);
        if let Some(c) = dc {
            dy.push(get(c, "delta_d_dot")?);
        }
        if let Some(c) = ddc {
            ddy.push(get(c, "delta_d_ddot")?);
        }
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false (at least two samples).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// δ_d, δ̇_d, δ̈_d at `t`: linear interpolation; before the first and after the last
    /// sample the end value is held with zero derivatives.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let n = self.t.len();
        if t <= self.t[0] {
            let i = 0;
            return Reference {
                delta_d: self.y[i],
                delta_d_dot: if t == self.t[0] { self.dy[i] } else { 0.0 },
                delta_d_ddot: if t == self.t[0] { self.ddy[i] } else { 0.0 },
            };
        }
        if t >= self.t[n - 1] {
            let i = n - 1;
            return Reference {
                delta_d: self.y[i],
                delta_d_dot: if t == self.t[i] { self.dy[i] } else { 0.0 },
                delta_d_ddot: if t == self.t[i] { self.ddy[i] } else { 0.0 },
            };
        }
        // First index with t_i > t, minus one: t_{i} <= t < t_{i+1}.
        let i = self.t.partition_point(|&x| x <= t) - 1;
        let w = (t - self.t[i]) / (self.t[i + 1] - self.t[i]);
        let lerp = |v: &[f64]| v[i] + w * (v[i + 1] - v[i]);
        Reference {
            delta_d: lerp(&self.y),
            delta_d_dot: lerp(&self.dy),
            delta_d_ddot: lerp(&self.ddy),
        }
    }
}

/// A reference ready to be sampled. Build it with [`ReferenceGenerator::new`].
#[derive(Clone, Debug, PartialEq)]
pub enum ReferenceGenerator {
    /// Sine.
    Sine(Sine),
    /// Step schedule.
    Steps(StepSchedule),
    /// Ramp.
    Ramp(Ramp),
    /// Chirp.
    Chirp(Chirp),
    /// Tabulated (CSV).
    Table(TableReference),
}

impl Default for ReferenceGenerator {
    fn default() -> Self {
        Self::Sine(Sine {
            config: SineConfig::default(),
        })
    }
}

impl ReferenceGenerator {
    /// Validates the configuration and builds the generator (reads the file of a CSV
    /// reference; everything else is pure).
    pub fn new(config: &ReferenceConfig) -> Result<Self, ReferenceError> {
        Ok(match config {
            ReferenceConfig::Sine(c) => Self::Sine(Sine::new(*c)?),
            ReferenceConfig::Steps(c) => Self::Steps(StepSchedule::new(c)?),
            ReferenceConfig::Ramp(c) => Self::Ramp(Ramp::new(*c)?),
            ReferenceConfig::Chirp(c) => Self::Chirp(Chirp::new(*c)?),
            ReferenceConfig::Csv(c) => {
                let text =
                    std::fs::read_to_string(&c.path).map_err(|source| ReferenceError::Io {
                        path: c.path.clone(),
                        source,
                    })?;
                Self::Table(TableReference::parse_csv(&text)?)
            }
            ReferenceConfig::Preset { name } => Self::new(&name.config())?,
        })
    }

    /// δ_d, δ̇_d, δ̈_d at time `t` (s). Pure and allocation-free.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        match self {
            Self::Sine(r) => r.sample(t),
            Self::Steps(r) => r.sample(t),
            Self::Ramp(r) => r.sample(t),
            Self::Chirp(r) => r.sample(t),
            Self::Table(r) => r.sample(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn build(cfg: &ReferenceConfig) -> ReferenceGenerator {
        ReferenceGenerator::new(cfg).unwrap()
    }

    /// Central differences of δ_d and δ̇_d at t.
    fn finite_diff(g: &ReferenceGenerator, t: f64, h: f64) -> (f64, f64) {
        let (a, b) = (g.sample(t - h), g.sample(t + h));
        (
            (b.delta_d - a.delta_d) / (2.0 * h),
            (b.delta_d_dot - a.delta_d_dot) / (2.0 * h),
        )
    }

    #[test]
    fn default_is_paper_sine() {
        let g = build(&ReferenceConfig::default());
        let r = g.sample(1.0);
        assert!((r.delta_d - 0.3 * 0.4f64.sin()).abs() < 1e-15);
        assert!((r.delta_d_dot - 0.12 * 0.4f64.cos()).abs() < 1e-15);
        assert!((r.delta_d_ddot + 0.048 * 0.4f64.sin()).abs() < 1e-15);
        assert_eq!(
            build(&ReferenceConfig::Preset {
                name: ReferencePreset::Section5Sine
            }),
            g
        );
    }

    #[test]
    fn table6_preset_values() {
        let g = build(&ReferenceConfig::Preset {
            name: ReferencePreset::Table6Steps,
        });
        let at = |t| g.sample(t).delta_d;
        assert_eq!(at(0.0), 0.0);
        assert_eq!(at(52.999), 0.0);
        assert_eq!(at(53.0), -0.3);
        assert_eq!(at(100.0), -0.3);
        assert_eq!(at(124.0), 0.0);
        assert_eq!(at(233.5), 0.3);
        assert_eq!(at(304.0), 0.0);
        assert_eq!(at(1000.0), 0.0);
        assert_eq!(g.sample(60.0).delta_d_dot, 0.0);
        let ReferenceGenerator::Steps(s) = &g else {
            panic!()
        };
        let sw: Vec<_> = s.switches().collect();
        assert_eq!(
            sw,
            vec![
                (53.0, 0.0, -0.3),
                (124.0, -0.3, 0.0),
                (233.0, 0.0, 0.3),
                (304.0, 0.3, 0.0)
            ]
        );
    }

    #[test]
    fn toml_variants() {
        let parse = |s: &str| toml::from_str::<ReferenceConfig>(s);
        assert_eq!(
            parse("kind = \"sine\"").unwrap(),
            ReferenceConfig::default()
        );
        let c = parse("kind = \"sine\"\namplitude = 0.1\nomega = 2.0").unwrap();
        assert_eq!(
            c,
            ReferenceConfig::Sine(SineConfig {
                amplitude: 0.1,
                omega: 2.0,
                ..SineConfig::default()
            })
        );
        let c = parse(
            "kind = \"steps\"\ninitial = 0.1\nsteps = [[1.0, 0.2], [2.5, -0.2]]\ntransition = { kind = \"rate_limit\", rate = 0.5 }",
        )
        .unwrap();
        let ReferenceConfig::Steps(s) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(s.steps, vec![(1.0, 0.2), (2.5, -0.2)]);
        assert_eq!(s.transition, Transition::RateLimit { rate: 0.5 });
        // TOML integers are accepted where floats are expected.
        let c = parse("kind = \"steps\"\nsteps = [[53, -0.3], [124, 0]]").unwrap();
        let ReferenceConfig::Steps(s) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(s.steps, vec![(53.0, -0.3), (124.0, 0.0)]);
        let c = parse("kind = \"preset\"\nname = \"table6_steps\"").unwrap();
        assert_eq!(
            c,
            ReferenceConfig::Preset {
                name: ReferencePreset::Table6Steps
            }
        );
        assert!(matches!(
            parse("kind = \"ramp\"\nslope = 1.0\nend_s = 3.0").unwrap(),
            ReferenceConfig::Ramp(_)
        ));
        assert!(matches!(
            parse("kind = \"chirp\"\nomega_end = 5.0").unwrap(),
            ReferenceConfig::Chirp(_)
        ));
        assert!(matches!(
            parse("kind = \"csv\"\npath = \"a.csv\"").unwrap(),
            ReferenceConfig::Csv(_)
        ));
        assert!(parse("kind = \"sine\"\namplitud = 0.1").is_err());
        assert!(parse("kind = \"triangle\"").is_err());
        // Round trip through TOML.
        let text = toml::to_string(&ReferenceConfig::Steps(StepsConfig::table6())).unwrap();
        assert_eq!(
            parse(&text).unwrap(),
            ReferenceConfig::Steps(StepsConfig::table6())
        );
    }

    #[test]
    fn invalid_configs_name_field_and_value() {
        let err = |c: ReferenceConfig| ReferenceGenerator::new(&c).unwrap_err().to_string();
        let m = err(ReferenceConfig::Sine(SineConfig {
            omega: f64::NAN,
            ..SineConfig::default()
        }));
        assert!(m.contains("omega = NaN"), "{m}");
        let m = err(ReferenceConfig::Chirp(ChirpConfig {
            duration_s: 0.0,
            ..ChirpConfig::default()
        }));
        assert!(m.contains("duration_s = 0"), "{m}");
        let m = err(ReferenceConfig::Steps(StepsConfig {
            steps: vec![(1.0, 0.1), (1.0, 0.2)],
            ..StepsConfig::default()
        }));
        assert!(
            m.contains("steps[1] = [1, 0.2]") && m.contains("increasing"),
            "{m}"
        );
        let m = err(ReferenceConfig::Steps(StepsConfig {
            transition: Transition::RateLimit { rate: -1.0 },
            ..StepsConfig::default()
        }));
        assert!(m.contains("transition.rate = -1"), "{m}");
        let m = err(ReferenceConfig::Ramp(RampConfig {
            start_s: 2.0,
            end_s: Some(1.0),
            ..RampConfig::default()
        }));
        assert!(m.contains("end_s = 1"), "{m}");
        let m = err(ReferenceConfig::Csv(CsvConfig {
            path: "/nonexistent/ref.csv".into(),
        }));
        assert!(m.contains("/nonexistent/ref.csv"), "{m}");
    }

    #[test]
    fn rate_limited_steps() {
        let g = build(&ReferenceConfig::Steps(StepsConfig {
            initial: 0.0,
            steps: vec![(1.0, 1.0), (1.5, 0.0)],
            transition: Transition::RateLimit { rate: 1.0 },
        }));
        assert_eq!(g.sample(1.25).delta_d, 0.25);
        assert_eq!(g.sample(1.25).delta_d_dot, 1.0);
        // Interrupted at 1.5 at position 0.5, back to 0 in 0.5 s.
        assert!((g.sample(1.75).delta_d - 0.25).abs() < 1e-15);
        assert_eq!(g.sample(1.75).delta_d_dot, -1.0);
        assert_eq!(g.sample(2.0).delta_d, 0.0);
        assert_eq!(g.sample(3.0).delta_d_dot, 0.0);
    }

    #[test]
    fn smoothstep_ends_and_midpoint() {
        let g = build(&ReferenceConfig::Steps(StepsConfig {
            initial: 0.0,
            steps: vec![(1.0, 0.3)],
            transition: Transition::Smoothstep { duration_s: 2.0 },
        }));
        assert_eq!(g.sample(1.0).delta_d, 0.0);
        assert!((g.sample(2.0).delta_d - 0.15).abs() < 1e-15);
        assert_eq!(g.sample(3.0).delta_d, 0.3);
        assert!(g.sample(1.0).delta_d_dot.abs() < 1e-15);
        assert!(g.sample(2.9999999).delta_d_dot.abs() < 1e-9);
        // Peak velocity of the quintic: 1.875 Δ / T.
        assert!((g.sample(2.0).delta_d_dot - 1.875 * 0.3 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn ramp_pieces() {
        let g = build(&ReferenceConfig::Ramp(RampConfig {
            start_s: 1.0,
            start_value: 0.1,
            slope: 0.2,
            end_s: Some(2.0),
        }));
        assert_eq!(g.sample(0.0).delta_d, 0.1);
        assert!((g.sample(1.5).delta_d - 0.2).abs() < 1e-15);
        assert_eq!(g.sample(1.5).delta_d_dot, 0.2);
        assert!((g.sample(5.0).delta_d - 0.3).abs() < 1e-15);
        assert_eq!(g.sample(5.0).delta_d_dot, 0.0);
    }

    #[test]
    fn chirp_instantaneous_frequency() {
        let c = ChirpConfig {
            amplitude: 1.0,
            omega_start: 1.0,
            omega_end: 3.0,
            duration_s: 10.0,
            phase: 0.0,
            offset: 0.0,
        };
        let g = build(&ReferenceConfig::Chirp(c));
        // Phase at T = ω0 T + (ω1 − ω0) T / 2 = 10 + 10 = 20; after that ω1.
        assert!((g.sample(10.0).delta_d - 20f64.sin()).abs() < 1e-12);
        assert!((g.sample(11.0).delta_d - 23f64.sin()).abs() < 1e-12);
        assert!((g.sample(11.0).delta_d_dot - 3.0 * 23f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn csv_with_header_and_derivatives() {
        let text = "# a comment\ntime, delta_d, delta_d_dot\n0, 0, 1\n1, 1, 1\n\n2, 2, 1\n";
        let t = TableReference::parse_csv(text).unwrap();
        assert_eq!(t.len(), 3);
        let r = t.sample(1.5);
        assert_eq!(r.delta_d, 1.5);
        assert_eq!(r.delta_d_dot, 1.0);
        assert_eq!(r.delta_d_ddot, 0.0);
        // Held outside.
        assert_eq!(
            t.sample(5.0),
            Reference {
                delta_d: 2.0,
                ..Reference::default()
            }
        );
        assert_eq!(
            t.sample(-5.0),
            Reference {
                delta_d: 0.0,
                ..Reference::default()
            }
        );
        // Columns in another order, extra column ignored.
        let t = TableReference::parse_csv("delta_d,extra,t\n1,9,0\n3,9,1\n").unwrap();
        assert_eq!(t.sample(0.5).delta_d, 2.0);
        assert_eq!(t.sample(0.5).delta_d_dot, 2.0);
    }

    #[test]
    fn csv_errors_have_line_numbers() {
        let err = |s: &str| TableReference::parse_csv(s).unwrap_err().to_string();
        let m = err("0,0\n1,abc\n");
        assert!(m.contains("line 2") && m.contains("abc"), "{m}");
        let m = err("# c\n0,0\n1,1\n1,2\n");
        assert!(m.contains("line 4") && m.contains("not greater"), "{m}");
        let m = err("0,0,0,0,0\n");
        assert!(m.contains("line 1") && m.contains("found 5"), "{m}");
        let m = err("0,0\n1\n");
        assert!(
            m.contains("line 2") && m.contains("missing column 2"),
            "{m}"
        );
        let m = err("time,angle\n0,0\n");
        assert!(m.contains("line 1") && m.contains("delta_d"), "{m}");
        let m = err("0,0\n");
        assert!(m.contains("at least two"), "{m}");
        let m = err("");
        assert!(m.contains("no data rows"), "{m}");
        let m = err("0,0\n1,inf\n");
        assert!(m.contains("line 2") && m.contains("not finite"), "{m}");
    }

    #[test]
    fn csv_from_file() {
        let path = std::env::temp_dir().join(format!("sbw-ref-{}.csv", std::process::id()));
        std::fs::write(&path, "0,0\n1,0.5\n").unwrap();
        let g = build(&ReferenceConfig::Csv(CsvConfig { path: path.clone() }));
        std::fs::remove_file(&path).unwrap();
        assert_eq!(g.sample(0.5).delta_d, 0.25);
    }

    #[test]
    fn csv_numerical_derivatives_of_a_sampled_sine() {
        // Non-uniform grid: the three-point formula is second-order on it.
        let mut text = String::new();
        let mut t: f64 = 0.0;
        let mut k = 0;
        while t < 20.0 {
            text.push_str(&format!("{t},{}\n", 0.3 * (0.4 * t).sin()));
            t += if k % 2 == 0 { 0.01 } else { 0.017 };
            k += 1;
        }
        let tab = TableReference::parse_csv(&text).unwrap();
        let sine = Sine::new(SineConfig::default()).unwrap();
        for &tt in &[1.0, 5.003, 12.34, 19.0] {
            let (a, b) = (tab.sample(tt), sine.sample(tt));
            assert!((a.delta_d - b.delta_d).abs() < 1e-5, "{tt}");
            assert!((a.delta_d_dot - b.delta_d_dot).abs() < 1e-4, "{tt}");
            assert!(
                (a.delta_d_ddot - b.delta_d_ddot).abs() < 1e-3,
                "{tt}: {} vs {}",
                a.delta_d_ddot,
                b.delta_d_ddot
            );
        }
    }

    proptest! {
        #[test]
        fn sine_derivatives_match_finite_differences(a in -1.0f64..1.0, w in 0.01f64..20.0, p in -3.0f64..3.0, o in -1.0f64..1.0, t in 0.0f64..100.0) {
            let g = build(&ReferenceConfig::Sine(SineConfig { amplitude: a, omega: w, phase: p, offset: o }));
            let h = 1e-5 / w.max(1.0);
            let (d1, d2) = finite_diff(&g, t, h);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6 * (1.0 + w * w));
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-5 * (1.0 + w * w * w));
        }

        #[test]
        fn chirp_derivatives_match_finite_differences(w0 in 0.01f64..5.0, w1 in 0.01f64..5.0, big_t in 1.0f64..50.0, t in -10.0f64..80.0) {
            let g = build(&ReferenceConfig::Chirp(ChirpConfig { amplitude: 0.3, omega_start: w0, omega_end: w1, duration_s: big_t, phase: 0.2, offset: 0.0 }));
            // Stay away from the kinks at 0 and T where δ̈_d jumps.
            prop_assume!(t.abs() > 1e-3 && (t - big_t).abs() > 1e-3);
            let (d1, d2) = finite_diff(&g, t, 1e-6);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6, "{} {}", d1, r.delta_d_dot);
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-4, "{} {}", d2, r.delta_d_ddot);
        }

        #[test]
        fn smoothstep_derivatives_match_finite_differences(from in -1.0f64..1.0, to in -1.0f64..1.0, d in 0.1f64..5.0, frac in 0.001f64..0.999) {
            let g = build(&ReferenceConfig::Steps(StepsConfig { initial: from, steps: vec![(2.0, to)], transition: Transition::Smoothstep { duration_s: d } }));
            let t = 2.0 + frac * d;
            let h = 1e-6 * d;
            let (d1, d2) = finite_diff(&g, t, h);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6 * (1.0 + 1.0 / (d * d)));
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-4 * (1.0 + 1.0 / (d * d * d)));
        }

        #[test]
        fn rate_limit_never_exceeds_rate(steps in proptest::collection::vec((0.1f64..5.0, -1.0f64..1.0), 1..10), rate in 0.1f64..3.0, t in 0.0f64..60.0) {
            let mut time = 0.0;
            let steps: Vec<(f64, f64)> = steps.into_iter().map(|(dt, v)| { time += dt; (time, v) }).collect();
            let g = build(&ReferenceConfig::Steps(StepsConfig { initial: 0.0, steps, transition: Transition::RateLimit { rate } }));
            let h = 1e-4;
            let (a, b) = (g.sample(t), g.sample(t + h));
            prop_assert!((b.delta_d - a.delta_d).abs() <= rate * h * (1.0 + 1e-9));
            prop_assert!(a.delta_d_dot.abs() <= rate);
        }

        #[test]
        fn csv_interpolation_is_between_neighbours(ys in proptest::collection::vec(-1.0f64..1.0, 2..30), frac in 0.0f64..1.0) {
            let text: String = ys.iter().enumerate().map(|(i, y)| format!("{},{}\n", i as f64 * 0.5, y)).collect();
            let tab = TableReference::parse_csv(&text).unwrap();
            let t = frac * 0.5 * (ys.len() - 1) as f64;
            let i = ((t / 0.5).floor() as usize).min(ys.len() - 2);
            let v = tab.sample(t).delta_d;
            prop_assert!(v >= ys[i].min(ys[i + 1]) - 1e-12 && v <= ys[i].max(ys[i + 1]) + 1e-12);
        }
    }
}
