//! Friction models of Section 2.2 and the classic static maps, behind one trait.
//!
//! Sign convention: the friction torque τ_fric opposes motion and enters Eq. 5 with a plus sign,
//! `J_e δ̈ + B_e δ̇ + τ_fric + τ_e = k τ_sm`, so a dissipative model has `τ_fric · v ≥ 0`.
//!
//! Internal states (the LuGre / Dahl bristle deflection `z`) are *owned by the caller* and passed in
//! as a fixed-size [`FrictionState`]: integrators evaluate the models at trial states (Runge–Kutta
//! stages), recorders read the state vector, and the [`crate::Plant`] carries the bristle state across
//! friction-schedule switches, also through segments whose model has no state.
//!
//! - `model`: the [`FrictionModel`] trait, [`FrictionState`], [`FrictionStiffness`] and the
//!   helpers every model shares;
//! - `bristle`: the exact bristle update of LuGre and Dahl;
//! - [`Coulomb`], [`Viscous`], [`Stribeck`], [`LuGre`] (Eq. 6) and [`Dahl`], one module each;
//! - here: the [`Friction`] enum over all of them.

use serde::{Deserialize, Serialize};

use sbw_config::FieldError;

mod bristle;
mod model;

mod coulomb;
mod dahl;
mod lugre;
mod stribeck;
mod viscous;

pub use model::{
    FrictionModel, FrictionState, FrictionStiffness, MAX_FRICTION_STATES, StageAnchor,
};

pub use coulomb::Coulomb;
pub use dahl::Dahl;
pub use lugre::LuGre;
pub use stribeck::Stribeck;
pub use viscous::Viscous;

/// Any of the friction models (static dispatch, no allocation).
///
/// TOML: an internally tagged table, `model = "coulomb" | "viscous" | "stribeck" | "lugre" | "dahl"`
/// plus that model's fields; omitted fields take their defaults (Section 5 values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum Friction {
    /// [`Coulomb`].
    Coulomb(Coulomb),
    /// [`Viscous`].
    Viscous(Viscous),
    /// [`Stribeck`].
    Stribeck(Stribeck),
    /// [`LuGre`].
    #[serde(rename = "lugre")]
    LuGre(LuGre),
    /// [`Dahl`].
    Dahl(Dahl),
}

impl Default for Friction {
    /// LuGre with the Section 5 parameters and Environment 1's first levels (25 / 30 N·m).
    fn default() -> Self {
        Self::LuGre(LuGre::default())
    }
}

/// Calls `$body` with `$m` bound to the concrete model inside a [`Friction`].
macro_rules! with_model {
    ($f:expr, $m:ident => $body:expr) => {
        match $f {
            Friction::Coulomb($m) => $body,
            Friction::Viscous($m) => $body,
            Friction::Stribeck($m) => $body,
            Friction::LuGre($m) => $body,
            Friction::Dahl($m) => $body,
        }
    };
}
pub(crate) use with_model;

impl Friction {
    /// The model's TOML tag (`"lugre"`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Coulomb(_) => "coulomb",
            Self::Viscous(_) => "viscous",
            Self::Stribeck(_) => "stribeck",
            Self::LuGre(_) => "lugre",
            Self::Dahl(_) => "dahl",
        }
    }

    /// Validates the inner model; `field` is its TOML path, used in the error.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        with_model!(self, m => m.validate(field))
    }
}

