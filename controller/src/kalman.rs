//! Measurement filters for the steering angle: the scalar Kalman filter of Section 6 and a
//! wrapper, [`Filtered`], that filters the measured angle before any [`Controller`] sees it.
//!
//! Section 6 processes the angle signal with a Kalman filter whose parameters are
//! `x0 = 0, P0 = 15, A = 1, B = 0, C = 1, D = 0, Q = 0.04, R = 15`: a random-walk model of the
//! angle observed directly. The paper does not say at which rate the filter runs; here it runs
//! once per control step (period `Ts` of the wrapped controller), which is the only rate the
//! controller has. Note that the filter's bandwidth therefore depends on `Ts`: with the default
//! Q and R the steady-state gain is about 0.050 per sample (see
//! [`ScalarKalman::steady_state_gain`]), i.e. a time constant of about 20 samples.

use sbw_config::{FieldError, finite, non_negative, positive, require};
use serde::{Deserialize, Serialize};

use crate::{ControlInput, ControlOutput, Controller};

/// Parameters of the scalar Kalman filter (the state-space model x_{k+1} = A x_k + B u_k + w,
/// z_k = C x_k + D u_k + v, with Var w = Q and Var v = R). Defaults are Section 6's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanConfig {
    /// Initial state estimate x̂_0 (rad).
    pub x0: f64,
    /// Initial error covariance P_0.
    pub p0: f64,
    /// State transition A.
    pub a: f64,
    /// Input gain B (the paper has no input: B = 0).
    pub b: f64,
    /// Output gain C.
    pub c: f64,
    /// Feed-through D.
    pub d: f64,
    /// Process noise variance Q.
    pub q: f64,
    /// Measurement noise variance R.
    pub r: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self::section6()
    }
}

impl KalmanConfig {
    /// The filter of Section 6: x0 = 0, P0 = 15, A = 1, B = 0, C = 1, D = 0, Q = 0.04, R = 15.
    pub const fn section6() -> Self {
        Self {
            x0: 0.0,
            p0: 15.0,
            a: 1.0,
            b: 0.0,
            c: 1.0,
            d: 0.0,
            q: 0.04,
            r: 15.0,
        }
    }

    /// Rejects non-finite values, negative covariances, R ≤ 0 and C = 0 (unobservable).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, value) in [
            ("x0", self.x0),
            ("p0", self.p0),
            ("a", self.a),
            ("b", self.b),
            ("c", self.c),
            ("d", self.d),
            ("q", self.q),
            ("r", self.r),
        ] {
            finite(field, value)?;
        }
        non_negative("p0", self.p0)?;
        non_negative("q", self.q)?;
        positive("r", self.r)?;
        require(
            self.c != 0.0,
            "c",
            self.c,
            "C = 0 makes the state unobservable",
        )
    }
}

/// Scalar Kalman filter (predict, then correct, once per sample). Allocation-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarKalman {
    config: KalmanConfig,
    /// Posterior estimate x̂_{k|k}.
    x: f64,
    /// Posterior covariance P_{k|k}.
    p: f64,
    /// Gain used in the last update.
    gain: f64,
}

impl ScalarKalman {
    /// Builds a filter after validating the configuration.
    pub fn new(config: KalmanConfig) -> Result<Self, FieldError> {
        config.validate()?;
        Ok(Self {
            config,
            x: config.x0,
            p: config.p0,
            gain: 0.0,
        })
    }

