//! Tracking-performance metrics, computed incrementally while a run goes.
//!
//! [`WindowedMetrics`] accumulates the tracking error e over time windows as the paper's
//! Tables 2–5 report it:
//! - **MAE** is the *maximum* absolute error max |e(i)| (the paper's definition, Section 5);
//! - **RMSE** = √(Σ e² / p);
//! - **variance** = Σ (e − ē)² / p, about the window mean ē (population variance, 1/p);
//! - **SD** = √variance.
//!
//! Windows: the first window is closed on both ends, later ones are open on the left:
//! [0, 30], (30, 60], … . Times are compared with a tolerance of 1 ns so that the rounding of
//! k·Ts does not move a sample that lies on a boundary. The paper samples e on a fixed grid;
//! with `sample_interval_s = dt` the accumulator keeps, for every grid point k·dt, the first
//! sample fed at or after it (and before the next grid point): feeding every control step at
//! Ts = 1e-4 s with dt = 1e-3 s keeps every tenth sample. The mean and variance use Welford's
//! update (stable for long runs). A window that received no sample reports zeros with
//! `samples = 0`.
//!
//! [`StepMetrics`] measures overshoot and settling time of step responses (Table 6); see
//! [`StepResponse`] for the definitions.

use sbw_config::{FieldError, finite, positive, require};
use serde::{Deserialize, Serialize};

mod step_response;
mod tolerance;

pub use step_response::{Band, StepMetrics, StepResponse, StepResult};

use tolerance::TIME_TOL;

/// Statistics of the tracking error over one window (serialised by `sbw sim --json`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowStats {
    /// Window start (s).
    pub start_s: f64,
    /// Window end (s).
    pub end_s: f64,
    /// Maximum absolute error max |e| (the paper's MAE) (rad).
    pub mae: f64,
    /// Root mean square error (rad).
    pub rmse: f64,
    /// Variance about the window mean (rad²).
    pub variance: f64,
    /// Standard deviation √variance (rad).
    pub sd: f64,
    /// Mean error ē (rad).
    pub mean: f64,
    /// Number of samples p.
    pub samples: u64,
}

/// Running statistics (Welford) of one window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Accumulator {
    n: u64,
    mean: f64,
    m2: f64,
    sum_sq: f64,
    max_abs: f64,
}

impl Accumulator {
    #[inline]
    fn push(&mut self, e: f64) {
        self.n += 1;
        let d = e - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (e - self.mean);
        self.sum_sq += e * e;
        let a = e.abs();
        if a > self.max_abs || a.is_nan() {
            self.max_abs = a;
        }
    }

    fn stats(&self, start_s: f64, end_s: f64) -> WindowStats {
        if self.n == 0 {
            return WindowStats {
                start_s,
                end_s,
                ..WindowStats::default()
            };
        }
        let n = self.n as f64;
        // m2 can round to a tiny negative value only through cancellation; clamp.
        let variance = (self.m2 / n).max(0.0);
        WindowStats {
            start_s,
            end_s,
            mae: self.max_abs,
            rmse: (self.sum_sq / n).sqrt(),
            variance,
            sd: variance.sqrt(),
            mean: self.mean,
            samples: self.n,
        }
    }
}

/// Which windows, and on which grid, the metrics are taken. Defaults: Tables 2 and 3
/// (six 30 s windows over [0, 180] s, error sampled every 1 ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Explicit windows `[start_s, end_s]`, increasing and non-overlapping. When empty,
    /// uniform windows of `window_s` cover [`start_s`, `end_s`] (the last one may be shorter).
    pub windows: Vec<(f64, f64)>,
    /// Start of the uniform windows (s).
    pub start_s: f64,
    /// End of the uniform windows (s).
    pub end_s: f64,
    /// Width of the uniform windows (s).
    pub window_s: f64,
    /// Grid on which the error is sampled (s); `None` keeps every sample fed.
    pub sample_interval_s: Option<f64>,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self::tables_2_3()
    }
}