impl FrictionModel for Friction {
    fn state_dim(&self) -> usize {
        with_model!(self, m => m.state_dim())
    }
    fn state_names(&self) -> &'static [&'static str] {
        with_model!(self, m => m.state_names())
    }
    #[inline]
    fn torque(&self, v: f64, state: &FrictionState) -> f64 {
        with_model!(self, m => m.torque(v, state))
    }
    #[inline]
    fn state_derivative(&self, v: f64, state: &FrictionState) -> FrictionState {
        with_model!(self, m => m.state_derivative(v, state))
    }
    #[inline]
    fn advance_state(&self, v: f64, state: &mut FrictionState, dt: f64) {
        with_model!(self, m => m.advance_state(v, state, dt))
    }
    #[inline]
    fn torque_and_derivative(&self, v: f64, state: &FrictionState) -> (f64, FrictionState) {
        with_model!(self, m => m.torque_and_derivative(v, state))
    }
    #[inline]
    fn advance_and_torque(&self, v: f64, state0: &FrictionState, dt: f64) -> (FrictionState, f64) {
        with_model!(self, m => m.advance_and_torque(v, state0, dt))
    }
    #[inline]
    fn torque_and_derivative_anchored(
        &self,
        v: f64,
        state: &FrictionState,
    ) -> (f64, FrictionState, StageAnchor) {
        with_model!(self, m => m.torque_and_derivative_anchored(v, state))
    }
    #[inline]
    fn torque_and_derivative_near(
        &self,
        v: f64,
        state: &FrictionState,
        anchor: &StageAnchor,
    ) -> (f64, FrictionState) {
        with_model!(self, m => m.torque_and_derivative_near(v, state, anchor))
    }
    #[inline]
    fn advance_and_torque_near(
        &self,
        v: f64,
        state0: &FrictionState,
        dt: f64,
        anchor: &StageAnchor,
    ) -> (FrictionState, f64) {
        with_model!(self, m => m.advance_and_torque_near(v, state0, dt, anchor))
    }
    fn steady_state_torque(&self, v: f64) -> f64 {
        with_model!(self, m => m.steady_state_torque(v))
    }
    fn steady_state(&self, v: f64) -> FrictionState {
        with_model!(self, m => m.steady_state(v))
    }
    fn stiffness(&self) -> FrictionStiffness {
        with_model!(self, m => m.stiffness())
    }
    fn bristle_rate_per_velocity(&self) -> f64 {
        with_model!(self, m => m.bristle_rate_per_velocity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const Z0: FrictionState = [0.0; MAX_FRICTION_STATES];

    /// Valid (fc, fs, vs) with fs ≥ fc > 0.
    fn levels() -> impl Strategy<Value = (f64, f64, f64)> {
        (0.01..300.0_f64, 0.0..50.0_f64, 1e-4..0.5_f64).prop_map(|(fc, d, vs)| (fc, fc + d, vs))
    }

    fn lugre() -> impl Strategy<Value = LuGre> {
        (levels(), 1.0..1e6_f64, 0.0..2000.0_f64, 0.0..100.0_f64).prop_map(
            |((fc, fs, vs), sigma0, sigma1, sigma2)| LuGre {
                sigma0,
                sigma1,
                sigma2,
                fc,
                fs,
                vs,
            },
        )
    }

    fn static_model() -> impl Strategy<Value = Friction> {
        prop_oneof![
            (0.0..300.0_f64, 1e-5..1e-1_f64)
                .prop_map(|(fc, width)| Friction::Coulomb(Coulomb { fc, width })),
            (0.0..100.0_f64).prop_map(|sigma2| Friction::Viscous(Viscous { sigma2 })),
            (levels(), 0.0..100.0_f64, 1e-5..1e-1_f64).prop_map(|((fc, fs, vs), sigma2, width)| {
                Friction::Stribeck(Stribeck {
                    fc,
                    fs,
                    vs,
                    sigma2,
                    width,
                })
            }),
        ]
    }

    proptest! {
        #[test]
        fn static_models_never_do_positive_work(f in static_model(), v in -10.0..10.0_f64) {
            prop_assert!(f.validate("f").is_ok());
            prop_assert!(f.torque(v, &Z0) * v >= 0.0);
            prop_assert_eq!(f.state_dim(), 0);
        }

        #[test]
        fn lugre_never_does_positive_work_in_steady_sliding(m in lugre(), v in -10.0..10.0_f64) {
            let z = m.steady_state(v);
            let tau = m.torque(v, &z);
            prop_assert!(tau * v >= 0.0);
            prop_assert!((tau - m.steady_state_torque(v)).abs() <= 1e-9 * (1.0 + tau.abs()));
        }

        #[test]
        fn dahl_never_does_positive_work_in_steady_sliding(
            sigma0 in 1.0..1e6_f64, fc in 0.01..300.0_f64, v in -10.0..10.0_f64
        ) {
            let m = Dahl { sigma0, fc };
            let tau = m.torque(v, &m.steady_state(v));
            prop_assert!(tau * v >= 0.0);
            prop_assert!((tau - fc * v.signum()).abs() <= 1e-9 * fc || v == 0.0);
        }

        /// From any bristle state within |z| ≤ F_s/σ0, sliding at constant v drives LuGre to the
        /// Stribeck curve F_c + (F_s − F_c) e^{−(v/v_s)²} + σ2 v (integrated with fine explicit steps).
        #[test]
        fn lugre_steady_state_is_the_stribeck_curve(
            m in lugre(), v in prop_oneof![-2.0..-1e-3_f64, 1e-3..2.0_f64], frac in -1.0..1.0_f64
        ) {
            let a = m.sigma0 * v.abs() / m.level(v);
            // Integrate ż = v − a z with RK4 over 40 time constants, h = 0.1/a.
            let h = 0.1 / a;
            let mut z = [frac * m.fs / m.sigma0];
            for _ in 0..400 {
                let k1 = m.state_derivative(v, &z)[0];
                let k2 = m.state_derivative(v, &[z[0] + 0.5 * h * k1])[0];
                let k3 = m.state_derivative(v, &[z[0] + 0.5 * h * k2])[0];
                let k4 = m.state_derivative(v, &[z[0] + h * k3])[0];
                z[0] += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            let stribeck = Stribeck { fc: m.fc, fs: m.fs, vs: m.vs, sigma2: m.sigma2, width: 1e-9 };
            let expected = stribeck.torque(v, &Z0);
            let got = m.torque(v, &z);
            prop_assert!((got - expected).abs() <= 1e-6 * expected.abs(), "{} vs {}", got, expected);
        }

        /// The stiff-safe bristle update is the exact solution: it matches a fine RK4 integration for
        /// moderate a·dt and keeps |z| ≤ F_s/σ0 for any dt.
        #[test]
        fn bristle_update_is_exact_and_bounded(
            m in lugre(), v in -2.0..2.0_f64, frac in -1.0..1.0_f64, dt in 0.0..10.0_f64
        ) {
            let z0 = [frac * m.fs / m.sigma0];
            let mut z = z0;
            m.advance_state(v, &mut z, dt);
            prop_assert!(z[0].abs() <= m.fs / m.sigma0 * (1.0 + 1e-12));
            let a = m.sigma0 * v.abs() / m.level(v);
            let dt_small = dt.min(3.0 / a.max(1e-12)).min(1.0);
            let mut exact = z0;
            m.advance_state(v, &mut exact, dt_small);
            let n = 2000;
            let h = dt_small / f64::from(n);
            let mut num = z0[0];
            for _ in 0..n {
                let f = |z: f64| v - a * z;
                let k1 = f(num);
                let k2 = f(num + 0.5 * h * k1);
                let k3 = f(num + 0.5 * h * k2);
                let k4 = f(num + h * k3);
                num += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            prop_assert!((exact[0] - num).abs() <= 1e-9 * m.fs / m.sigma0 + 1e-15);
        }

        #[test]
        fn combined_methods_agree_with_the_separate_ones(
            m in lugre(), v in -2.0..2.0_f64, frac in -1.0..1.0_f64, dt in 0.0..1e-2_f64
        ) {
            let z = [frac * m.fs / m.sigma0];
            let f = Friction::LuGre(m);
            let (tau, dz) = f.torque_and_derivative(v, &z);
            prop_assert_eq!(tau, f.torque(v, &z));
            prop_assert_eq!(dz, f.state_derivative(v, &z));
            let (z1, tau1) = f.advance_and_torque(v, &z, dt);
            let mut z2 = z;
            f.advance_state(v, &mut z2, dt);
            prop_assert_eq!(z1, z2);
            prop_assert_eq!(tau1, f.torque(v, &z2));
        }

        /// A stage near the substep's start velocity gets its Stribeck exponential from the
        /// anchor's within two ulp of `exp` (so the torque within a few ulp of the level); the
        /// anchor's own stage is exact, and far from it (or without one) `exp` is called.
        #[test]
        fn stages_near_the_anchor_agree_with_the_direct_evaluation(
            m in lugre(), v0 in -2.0..2.0_f64, dv in -1e-2..1e-2_f64, frac in -1.0..1.0_f64,
            dt in 0.0..1e-2_f64,
        ) {
            let z = [frac * m.fs / m.sigma0];
            let f = Friction::LuGre(m);
            let (tau0, dz0, anchor) = f.torque_and_derivative_anchored(v0, &z);
            prop_assert_eq!((tau0, dz0), f.torque_and_derivative(v0, &z));
            let v = v0 + dv;
            let r2 = |v: f64| (v * m.vs.recip()).powi(2);
            let exact = (-r2(v)).exp();
            let near = anchor.scaled_exp_near(1.0, r2(v));
            prop_assert!((near - exact).abs() <= 2.0 * f64::EPSILON * exact, "{} vs {}", near, exact);
            if (r2(v) - r2(v0)).abs() > 1e-3 {
                prop_assert_eq!(near, exact);
            }
            prop_assert_eq!(StageAnchor::NONE.scaled_exp_near(1.0, r2(v)), exact);
            let scale = m.fs + m.sigma2 * v.abs() + m.sigma1 * (v.abs() + m.sigma0 * v.abs() / m.fc);
            let (tau, dz) = f.torque_and_derivative_near(v, &z, &anchor);
            let (tau_d, dz_d) = f.torque_and_derivative(v, &z);
            prop_assert!((tau - tau_d).abs() <= 1e-14 * scale, "{} vs {}", tau, tau_d);
            prop_assert!((dz[0] - dz_d[0]).abs() <= 1e-14 * (v.abs() + m.sigma0 * v.abs() / m.fc * z[0].abs()));
            let (z1, tau1) = f.advance_and_torque_near(v, &z, dt, &anchor);
            let (z1_d, tau1_d) = f.advance_and_torque(v, &z, dt);
            prop_assert!((z1[0] - z1_d[0]).abs() <= 1e-14 * m.fs / m.sigma0, "{:?} vs {:?}", z1, z1_d);
            prop_assert!((tau1 - tau1_d).abs() <= 1e-14 * scale, "{} vs {}", tau1, tau1_d);
        }
    }

    #[test]
    fn lugre_uses_velocity_for_sigma2() {
        // At rest with no bristle deflection the torque is zero whatever the angle (Eq. 6 typo).
        let m = LuGre::default();
        assert_eq!(m.torque(0.0, &Z0), 0.0);
        let tau = m.torque(0.1, &m.steady_state(0.1));
        assert!((tau - (m.level(0.1) + 30.0 * 0.1)).abs() < 1e-12, "{tau}");
    }

    #[test]
    fn section_5_defaults() {
        let m = LuGre::default();
        assert_eq!(
            (m.sigma0, m.sigma1, m.sigma2, m.vs),
            (39_000.0, 780.0, 30.0, 0.03)
        );
        assert_eq!(Coulomb::default().width, 1e-3);
        // Coulomb is smoothed: exactly F_c tanh(v / 1e-3).
        let c = Coulomb::new(35.0);
        assert_eq!(c.torque(1e-3, &Z0), 35.0 * 1f64.tanh());
    }

    #[test]
    fn validation_rejects_bad_parameters_naming_field_and_value() {
        let e = LuGre {
            fs: 20.0,
            ..Default::default()
        }
        .validate("f")
        .unwrap_err();
        assert_eq!(e.to_string(), "f.fs = 20: must not be below fc = 25");
        let e = LuGre {
            sigma1: -1.0,
            ..Default::default()
        }
        .validate("f")
        .unwrap_err();
        assert_eq!(e.to_string(), "f.sigma1 = -1: must not be negative");
        let e = LuGre {
            sigma0: f64::NAN,
            ..Default::default()
        }
        .validate("f")
        .unwrap_err();
        assert_eq!(e.to_string(), "f.sigma0 = NaN: must be a finite number");
        assert!(
            Coulomb {
                fc: 1.0,
                width: 0.0
            }
            .validate("f")
            .is_err()
        );
        assert!(
            Coulomb {
                fc: -1.0,
                width: 1e-3
            }
            .validate("f")
            .is_err()
        );
        assert!(Viscous { sigma2: -0.1 }.validate("f").is_err());
        assert!(
            Stribeck {
                fs: 1.0,
                ..Default::default()
            }
            .validate("f")
            .is_err()
        );
        assert!(
            Stribeck {
                vs: 0.0,
                ..Default::default()
            }
            .validate("f")
            .is_err()
        );
        assert!(
            Dahl {
                fc: 0.0,
                ..Default::default()
            }
            .validate("f")
            .is_err()
        );
        for f in [
            Friction::Coulomb(Coulomb::default()),
            Friction::Viscous(Viscous::default()),
            Friction::Stribeck(Stribeck::default()),
            Friction::LuGre(LuGre::default()),
            Friction::Dahl(Dahl::default()),
        ] {
            f.validate("f").unwrap();
            assert_eq!(f.state_names().len(), f.state_dim());
        }
    }
}