    /// The filter of Section 6.
    pub fn section6() -> Self {
        let config = KalmanConfig::section6();
        Self {
            config,
            x: config.x0,
            p: config.p0,
            gain: 0.0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &KalmanConfig {
        &self.config
    }

    /// One sample: predict with input `u` (0 in the paper), correct with measurement `z`, and
    /// return the filtered output ŷ = C x̂_{k|k} + D u.
    ///
    /// Predict: x̂⁻ = A x̂ + B u, P⁻ = A² P + Q. Correct: K = P⁻ C / (C² P⁻ + R),
    /// x̂ = x̂⁻ + K (z − C x̂⁻ − D u), P = (1 − K C) P⁻.
    #[inline]
    pub fn update(&mut self, z: f64, u: f64) -> f64 {
        self.predict(u);
        self.correct(z, u);
        self.output(u)
    }

    /// [`Self::update`] for a measurement that may be missing: a non-finite `z` (a failed or
    /// out-of-range reading) skips the correction, so the estimate coasts on the model and its
    /// covariance grows by Q instead of the state becoming NaN. The gain of such a sample is 0.
    #[inline]
    pub fn update_or_predict(&mut self, z: f64, u: f64) -> f64 {
        self.predict(u);
        if z.is_finite() {
            self.correct(z, u);
        } else {
            self.gain = 0.0;
        }
        self.output(u)
    }

    /// The time update: x̂⁻ = A x̂ + B u, P⁻ = A² P + Q.
    #[inline]
    fn predict(&mut self, u: f64) {
        let KalmanConfig { a, b, q, .. } = self.config;
        self.x = a * self.x + b * u;
        self.p = a * a * self.p + q;
    }

    /// The measurement update from the prior: K = P⁻ C / (C² P⁻ + R),
    /// x̂ = x̂⁻ + K (z − C x̂⁻ − D u), P = (1 − K C) P⁻.
    #[inline]
    fn correct(&mut self, z: f64, u: f64) {
        let KalmanConfig { c, d, r, .. } = self.config;
        let k = self.p * c / (c * c * self.p + r);
        self.x += k * (z - c * self.x - d * u);
        self.p *= 1.0 - k * c;
        self.gain = k;
    }

    /// The filtered output ŷ = C x̂ + D u.
    #[inline]
    fn output(&self, u: f64) -> f64 {
        self.config.c * self.x + self.config.d * u
    }

    /// Posterior estimate x̂_{k|k}.
    pub fn estimate(&self) -> f64 {
        self.x
    }

    /// Posterior covariance P_{k|k}.
    pub fn covariance(&self) -> f64 {
        self.p
    }

    /// Kalman gain of the last update (0 before the first).
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Back to x̂ = x0, P = P0.
    pub fn reset(&mut self) {
        self.x = self.config.x0;
        self.p = self.config.p0;
        self.gain = 0.0;
    }

    /// The gain the filter converges to, from the scalar discrete Riccati equation for the
    /// prior covariance M: M = A² M R / (C² M + R) + Q, i.e.
    /// C² M² + (R(1 − A²) − Q C²) M − Q R = 0, positive root; K∞ = M C / (C² M + R).
    /// With A = C = 1 this is M = (Q + √(Q² + 4 Q R)) / 2.
    pub fn steady_state_gain(config: &KalmanConfig) -> f64 {
        let KalmanConfig { a, c, q, r, .. } = *config;
        let qa = c * c;
        let qb = r * (1.0 - a * a) - q * c * c;
        let qc = -q * r;
        let m = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        m * c / (c * c * m + r)
    }
}

/// A filter applied to the measured angle before the controller sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeasurementFilterConfig {
    /// No filtering: the controller sees the raw measurement.
    #[default]
    None,
    /// The scalar Kalman filter (defaults: Section 6).
    Kalman(KalmanConfig),
    /// A first-order low-pass y_k = y_{k−1} + α (z_k − y_{k−1}), α = Ts / (T + Ts)
    /// (backward-Euler discretisation of 1 / (T s + 1)); starts at the first measurement.
    LowPass {
        /// Time constant T (s), > 0.
        time_constant: f64,
    },
}

impl MeasurementFilterConfig {
    /// Rejects invalid parameters, naming the field and the value.
    pub fn validate(&self) -> Result<(), FieldError> {
        match self {
            Self::None => Ok(()),
            Self::Kalman(k) => k.validate(),
            Self::LowPass { time_constant } => {
                positive("time_constant", *time_constant)?;
                Ok(())
            }
        }
    }
}

/// A measurement filter with its state. Build it with [`MeasurementFilter::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MeasurementFilter {
    /// Pass-through.
    None,
    /// Scalar Kalman filter.
    Kalman(ScalarKalman),
    /// First-order low-pass.
    LowPass {
        /// α = Ts / (T + Ts).
        alpha: f64,
        /// Last output (None before the first sample).
        y: Option<f64>,
    },
}