impl MetricsConfig {
    /// Tables 2 and 3: [0, 30], (30, 60], …, (150, 180] s, every 1 ms.
    pub fn tables_2_3() -> Self {
        Self {
            windows: Vec::new(),
            start_s: 0.0,
            end_s: 180.0,
            window_s: 30.0,
            sample_interval_s: Some(1e-3),
        }
    }

    /// Table 4's cases (friction change at 100 s): [0, 100], (100, 200] s, every 1 ms.
    pub fn table4() -> Self {
        Self {
            windows: Vec::new(),
            start_s: 0.0,
            end_s: 200.0,
            window_s: 100.0,
            sample_interval_s: Some(1e-3),
        }
    }

    /// The windows this configuration stands for (validated).
    pub fn resolve_windows(&self) -> Result<Vec<(f64, f64)>, FieldError> {
        if let Some(dt) = self.sample_interval_s {
            positive("sample_interval_s", dt)?;
        }
        let windows = if self.windows.is_empty() {
            self.uniform_windows()?
        } else {
            self.windows.clone()
        };
        let mut prev_end = f64::NEG_INFINITY;
        for (index, &(start, end)) in windows.iter().enumerate() {
            // Generated windows are checked too (rounding of huge times); they come from
            // `window_s`, explicit ones are items of `windows`.
            let field = if self.windows.is_empty() {
                "window_s".to_owned()
            } else {
                format!("windows[{index}]")
            };
            let bounds = format!("[{start}, {end}]");
            require(
                start.is_finite() && end.is_finite(),
                &field,
                &bounds,
                "bounds must be finite numbers",
            )?;
            require(
                end > start,
                &field,
                &bounds,
                "end must be greater than start",
            )?;
            require(
                start >= prev_end,
                &field,
                &bounds,
                "windows must be increasing and must not overlap",
            )?;
            prev_end = end;
        }
        Ok(windows)
    }

    /// Uniform windows of `window_s` over [`start_s`, `end_s`], the last one possibly shorter.
    fn uniform_windows(&self) -> Result<Vec<(f64, f64)>, FieldError> {
        finite("start_s", self.start_s)?;
        finite("end_s", self.end_s)?;
        finite("window_s", self.window_s)?;
        require(
            self.end_s > self.start_s,
            "end_s",
            self.end_s,
            "must be greater than start_s",
        )?;
        positive("window_s", self.window_s)?;
        let count = ((self.end_s - self.start_s) / self.window_s - 1e-9)
            .ceil()
            .max(1.0);
        require(
            count <= 1e6,
            "window_s",
            self.window_s,
            "gives more than a million windows",
        )?;
        let count = count as usize;
        Ok((0..count)
            .map(|i| {
                let s = self.start_s + i as f64 * self.window_s;
                let e = if i + 1 == count {
                    self.end_s
                } else {
                    self.start_s + (i + 1) as f64 * self.window_s
                };
                (s, e)
            })
            .collect())
    }

    /// Validates (same checks as [`MetricsConfig::resolve_windows`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        self.resolve_windows().map(|_| ())
    }
}

/// All windows plus the overall statistics (over every sample that fell in some window).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsReport {
    /// One entry per window, in order.
    pub windows: Vec<WindowStats>,
    /// Over all windows together.
    pub overall: WindowStats,
}

/// Incremental, allocation-free (after construction) accumulator of per-window error
/// statistics. Feed it `(t, e)` with [`WindowedMetrics::push`], in non-decreasing time.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowedMetrics {
    windows: Vec<(f64, f64)>,
    acc: Vec<Accumulator>,
    overall: Accumulator,
    sample_interval: Option<f64>,
    /// Grid index of the last kept sample.
    last_grid: Option<i64>,
    /// Below this time no sample reaches the next grid point (a lower bound with a margin of
    /// 1 % of the interval, so the exact test decides at every boundary).
    next_grid_t: f64,
}

