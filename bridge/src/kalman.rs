//! Angle signal conditioning: the scalar Kalman filter of Section 6
//! (x₀ = 0, P₀ = 15, A = 1, B = 0, C = 1, D = 0, Q = 0.04, R = 15).
//!
//! The filter itself is the controller crate's [`ScalarKalman`] (model
//! x_{k+1} = A x_k + B u_k + w, y_k = C x_k + D u_k + v, w ~ N(0, Q), v ~ N(0, R); predict, then
//! correct). The bench has no input to the filter (B = D = 0), so its `[bench.kalman]` section
//! keeps only A, C, Q, R, the initial x₀, P₀ and whether to filter at all. A reading that is not
//! a finite number is not a measurement: that sample only predicts.

use sbw_controller::kalman::ScalarKalman;
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// The `[bench.kalman]` section; the defaults are Section 6's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanConfig {
    /// Whether to filter at all (false: the raw reading passes). Default true.
    pub enabled: bool,
    /// x₀. Default 0.
    pub x0: f64,
    /// P₀. Default 15.
    pub p0: f64,
    /// A. Default 1.
    pub a: f64,
    /// C. Default 1.
    pub c: f64,
    /// Q, process noise variance. Default 0.04.
    pub q: f64,
    /// R, measurement noise variance. Default 15.
    pub r: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            x0: 0.0,
            p0: 15.0,
            a: 1.0,
            c: 1.0,
            q: 0.04,
            r: 15.0,
        }
    }
}

impl KalmanConfig {
    /// The filter's model: this section with B = D = 0.
    pub fn filter(&self) -> sbw_controller::kalman::KalmanConfig {
        sbw_controller::kalman::KalmanConfig {
            x0: self.x0,
            p0: self.p0,
            a: self.a,
            b: 0.0,
            c: self.c,
            d: 0.0,
            q: self.q,
            r: self.r,
        }
    }

    /// Rejects non-finite values, negative variances, C = 0 and R ≤ 0; `field` is the section's
    /// path.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        self.filter().validate().map_err(|e| e.within(field))?;
        Ok(())
    }
}

/// The bench's angle filter: the Section 6 Kalman filter, or a pass-through when disabled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleFilter {
    enabled: bool,
    kalman: ScalarKalman,
}

impl AngleFilter {
    /// A filter at (x₀, P₀). Validates the configuration (also when disabled).
    pub fn new(config: KalmanConfig) -> Result<Self, ConfigError> {
        let kalman = ScalarKalman::new(config.filter()).map_err(|e| e.within("kalman"))?;
        Ok(Self {
            enabled: config.enabled,
            kalman,
        })
    }

    /// Back to (x₀, P₀).
    pub fn reset(&mut self) {
        self.kalman.reset();
    }

    /// Predict, then correct with the reading `y`; returns the estimate of C x (the filtered
    /// angle). A non-finite `y` skips the correction (prediction only). Disabled: `y` itself.
    #[inline]
    pub fn step(&mut self, y: f64) -> f64 {
        if !self.enabled {
            return y;
        }
        self.kalman.update_or_predict(y, 0.0)
    }

    /// Current estimate x̂.
    pub fn estimate(&self) -> f64 {
        self.kalman.estimate()
    }