impl MeasurementFilter {
    /// Builds the filter for a sample period `ts` (s).
    pub fn new(config: &MeasurementFilterConfig, ts: f64) -> Result<Self, FieldError> {
        config.validate()?;
        positive("ts", ts)?;
        Ok(match *config {
            MeasurementFilterConfig::None => Self::None,
            MeasurementFilterConfig::Kalman(k) => Self::Kalman(ScalarKalman::new(k)?),
            MeasurementFilterConfig::LowPass { time_constant } => Self::LowPass {
                alpha: ts / (time_constant + ts),
                y: None,
            },
        })
    }

    /// Filters one measurement.
    #[inline]
    pub fn apply(&mut self, z: f64) -> f64 {
        match self {
            Self::None => z,
            Self::Kalman(k) => k.update(z, 0.0),
            Self::LowPass { alpha, y } => {
                let out = match *y {
                    None => z,
                    Some(prev) => prev + *alpha * (z - prev),
                };
                *y = Some(out);
                out
            }
        }
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        match self {
            Self::None => {}
            Self::Kalman(k) => k.reset(),
            Self::LowPass { y, .. } => *y = None,
        }
    }
}

/// Any [`Controller`] whose measured angle is first passed through a [`MeasurementFilter`].
/// The rate and friction inputs (if present) are passed through unchanged.
#[derive(Debug, Clone)]
pub struct Filtered<C: Controller> {
    inner: C,
    filter: MeasurementFilter,
    last_filtered: f64,
}