impl WindowedMetrics {
    /// Builds from a configuration.
    pub fn new(config: &MetricsConfig) -> Result<Self, FieldError> {
        let windows = config.resolve_windows()?;
        Ok(Self {
            acc: vec![Accumulator::default(); windows.len()],
            windows,
            overall: Accumulator::default(),
            sample_interval: config.sample_interval_s,
            last_grid: None,
            next_grid_t: f64::NEG_INFINITY,
        })
    }

    /// Uniform windows of `width` over [start, end], sampled on a grid of `sample_interval`
    /// (or every sample).
    pub fn uniform(
        start: f64,
        end: f64,
        width: f64,
        sample_interval: Option<f64>,
    ) -> Result<Self, FieldError> {
        Self::new(&MetricsConfig {
            windows: Vec::new(),
            start_s: start,
            end_s: end,
            window_s: width,
            sample_interval_s: sample_interval,
        })
    }

    /// Index of the window that holds time `t`: first closed, later open on the left.
    #[inline]
    pub fn window_of(&self, t: f64) -> Option<usize> {
        // First window whose end is at or after t.
        let i = self.windows.partition_point(|&(_, e)| e + TIME_TOL < t);
        let &(s, e) = self.windows.get(i)?;
        let inside_left = if i == 0 {
            t >= s - TIME_TOL
        } else {
            t > s + TIME_TOL
        };
        (inside_left && t <= e + TIME_TOL).then_some(i)
    }

    /// Feeds one sample of the tracking error `e` at time `t`. Returns whether it was kept
    /// (on the grid and inside a window).
    #[inline]
    pub fn push(&mut self, t: f64, e: f64) -> bool {
        if let Some(dt) = self.sample_interval {
            // Most samples fall between grid points: one comparison instead of a division.
            if t < self.next_grid_t {
                return false;
            }
            let k = ((t + 1e-6 * dt) / dt).floor() as i64;
            if self.last_grid.is_some_and(|last| k <= last) {
                return false;
            }
            self.last_grid = Some(k);
            // (k + 0.99) is exact to far better than the margin below 2⁴⁰ grid points.
            self.next_grid_t = if k.abs() < 1 << 40 {
                (k as f64 + 0.99) * dt
            } else {
                f64::NEG_INFINITY
            };
        }
        match self.window_of(t) {
            Some(i) => {
                self.acc[i].push(e);
                self.overall.push(e);
                true
            }
            None => false,
        }
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.windows.len()
    }

    /// True when there are no windows (never, once built).
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    /// Statistics of window `i`.
    pub fn window(&self, i: usize) -> Option<WindowStats> {
        let &(s, e) = self.windows.get(i)?;
        Some(self.acc[i].stats(s, e))
    }

