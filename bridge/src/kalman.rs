//! Angle signal conditioning: the scalar Kalman filter of Section 6
//! (x₀ = 0, P₀ = 15, A = 1, B = 0, C = 1, D = 0, Q = 0.04, R = 15).
//!
//! Model x_{k+1} = A x_k + B u_k + w, y_k = C x_k + D u_k + v, w ~ N(0, Q), v ~ N(0, R). The
//! bench has no input to the filter (B = D = 0), so only A, C, Q, R are kept. Each step is a
//! predict followed by an update with the new measurement (the paper does not say which comes
//! first; predict-then-update from x₀, P₀ is the textbook order and what the controller crate's
//! filter does). Written here again because the bridge must not depend on the controller.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Parameters; the defaults are Section 6's.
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
    /// Rejects non-finite values, negative variances, C = 0 and R = 0 with P₀ = Q = 0.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        ConfigError::finite(&format!("{field}.x0"), self.x0)?;
        ConfigError::non_negative(&format!("{field}.p0"), self.p0)?;
        ConfigError::finite(&format!("{field}.a"), self.a)?;
        ConfigError::finite(&format!("{field}.c"), self.c)?;
        if self.c == 0.0 {
            return Err(ConfigError::invalid(
                &format!("{field}.c"),
                self.c,
                "must not be 0",
            ));
        }
        ConfigError::non_negative(&format!("{field}.q"), self.q)?;
        ConfigError::positive(&format!("{field}.r"), self.r)?;
        Ok(())
    }
}

/// The filter state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarKalman {
    config: KalmanConfig,
    x: f64,
    p: f64,
}

impl ScalarKalman {
    /// A filter at (x₀, P₀). Validates the configuration.
    pub fn new(config: KalmanConfig) -> Result<Self, ConfigError> {
        config.validate("kalman")?;
        Ok(Self {
            config,
            x: config.x0,
            p: config.p0,
        })
    }

    /// Back to (x₀, P₀).
    pub fn reset(&mut self) {
        self.x = self.config.x0;
        self.p = self.config.p0;
    }

    /// Predict, then update with measurement `y`; returns the estimate of C x (the filtered
    /// angle). A non-finite `y` skips the update (prediction only).
    pub fn step(&mut self, y: f64) -> f64 {
        let KalmanConfig {
            enabled,
            a,
            c,
            q,
            r,
            ..
        } = self.config;
        if !enabled {
            return y;
        }
        self.x *= a;
        self.p = a * self.p * a + q;
        if y.is_finite() {
            let k = self.p * c / (c * self.p * c + r);
            self.x += k * (y - c * self.x);
            self.p *= 1.0 - k * c;
        }
        c * self.x
    }

    /// Current estimate x̂.
    pub fn estimate(&self) -> f64 {
        self.x
    }

    /// Current error variance P.
    pub fn variance(&self) -> f64 {
        self.p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn first_step_by_hand() {
        // P⁻ = 15 + 0.04, K = P⁻/(P⁻ + 15), x = K·y.
        let mut f = ScalarKalman::new(KalmanConfig::default()).unwrap();
        let y = 0.3;
        let pm = 15.04;
        let k = pm / (pm + 15.0);
        assert!((f.step(y) - k * y).abs() < 1e-15);
        assert!((f.variance() - (1.0 - k) * pm).abs() < 1e-12);
    }

    #[test]
    fn steady_gain_and_constant_input() {
        // Steady state P⁻ = (Q + sqrt(Q² + 4QR))/2 and the estimate converges to a constant input.
        let mut f = ScalarKalman::new(KalmanConfig::default()).unwrap();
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
        let mut f = ScalarKalman::new(KalmanConfig {
            enabled: false,
            ..KalmanConfig::default()
        })
        .unwrap();
        assert_eq!(f.step(0.7), 0.7);
        let mut f = ScalarKalman::new(KalmanConfig::default()).unwrap();
        f.step(1.0);
        let x = f.estimate();
        assert_eq!(f.step(f64::NAN), x);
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
    }

    proptest! {
        /// The estimate stays within the range of x₀ and the measurements (A = C = 1: a convex
        /// combination at every step).
        #[test]
        fn estimate_within_measurement_hull(ys in proptest::collection::vec(-1.0..1.0f64, 1..200)) {
            let mut f = ScalarKalman::new(KalmanConfig::default()).unwrap();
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