impl<C: Controller> Filtered<C> {
    /// Wraps `inner`; the filter runs at the inner controller's period.
    pub fn new(inner: C, config: &MeasurementFilterConfig) -> Result<Self, FieldError> {
        let filter = MeasurementFilter::new(config, inner.period())?;
        Ok(Self {
            inner,
            filter,
            last_filtered: 0.0,
        })
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The filter and its state.
    pub fn filter(&self) -> &MeasurementFilter {
        &self.filter
    }

    /// The filtered angle of the last step (what the inner controller saw).
    pub fn last_filtered(&self) -> f64 {
        self.last_filtered
    }
}

impl<C: Controller> Controller for Filtered<C> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn period(&self) -> f64 {
        self.inner.period()
    }

    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        let delta = self.filter.apply(input.delta);
        self.last_filtered = delta;
        let filtered = ControlInput { delta, ..*input };
        self.inner.step(&filtered)
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.last_filtered = 0.0;
        self.inner.reset();
    }

    fn theta(&self) -> &[f64] {
        self.inner.theta()
    }

    fn uses_friction_torque(&self) -> bool {
        self.inner.uses_friction_torque()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn section6_defaults() {
        let c = KalmanConfig::default();
        assert_eq!(
            (c.x0, c.p0, c.a, c.b, c.c, c.d, c.q, c.r),
            (0.0, 15.0, 1.0, 0.0, 1.0, 0.0, 0.04, 15.0)
        );
        c.validate().unwrap();
    }

    #[test]
    fn first_update_by_hand() {
        let mut k = ScalarKalman::section6();
        // P⁻ = 15.04, K = 15.04 / 30.04.
        let y = k.update(1.0, 0.0);
        let gain = 15.04 / 30.04;
        assert!((k.gain() - gain).abs() < 1e-15);
        assert!((y - gain).abs() < 1e-15);
        assert!((k.covariance() - (1.0 - gain) * 15.04).abs() < 1e-12);
    }

    #[test]
    fn toml_round_trip_and_rejects() {
        let cfg: MeasurementFilterConfig = toml::from_str("kind = \"kalman\"\nq = 0.1\n").unwrap();
        match cfg {
            MeasurementFilterConfig::Kalman(k) => {
                assert_eq!(k.q, 0.1);
                assert_eq!(k.r, 15.0);
            }
            other => panic!("wrong variant {other:?}"),
        }
        assert!(
            toml::from_str::<MeasurementFilterConfig>("kind = \"kalman\"\nqq = 0.1\n").is_err()
        );
        let bad = KalmanConfig {
            r: 0.0,
            ..KalmanConfig::default()
        };
        let msg = bad.validate().unwrap_err().to_string();
        assert!(msg.contains("r = 0"), "{msg}");
        let bad = KalmanConfig {
            q: f64::NAN,
            ..KalmanConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("q = NaN"));
        let bad = MeasurementFilterConfig::LowPass {
            time_constant: -1.0,
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("time_constant")
        );
    }

    #[test]
    fn a_missing_measurement_only_predicts() {
        let config = KalmanConfig {
            a: 0.9,
            b: 0.5,
            ..KalmanConfig::section6()
        };
        let mut k = ScalarKalman::new(config).unwrap();
        let mut same = k;
        // With a reading, update_or_predict is update, bit for bit.
        assert_eq!(k.update_or_predict(0.3, 0.2), same.update(0.3, 0.2));
        assert_eq!(k, same);
        let (x, p) = (k.estimate(), k.covariance());
        for z in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut f = k;
            let y = f.update_or_predict(z, 0.2);
            assert_eq!(f.estimate(), 0.9 * x + 0.5 * 0.2);
            assert_eq!(f.covariance(), 0.9 * 0.9 * p + 0.04);
            assert_eq!(f.gain(), 0.0);
            assert_eq!(y, f.estimate());
        }
        // The next reading corrects from the coasted prior as usual.
        let mut f = k;
        f.update_or_predict(f64::NAN, 0.0);
        let y = f.update_or_predict(0.3, 0.0);
        assert!(y.is_finite() && f.gain() > 0.0);
    }

    #[test]
    fn constant_measurement_converges() {
        let mut k = ScalarKalman::section6();
        let mut y = 0.0;
        for _ in 0..2000 {
            y = k.update(0.25, 0.0);
        }
        assert!((y - 0.25).abs() < 1e-9, "{y}");
    }

    #[test]
    fn low_pass_starts_at_first_sample_and_converges() {
        let mut f = MeasurementFilter::new(
            &MeasurementFilterConfig::LowPass {
                time_constant: 0.01,
            },
            1e-3,
        )
        .unwrap();
        assert_eq!(f.apply(0.5), 0.5);
        let mut y = 0.0;
        for _ in 0..1000 {
            y = f.apply(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9);
        f.reset();
        assert_eq!(f.apply(-2.0), -2.0);
    }

    #[test]
    fn filter_reduces_noise_variance() {
        // Deterministic pseudo-noise (LCG) around a constant: the filtered variance must be far smaller.
        let mut k = ScalarKalman::section6();
        let mut s: u64 = 12345;
        let (mut raw2, mut filt2) = (0.0, 0.0);
        let n = 20_000;
        for i in 0..n {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2;
            let y = k.update(noise, 0.0);
            if i > 1000 {
                raw2 += noise * noise;
                filt2 += y * y;
            }
        }
        assert!(filt2 < 0.1 * raw2, "filtered {filt2} raw {raw2}");
    }

    proptest! {
        /// The gain converges to the closed form of the scalar Riccati equation.
        #[test]
        fn steady_state_gain_formula(q in 1e-4f64..10.0, r in 1e-2f64..100.0, a in 0.5f64..1.0, p0 in 0.0f64..100.0) {
            let cfg = KalmanConfig { q, r, a, p0, ..KalmanConfig::default() };
            let mut k = ScalarKalman::new(cfg).unwrap();
            for _ in 0..20_000 {
                k.update(0.0, 0.0);
            }
            let expected = ScalarKalman::steady_state_gain(&cfg);
            prop_assert!((k.gain() - expected).abs() <= 1e-9 * expected.max(1e-12) + 1e-12,
                "gain {} expected {}", k.gain(), expected);
            if a == 1.0 {
                let m = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
                prop_assert!((expected - m / (m + r)).abs() < 1e-12);
            }
        }

        /// The posterior covariance stays positive and below the prior.
        #[test]
        fn covariance_positive(zs in proptest::collection::vec(-1.0f64..1.0, 1..200)) {
            let mut k = ScalarKalman::section6();
            for z in zs {
                k.update(z, 0.0);
                prop_assert!(k.covariance() > 0.0);
                prop_assert!(k.gain() > 0.0 && k.gain() < 1.0);
            }
        }
    }
}