    /// Statistics of every window, in order (no allocation).
    pub fn windows(&self) -> impl Iterator<Item = WindowStats> + '_ {
        self.windows
            .iter()
            .zip(&self.acc)
            .map(|(&(s, e), a)| a.stats(s, e))
    }

    /// Statistics over all windows together.
    pub fn overall(&self) -> WindowStats {
        let start = self.windows.first().map_or(0.0, |w| w.0);
        let end = self.windows.last().map_or(0.0, |w| w.1);
        self.overall.stats(start, end)
    }

    /// Everything, for reports.
    pub fn report(&self) -> MetricsReport {
        MetricsReport {
            windows: self.windows().collect(),
            overall: self.overall(),
        }
    }

    /// Forgets all samples.
    pub fn reset(&mut self) {
        self.acc
            .iter_mut()
            .for_each(|a| *a = Accumulator::default());
        self.overall = Accumulator::default();
        self.last_grid = None;
        self.next_grid_t = f64::NEG_INFINITY;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(samples: &[f64]) -> (f64, f64, f64, f64) {
        let n = samples.len() as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let var = samples.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
        let rmse = (samples.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let mae = samples.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        (mae, rmse, var, mean)
    }

    #[test]
    fn tables_2_3_windows_and_boundaries() {
        let m = WindowedMetrics::new(&MetricsConfig::default()).unwrap();
        assert_eq!(m.len(), 6);
        assert_eq!(m.window_of(0.0), Some(0));
        assert_eq!(m.window_of(30.0), Some(0));
        assert_eq!(
            m.window_of(30.0 + 1e-12),
            Some(0),
            "rounding of k·Ts tolerated"
        );
        assert_eq!(m.window_of(30.001), Some(1));
        assert_eq!(m.window_of(60.0), Some(1));
        assert_eq!(m.window_of(180.0), Some(5));
        assert_eq!(m.window_of(180.1), None);
        assert_eq!(m.window_of(-0.1), None);
        // 300000 · 1e-4 is not exactly 30 in floating point; it must still land in window 0.
        assert_eq!(m.window_of(300_000.0 * 1e-4), Some(0));
        assert_eq!(m.window_of(300_010.0 * 1e-4), Some(1));
    }

    #[test]
    fn grid_keeps_every_tenth_step_and_counts_per_window() {
        let mut m = WindowedMetrics::uniform(0.0, 2.0, 1.0, Some(1e-3)).unwrap();
        let mut kept = 0;
        for k in 0..=20_000u32 {
            let t = f64::from(k) * 1e-4;
            if m.push(t, 1.0) {
                kept += 1;
            }
        }
        assert_eq!(kept, 2001);
        let w: Vec<_> = m.windows().collect();
        assert_eq!(w[0].samples, 1001, "[0, 1] holds 0, 1 ms, …, 1000 ms");
        assert_eq!(w[1].samples, 1000, "(1, 2] holds 1001 ms … 2000 ms");
        assert_eq!(m.overall().samples, 2001);
    }

    #[test]
    fn grid_with_misaligned_steps_keeps_first_sample_after_each_grid_point() {
        let mut m = WindowedMetrics::uniform(0.0, 1.0, 1.0, Some(0.1)).unwrap();
        // Steps of 0.03 s: the grid points 0, 0.1, … each take the first sample after them.
        let mut kept = Vec::new();
        for k in 0..40 {
            let t = f64::from(k) * 0.03;
            if m.push(t, 0.0) {
                kept.push(k);
            }
        }
        assert_eq!(kept, vec![0, 4, 7, 10, 14, 17, 20, 24, 27, 30]);
    }

    #[test]
    fn known_values() {
        let mut m = WindowedMetrics::uniform(0.0, 4.0, 4.0, None).unwrap();
        for (t, e) in [(0.0, 1.0), (1.0, -1.0), (2.0, 3.0), (3.0, -3.0)] {
            m.push(t, e);
        }
        let s = m.overall();
        assert_eq!(s.mae, 3.0);
        assert_eq!(s.mean, 0.0);
        assert!((s.rmse - 5f64.sqrt()).abs() < 1e-15);
        assert!((s.variance - 5.0).abs() < 1e-15);
        assert!((s.sd - 5f64.sqrt()).abs() < 1e-15);
        let json = serde_json_like(&s);
        for f in ["start_s", "end_s", "mae", "rmse", "variance", "sd"] {
            assert!(json.contains(f), "{json}");
        }
    }

    /// Field names as serialised (TOML serialiser; the crate does not depend on serde_json).
    fn serde_json_like(s: &WindowStats) -> String {
        toml::to_string(s).unwrap()
    }

    #[test]
    fn empty_window_reports_zeros() {
        let m = WindowedMetrics::uniform(0.0, 60.0, 30.0, None).unwrap();
        let w = m.window(1).unwrap();
        assert_eq!(
            (w.samples, w.mae, w.rmse, w.start_s, w.end_s),
            (0, 0.0, 0.0, 30.0, 60.0)
        );
    }

    #[test]
    fn config_validation() {
        let bad = MetricsConfig {
            window_s: 0.0,
            ..MetricsConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("window_s = 0")
        );
        let bad = MetricsConfig {
            sample_interval_s: Some(f64::NAN),
            ..MetricsConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("sample_interval_s")
        );
        let bad = MetricsConfig {
            windows: vec![(0.0, 10.0), (5.0, 20.0)],
            ..MetricsConfig::default()
        };
        let e = bad.validate().unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.value.as_str()),
            ("windows[1]", "[5, 20]")
        );
        let bad = MetricsConfig {
            end_s: -1.0,
            ..MetricsConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("end_s"));
        let cfg: MetricsConfig =
            toml::from_str("windows = [[0.0, 100.0], [100.0, 200.0]]").unwrap();
        assert_eq!(WindowedMetrics::new(&cfg).unwrap().len(), 2);
        assert!(toml::from_str::<MetricsConfig>("window = 3.0").is_err());
        assert_eq!(
            WindowedMetrics::new(&MetricsConfig::table4())
                .unwrap()
                .len(),
            2
        );
        // A non-multiple range: the last window is shorter.
        let m = WindowedMetrics::uniform(0.0, 70.0, 30.0, None).unwrap();
        assert_eq!(m.window(2).unwrap().end_s, 70.0);
        assert_eq!(m.len(), 3);
    }

    #[test]
    fn step_response_definitions() {
        // A response that rises to 1.3, rings, and settles inside 2 % of a unit step.
        let mut s = StepResponse::new(1.0, 0.0, 1.0, Band::default()).unwrap();
        let ys = [
            (0.5, 0.0),
            (1.0, 0.0),
            (1.5, 0.8),
            (2.0, 1.3),
            (2.5, 0.95),
            (3.0, 1.01),
            (3.5, 0.97),
            (4.0, 1.015),
            (5.0, 1.0),
        ];
        for (t, y) in ys {
            s.push(t, y);
        }
        let r = s.result();
        assert!((r.overshoot - 0.3).abs() < 1e-12);
        assert!((r.overshoot_relative - 0.3).abs() < 1e-12);
        assert_eq!(
            r.settling_time_s,
            Some(3.0),
            "last out at 3.5 s, back in at 4.0 s"
        );
        assert_eq!(r.samples, 8);
        // Negative step: overshoot is measured downwards.
        let mut s = StepResponse::new(0.0, 0.0, -0.3, Band::Absolute { rad: 0.01 }).unwrap();
        for (t, y) in [(0.0, 0.0), (1.0, -0.45), (2.0, -0.295)] {
            s.push(t, y);
        }
        let r = s.result();
        assert!((r.overshoot - 0.15).abs() < 1e-12);
        assert_eq!(r.settling_time_s, Some(2.0));
        // Ending outside the band: not settled.
        s.push(3.0, -0.2);
        assert_eq!(s.result().settling_time_s, None);
        assert!(StepResponse::new(0.0, 0.1, 0.1, Band::default()).is_err());
        assert!(
            Band::Relative { fraction: 0.0 }
                .validate()
                .unwrap_err()
                .to_string()
                .contains("fraction")
        );
    }

    #[test]
    fn step_metrics_routes_samples_to_steps() {
        let switches = [(1.0, 0.0, 1.0), (2.0, 1.0, 1.0), (3.0, 1.0, 0.0)];
        let mut m = StepMetrics::new(switches, Band::Absolute { rad: 0.05 }).unwrap();
        assert_eq!(m.len(), 2, "the zero step is skipped");
        for k in 0..400 {
            let t = f64::from(k) * 0.01;
            // Ideal first-order response to each step, time constant 0.1 s.
            let y = if t < 1.0 {
                0.0
            } else if t < 3.0 {
                1.0 - (-(t - 1.0) / 0.1).exp()
            } else {
                (-(t - 3.0) / 0.1).exp()
            };
            m.push(t, y);
        }
        let r: Vec<_> = m.results().collect();
        // exp(−t/0.1) ≤ 0.05 for t ≥ 0.1 ln 20 = 0.2996 s; the grid gives 0.30 s.
        for step in &r {
            let ts = step.settling_time_s.unwrap();
            assert!((ts - 0.30).abs() < 1e-9, "{step:?}");
            assert_eq!(step.overshoot, 0.0);
        }
        assert_eq!(r[0].samples, 200);
    }

    proptest! {
        #[test]
        fn incremental_matches_brute_force(es in proptest::collection::vec(-1.0f64..1.0, 1..500), offset in -0.5f64..0.5) {
            let es: Vec<f64> = es.into_iter().map(|e| e * 1e-2 + offset).collect();
            let mut m = WindowedMetrics::uniform(0.0, es.len() as f64, es.len() as f64, None).unwrap();
            for (i, e) in es.iter().enumerate() {
                prop_assert!(m.push(i as f64, *e));
            }
            let s = m.overall();
            let (mae, rmse, var, mean) = brute(&es);
            prop_assert_eq!(s.mae, mae);
            prop_assert!((s.rmse - rmse).abs() <= 1e-12 * (1.0 + rmse));
            prop_assert!((s.variance - var).abs() <= 1e-12 * (1.0 + var) + 1e-15);
            prop_assert!((s.mean - mean).abs() <= 1e-12);
            // variance = SD², RMSE² = variance + mean², MAE ≥ RMSE.
            prop_assert!((s.variance - s.sd * s.sd).abs() <= 1e-12 * (1.0 + s.variance));
            prop_assert!((s.rmse * s.rmse - (s.variance + s.mean * s.mean)).abs() <= 1e-10 * (1.0 + s.rmse * s.rmse));
            prop_assert!(s.mae >= s.rmse * (1.0 - 1e-12));
            prop_assert!(s.rmse >= s.sd * (1.0 - 1e-12));
        }

        #[test]
        fn window_membership(width in 0.5f64..50.0, count in 1usize..10, t in -10.0f64..500.0) {
            let m = WindowedMetrics::uniform(0.0, width * count as f64, width, None).unwrap();
            match m.window_of(t) {
                Some(i) => {
                    let w = m.window(i).unwrap();
                    prop_assert!(t <= w.end_s + TIME_TOL);
                    if i == 0 { prop_assert!(t >= w.start_s - TIME_TOL); } else { prop_assert!(t > w.start_s); }
                }
                None => prop_assert!(t < -TIME_TOL || t > width * count as f64 + TIME_TOL),
            }
            // Every sample in [0, end] is in exactly one window.
            if (0.0..=width * count as f64).contains(&t) {
                prop_assert!(m.window_of(t).is_some());
            }
        }

        #[test]
        fn the_grid_keeps_the_first_sample_after_each_grid_point(
            steps in proptest::collection::vec(0.0f64..3.0, 1..400),
            dt in 1e-4f64..10.0,
            start in -50.0f64..50.0,
        ) {
            // Times on a step grid of dt/3 with random gaps, some landing on grid points.
            let mut t = start * dt;
            let mut m = WindowedMetrics::uniform(-1e9, 1e9, 2e9, Some(dt)).unwrap();
            let mut last: Option<i64> = None;
            for s in steps {
                t += (s.floor() / 3.0) * dt;
                let k = ((t + 1e-6 * dt) / dt).floor() as i64;
                let want = last.is_none_or(|l| k > l);
                if want {
                    last = Some(k);
                }
                prop_assert_eq!(m.push(t, 0.0), want, "t = {}", t);
            }
        }

        #[test]
        fn windows_partition_the_overall_count(es in proptest::collection::vec((0.0f64..90.0, -1.0f64..1.0), 1..300)) {
            let mut es = es;
            es.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut m = WindowedMetrics::uniform(0.0, 90.0, 30.0, None).unwrap();
            for (t, e) in &es {
                m.push(*t, *e);
            }
            let total: u64 = m.windows().map(|w| w.samples).sum();
            prop_assert_eq!(total, m.overall().samples);
            prop_assert_eq!(total, es.len() as u64);
            let max_mae = m.windows().map(|w| w.mae).fold(0.0, f64::max);
            prop_assert_eq!(max_mae, m.overall().mae);
        }
    }
}