    /// Current error variance P.
    pub fn variance(&self) -> f64 {
        self.kalman.covariance()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn first_step_by_hand() {
        // P⁻ = 15 + 0.04, K = P⁻/(P⁻ + 15), x = K·y.
        let mut f = AngleFilter::new(KalmanConfig::default()).unwrap();
        let y = 0.3;
        let pm = 15.04;
        let k = pm / (pm + 15.0);
        assert!((f.step(y) - k * y).abs() < 1e-15);
        assert!((f.variance() - (1.0 - k) * pm).abs() < 1e-12);
    }

    #[test]
    fn steady_gain_and_constant_input() {
        // Steady state P⁻ = (Q + sqrt(Q² + 4QR))/2 and the estimate converges to a constant input.
        let mut f = AngleFilter::new(KalmanConfig::default()).unwrap();
        for _ in 0..5000 {
            f.step(0.2);
        }
        assert!((f.estimate() - 0.2).abs() < 1e-9);
        let (q, r) = (0.04f64, 15.0f64);
        let pm = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        assert!((f.variance() - pm * r / (pm + r)).abs() < 1e-9);
        f.reset();
        assert_eq!((f.estimate(), f.variance()), (0.0, 15.0));
    }

    #[test]
    fn disabled_passes_and_nan_skips_update() {
        let mut f = AngleFilter::new(KalmanConfig {
            enabled: false,
            ..KalmanConfig::default()
        })
        .unwrap();
        assert_eq!(f.step(0.7), 0.7);
        let mut f = AngleFilter::new(KalmanConfig::default()).unwrap();
        f.step(1.0);
        let x = f.estimate();
        assert_eq!(f.step(f64::NAN), x);
    }

    #[test]
    fn a_non_finite_reading_only_predicts() {
        // A ≠ 1 and C ≠ 1 tell prediction apart from holding the last estimate.
        let config = KalmanConfig {
            a: 0.5,
            c: 2.0,
            ..KalmanConfig::default()
        };
        let mut f = AngleFilter::new(config).unwrap();
        f.step(0.8);
        for y in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut g = f;
            let out = g.step(y);
            assert_eq!(g.estimate(), 0.5 * f.estimate());
            assert_eq!(g.variance(), 0.5 * 0.5 * f.variance() + 0.04);
            assert_eq!(out, 2.0 * g.estimate());
        }
        // The next reading corrects the coasted estimate towards itself.
        f.step(f64::NAN);
        let predicted = 2.0 * 0.5 * f.estimate();
        let out = f.step(0.8);
        assert!(
            (out - 0.8).abs() < (predicted - 0.8).abs(),
            "{out} {predicted}"
        );
    }

    #[test]
    fn the_bench_filter_is_the_controllers_filter() {
        // Bit for bit the Section 6 filter of the controller crate with B = D = 0.
        let config = KalmanConfig {
            a: 0.98,
            c: 1.1,
            q: 0.02,
            ..KalmanConfig::default()
        };
        let mut bench = AngleFilter::new(config).unwrap();
        let mut controller = ScalarKalman::new(config.filter()).unwrap();
        for k in 0..200 {
            let y = (f64::from(k) * 0.05).sin();
            assert_eq!(bench.step(y), controller.update(y, 0.0));
        }
    }

    #[test]
    fn validation() {
        let e = KalmanConfig {
            r: 0.0,
            ..KalmanConfig::default()
        }
        .validate("k")
        .unwrap_err()
        .to_string();
        assert!(e.contains("k.r") && e.contains("0"), "{e}");
        let e = KalmanConfig {
            q: f64::NAN,
            ..KalmanConfig::default()
        }
        .validate("k")
        .unwrap_err()
        .to_string();
        assert!(e.contains("k.q") && e.contains("NaN"), "{e}");
        assert!(
            KalmanConfig {
                c: 0.0,
                ..KalmanConfig::default()
            }
            .validate("k")
            .is_err()
        );
        assert!(toml::from_str::<KalmanConfig>("qq = 1").is_err());
        let c: KalmanConfig =
            toml::from_str("enabled = false\nx0 = 0.1\np0 = 1\na = 1\nc = 1\nq = 0.5\nr = 2")
                .unwrap();
        assert_eq!((c.enabled, c.x0, c.q, c.r), (false, 0.1, 0.5, 2.0));
    }

    proptest! {
        /// The estimate stays within the range of x₀ and the measurements (A = C = 1: a convex
        /// combination at every step).
        #[test]
        fn estimate_within_measurement_hull(ys in proptest::collection::vec(-1.0..1.0f64, 1..200)) {
            let mut f = AngleFilter::new(KalmanConfig::default()).unwrap();
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for y in ys {
                lo = lo.min(y);
                hi = hi.max(y);
                let x = f.step(y);
                prop_assert!(x >= lo - 1e-12 && x <= hi + 1e-12);
            }
        }
    }
}
