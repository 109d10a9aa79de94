//! The nested adaptive super-twisting sliding-mode controller (NASTSM) the paper compares
//! against in Section 5 (Eqs. 59–66, from its reference \[2\]).
//!
//! As printed:
//!
//! ```text
//! u     = (J0/k) [τ_fri/J0 + u_c]                                   (59)
//! u_c   = −μ |S|^½ sign(S) + v,      S = ė + λ e                     (60)
//! v̇     = −h sign(S)                                                (61)
//! ḣ     = −[ρ0 + ρ] sign(g)                                         (62)
//! ρ̇     = ω |g| if |g| > g0, else 0                                 (63)
//! g     = h − |φ̄_eq| / ς − o                                        (64)
//! φ     = h sign(S)                                                 (65)
//! φ̄̇_eq  = (φ − φ̄_eq) / ϵ                                           (66)
//! ```
//!
//! with μ = 20, λ = 2100, ρ0 = 15, ω = 10, g0 = 5, ς = 0.9, o = 1, ϵ = 1 and J0 = J_e = 5.258,
//! k = 18. Eq. 59 is incomplete as a model-based design: it has no δ̈_d, no −λė, and neither
//! the self-aligning torque nor the viscous term of Eq. 5, and h(0) is not given. Two readings
//! are offered ([`NastsmReading`]):
//!
//! - **Literal** (default): exactly Eq. 59, τ_sm = (τ_fric + J0 u_c) / k. The super-twisting
//!   integrator v has to absorb everything the law leaves out. This is the reading whose
//!   behaviour matches the paper's story (similar to AIT2FLSC before the friction change at
//!   100 s in Table 4, worse after), see `paper-notes.md`.
//! - **Completed**: a proper equivalent control plus super-twisting,
//!   τ_sm = [J0 (δ̈_d − λ ė + u_c) + B0 δ̇ + τ_fric + η tanh δ] / k, so that Ṡ = u_c + (model
//!   error) on the nominal plant.
//!
//! Signals (choices documented here and in the crate README):
//! - e = δ_f − δ_d (the crate's convention), ė = δ̇_f − δ̇_d.
//! - δ̇_f is [`ControlInput::rate`] when present; otherwise a backward difference of the
//!   measured angle, (δ_k − δ_{k−1}) / Ts, optionally low-passed with time constant
//!   `rate_filter_s` (backward Euler; default 0 = no filter, right for the paper's noise-free
//!   simulation; set it for noisy sensors). The first step uses δ̇ = 0.
//! - τ_fric is [`ControlInput::friction_torque`] (the paper assumes the friction torque is
//!   known); without it the law uses 0.
//! - h(0) = 0 by default (`h0`; the paper gives none): the adaptation finds the gain
//!   itself (h rises at ρ0 while g < 0) and settles near 5.3 on Table 4's runs. Of 0, 5, 25 and
//!   100, h(0) = 0 gives the smallest start-up error (Case 1, true friction: MAE over [0, 10] s
//!   4.4e-3 against 5.7e-3 for h(0) = 25); after about 20 s the runs coincide.
//!   ρ(0) = 0, φ̄_eq(0) = 0, v(0) = 0.
//! - The friction torque of Eq. 59 comes from [`FrictionCompensation`]: the input's true
//!   torque by default, none, or a fixed nominal Coulomb model (friction identified once).
//! - sign(0) = 0.
//!
//! Discretisation over one period [t_k, t_k + Ts] (zero-order hold): the torque is computed from
//! the states at t_k; then sign(S) is held at its sampled value and sign(g), |g| > g0 are
//! evaluated at t_k (explicit Euler for the discontinuous laws 62–63), which makes h linear
//! over the period; v is then integrated exactly (trapezoidal rule on a linear h) and the
//! first-order filter (66) exactly for a linear input φ(t) = sign(S_k) h(t) (exponential
//! formula). At Ts = 1e-4 s the adaptation time constants (ϵ = 1 s, 1/(ρ0+ρ)) are 10⁴ periods
//! or more, so the residual error is far below the chattering that the sampled sign(S) causes.

use sbw_config::{FieldError, finite, non_negative, positive, require};
use serde::{Deserialize, Serialize};

use crate::{ControlInput, ControlOutput, Controller, Diagnostics};

/// Which reading of Eq. 59 is implemented.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NastsmReading {
    /// Eq. 59 exactly as printed: τ_sm = (τ_fric + J0 u_c) / k.
    #[default]
    Literal,
    /// Model-based completion: τ_sm = [J0 (δ̈_d − λė + u_c) + B0 δ̇ + τ_fric + η tanh δ] / k.
    Completed,
}

/// Where the friction torque τ_fric of Eq. 59 comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FrictionCompensation {
    /// [`ControlInput::friction_torque`] (the true torque where a simulation offers it, as the
    /// paper assumes); 0 when the input does not carry it.
    #[default]
    Input,
    /// No friction compensation (τ_fric = 0).
    None,
    /// A fixed nominal Coulomb model F_c tanh(δ̇ / v_ε) evaluated on the law's δ̇: friction that
    /// was identified once and is not updated when the road changes.
    Coulomb {
        /// F_c (N·m), ≥ 0.
        fc: f64,
        /// Smoothing velocity v_ε (rad/s), > 0. Default 1e-3 (the plant's smoothing).
        #[serde(default = "default_velocity_scale")]
        velocity_scale: f64,
    },
}

fn default_velocity_scale() -> f64 {
    1e-3
}

/// NASTSM parameters (Section 5 defaults) and initial values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NastsmConfig {
    /// Control period Ts (s). Default 1e-4.
    pub ts: f64,
    /// Reading of Eq. 59. Default literal.
    pub reading: NastsmReading,
    /// μ of Eq. 60. Default 20.
    pub mu: f64,
    /// λ of the sliding variable S = ė + λ e. Default 2100.
    pub lambda: f64,
    /// ρ0 of Eq. 62. Default 15.
    pub rho0: f64,
    /// ω of Eq. 63. Default 10.
    pub omega: f64,
    /// g0 of Eq. 63. Default 5.
    pub g0: f64,
    /// ς of Eq. 64, in (0, 1). Default 0.9.
    pub varsigma: f64,
    /// o of Eq. 64. Default 1.
    pub o: f64,
    /// ϵ of Eq. 66 (s). Default 1.
    pub epsilon: f64,
    /// Nominal inertia J0 = J_e (kg·m²). Default 5.258.
    pub j0: f64,
    /// Transmission ratio k. Default 18.
    pub k: f64,
    /// Nominal viscous coefficient B0 = B_e (N·m·s/rad), completed reading only. Default 16.2.
    pub b0: f64,
    /// Self-aligning torque gain η (N·m), completed reading only. Default 950.
    pub eta: f64,
    /// h(0). Default 0 (not in the paper; see the module docs).
    pub h0: f64,
    /// ρ(0). Default 0.
    pub rho_init: f64,
    /// φ̄_eq(0). Default 0.
    pub phi_eq_init: f64,
    /// v(0). Default 0.
    pub v_init: f64,
    /// Time constant of the low-pass on the differenced angle when no rate is measured (s);
    /// 0 = plain backward difference. Default 0.
    pub rate_filter_s: f64,
    /// |τ_sm| ≤ limit (N·m); `None` = unlimited (the paper's). Default none.
    pub output_limit: Option<f64>,
    /// Source of τ_fric. Default: the input (true friction where available).
    pub friction: FrictionCompensation,
}

impl Default for NastsmConfig {
    fn default() -> Self {
        Self::section5()
    }
}

impl NastsmConfig {
    /// Section 5's parameters, literal reading.
    pub const fn section5() -> Self {
        Self {
            ts: 1e-4,
            reading: NastsmReading::Literal,
            mu: 20.0,
            lambda: 2100.0,
            rho0: 15.0,
            omega: 10.0,
            g0: 5.0,
            varsigma: 0.9,
            o: 1.0,
            epsilon: 1.0,
            j0: 5.258,
            k: 18.0,
            b0: 16.2,
            eta: 950.0,
            h0: 0.0,
            rho_init: 0.0,
            phi_eq_init: 0.0,
            v_init: 0.0,
            rate_filter_s: 0.0,
            output_limit: None,
            friction: FrictionCompensation::Input,
        }
    }

    /// Rejects non-finite or out-of-range values, naming the field and the value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("ts", self.ts)?;
        positive("mu", self.mu)?;
        positive("lambda", self.lambda)?;
        positive("rho0", self.rho0)?;
        non_negative("omega", self.omega)?;
        non_negative("g0", self.g0)?;
        finite("varsigma", self.varsigma)?;
        require(
            self.varsigma > 0.0 && self.varsigma < 1.0,
            "varsigma",
            self.varsigma,
            "must be in (0, 1)",
        )?;
        positive("o", self.o)?;
        positive("epsilon", self.epsilon)?;
        positive("j0", self.j0)?;
        positive("k", self.k)?;
        non_negative("b0", self.b0)?;
        finite("eta", self.eta)?;
        non_negative("h0", self.h0)?;
        non_negative("rho_init", self.rho_init)?;
        finite("phi_eq_init", self.phi_eq_init)?;
        finite("v_init", self.v_init)?;
        non_negative("rate_filter_s", self.rate_filter_s)?;
        if let Some(l) = self.output_limit {
            positive("output_limit", l)?;
        }
        if let FrictionCompensation::Coulomb { fc, velocity_scale } = self.friction {
            non_negative("friction.fc", fc)?;
            positive("friction.velocity_scale", velocity_scale)?;
        }
        Ok(())
    }
}

/// The adaptive states of Eqs. 61–66 and the last sampled signals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NastsmState {
    /// Super-twisting integrator v (Eq. 61).
    pub v: f64,
    /// Adaptive gain h (Eq. 62).
    pub h: f64,
    /// ρ (Eq. 63).
    pub rho: f64,
    /// φ̄_eq, low-passed equivalent control (Eq. 66).
    pub phi_eq: f64,
    /// g of Eq. 64 at the last step.
    pub g: f64,
    /// Sliding variable S at the last step.
    pub s: f64,
    /// ė used at the last step.
    pub e_dot: f64,
    /// u_c of Eq. 60 at the last step.
    pub u_c: f64,
}

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The NASTSM controller.
#[derive(Clone, Debug)]
pub struct Nastsm {
    config: NastsmConfig,
    state: NastsmState,
    /// Previous measured angle for the rate estimate.
    previous_delta: Option<f64>,
    /// Filtered rate estimate.
    rate_estimate: f64,
    /// e^{−Ts/ϵ} for the exact filter update.
    filter_decay: f64,
}

impl Nastsm {
    /// Validates and builds.
    pub fn new(config: NastsmConfig) -> Result<Self, FieldError> {
        config.validate()?;
        let mut c = Self {
            config,
            state: NastsmState::default(),
            previous_delta: None,
            rate_estimate: 0.0,
            filter_decay: (-config.ts / config.epsilon).exp(),
        };
        c.reset();
        Ok(c)
    }

    /// The configuration.
    pub fn config(&self) -> &NastsmConfig {
        &self.config
    }

    /// The adaptive states and last signals.
    pub fn state(&self) -> &NastsmState {
        &self.state
    }

    /// δ̇_f: measured, or the (filtered) backward difference.
    #[inline]
    fn rate(&mut self, input: &ControlInput) -> f64 {
        let difference = match self.previous_delta {
            Some(prev) => (input.delta - prev) / self.config.ts,
            None => 0.0,
        };
        self.previous_delta = Some(input.delta);
        if let Some(r) = input.rate {
            // Keep the estimator warm so that a sensor dropping out does not cause a jump.
            self.rate_estimate = r;
            return r;
        }
        let tf = self.config.rate_filter_s;
        self.rate_estimate = if tf > 0.0 {
            let a = self.config.ts / (tf + self.config.ts);
            self.rate_estimate + a * (difference - self.rate_estimate)
        } else {
            difference
        };
        self.rate_estimate
    }

    /// Advances Eqs. 61–66 over one period with sign(S) = `s` (see the module docs).
    #[inline]
    fn integrate(&mut self, s: f64) {
        let c = &self.config;
        let ts = c.ts;
        let st = &mut self.state;
        let g = st.h - st.phi_eq.abs() / c.varsigma - c.o;
        st.g = g;
        let h0 = st.h;
        let h1 = h0 - ts * (c.rho0 + st.rho) * sign(g);
        if g.abs() > c.g0 {
            st.rho += ts * c.omega * g.abs();
        }
        // v̇ = −s h(t), h linear over the period.
        st.v -= s * ts * 0.5 * (h0 + h1);
        // ϵ φ̄̇ = φ − φ̄ with φ(τ) = s (h0 + a τ), a = (h1 − h0)/Ts: exact solution at τ = Ts.
        let a = s * (h1 - h0) / ts;
        let u0 = s * h0;
        let eps = c.epsilon;
        let decay = self.filter_decay;
        st.phi_eq = u0 + a * (ts - eps) + (st.phi_eq - u0 + a * eps) * decay;
        st.h = h1;
    }
}

impl Controller for Nastsm {
    fn name(&self) -> &'static str {
        "nastsm"
    }

    fn period(&self) -> f64 {
        self.config.ts
    }

    fn uses_friction_torque(&self) -> bool {
        self.config.friction == FrictionCompensation::Input
    }

    /// One step. Diagnostics: `e`, `e_hat` = [e, ė] (the sliding-mode law's own error and
    /// rate, not an observer's), `tau_c` = J0 u_c / k (the super-twisting part), `tau_r` = the
    /// model terms of the completed reading (0 in the literal one), `tau_fric_hat` = the
    /// friction torque compensated, `saturated`.
    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        let rate = self.rate(input);
        let c = self.config;
        let r = input.reference;
        let e = input.delta - r.delta_d;
        let e_dot = rate - r.delta_d_dot;
        let s_var = e_dot + c.lambda * e;
        let s = sign(s_var);
        let u_c = -c.mu * s_var.abs().sqrt() * s + self.state.v;
        let tau_fric = match c.friction {
            FrictionCompensation::Input => input.friction_torque.unwrap_or(0.0),
            FrictionCompensation::None => 0.0,
            FrictionCompensation::Coulomb { fc, velocity_scale } => {
                fc * (rate / velocity_scale).tanh()
            }
        };

        let tau_st = c.j0 * u_c / c.k;
        let tau_model = match c.reading {
            NastsmReading::Literal => 0.0,
            NastsmReading::Completed => {
                (c.j0 * (r.delta_d_ddot - c.lambda * e_dot)
                    + c.b0 * rate
                    + c.eta * input.delta.tanh())
                    / c.k
            }
        };
        let u = tau_st + tau_model + tau_fric / c.k;
        let tau = match c.output_limit {
            Some(l) => u.clamp(-l, l),
            None => u,
        };

        self.state.s = s_var;
        self.state.e_dot = e_dot;
        self.state.u_c = u_c;
        self.integrate(s);

        ControlOutput {
            tau_sm: tau,
            diagnostics: Diagnostics {
                e,
                e_hat: [e, e_dot],
                tau_c: tau_st,
                tau_r: tau_model,
                tau_fric_hat: tau_fric,
                saturated: tau != u,
                ..Diagnostics::default()
            },
        }
    }

    fn reset(&mut self) {
        let c = self.config;
        self.state = NastsmState {
            v: c.v_init,
            h: c.h0,
            rho: c.rho_init,
            phi_eq: c.phi_eq_init,
            ..NastsmState::default()
        };
        self.previous_delta = None;
        self.rate_estimate = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Reference;
    use proptest::prelude::*;

    fn input(delta: f64, rate: Option<f64>, friction: Option<f64>) -> ControlInput {
        ControlInput {
            delta,
            rate,
            friction_torque: friction,
            reference: Reference::default(),
            ..ControlInput::default()
        }
    }

    #[test]
    fn defaults_are_section5_and_toml() {
        let c = NastsmConfig::default();
        assert_eq!(
            (
                c.mu, c.lambda, c.rho0, c.omega, c.g0, c.varsigma, c.o, c.epsilon
            ),
            (20.0, 2100.0, 15.0, 10.0, 5.0, 0.9, 1.0, 1.0)
        );
        assert_eq!(
            (c.j0, c.k, c.reading),
            (5.258, 18.0, NastsmReading::Literal)
        );
        c.validate().unwrap();
        let c: NastsmConfig = toml::from_str("reading = \"completed\"\nh0 = 3.0\n").unwrap();
        assert_eq!(c.reading, NastsmReading::Completed);
        assert_eq!(c.h0, 3.0);
        assert!(toml::from_str::<NastsmConfig>("reading = \"other\"").is_err());
        assert!(toml::from_str::<NastsmConfig>("lamda = 1.0").is_err());
        let text = toml::to_string(&NastsmConfig::default()).unwrap();
        assert_eq!(
            toml::from_str::<NastsmConfig>(&text).unwrap(),
            NastsmConfig::default()
        );
    }

    #[test]
    fn validation_names_field_and_value() {
        let e = |c: NastsmConfig| c.validate().unwrap_err().to_string();
        assert!(
            e(NastsmConfig {
                varsigma: 1.0,
                ..NastsmConfig::default()
            })
            .contains("varsigma = 1")
        );
        assert!(
            e(NastsmConfig {
                mu: f64::INFINITY,
                ..NastsmConfig::default()
            })
            .contains("mu = inf")
        );
        assert!(
            e(NastsmConfig {
                h0: -1.0,
                ..NastsmConfig::default()
            })
            .contains("h0 = -1")
        );
        assert!(
            e(NastsmConfig {
                epsilon: 0.0,
                ..NastsmConfig::default()
            })
            .contains("epsilon")
        );
        assert!(
            e(NastsmConfig {
                output_limit: Some(-2.0),
                ..NastsmConfig::default()
            })
            .contains("output_limit")
        );
    }

    #[test]
    fn literal_first_step_by_hand() {
        let mut n = Nastsm::new(NastsmConfig {
            h0: 25.0,
            ..NastsmConfig::default()
        })
        .unwrap();
        // e = 1e-3, ė = 0.01 (measured rate), S = 0.01 + 2.1 = 2.11.
        let out = n.step(&input(1e-3, Some(0.01), Some(9.0)));
        let s = 0.01 + 2100.0 * 1e-3;
        let u_c = -20.0 * f64::sqrt(s);
        let expected = (9.0 + 5.258 * u_c) / 18.0;
        assert!(
            (out.tau_sm - expected).abs() < 1e-12,
            "{} vs {expected}",
            out.tau_sm
        );
        assert_eq!(out.diagnostics.tau_fric_hat, 9.0);
        assert_eq!(out.diagnostics.tau_r, 0.0);
        // Adaptation after one period: g = 25 − 0 − 1 > g0, so h falls by ρ0 Ts and ρ grows.
        let st = n.state();
        assert!((st.h - (25.0 - 15.0 * 1e-4)).abs() < 1e-12);
        assert!((st.rho - 10.0 * 24.0 * 1e-4).abs() < 1e-12);
        assert!(st.v < 0.0 && (st.v + 1e-4 * 0.5 * (25.0 + st.h)).abs() < 1e-12);
        assert!(st.phi_eq > 0.0);
    }

    #[test]
    fn completed_adds_model_terms() {
        let cfg = NastsmConfig {
            reading: NastsmReading::Completed,
            ..NastsmConfig::default()
        };
        let mut n = Nastsm::new(cfg).unwrap();
        let mut inp = input(0.2, Some(0.1), None);
        inp.reference = Reference {
            delta_d: 0.2,
            delta_d_dot: 0.1,
            delta_d_ddot: -0.4,
        };
        // e = ė = 0: S = 0, u_c = v(0) = 0; τ = [J0 δ̈_d + B0 δ̇ + η tanh δ] / k.
        let out = n.step(&inp);
        let expected = (5.258 * -0.4 + 16.2 * 0.1 + 950.0 * 0.2f64.tanh()) / 18.0;
        assert!((out.tau_sm - expected).abs() < 1e-12);
        assert_eq!(n.state().v, 0.0, "sign(0) = 0 keeps v");
    }

    #[test]
    fn rate_estimate_from_differences() {
        let mut n = Nastsm::new(NastsmConfig::default()).unwrap();
        n.step(&input(0.0, None, None));
        assert_eq!(n.state().e_dot, 0.0);
        n.step(&input(1e-4, None, None));
        assert!((n.state().e_dot - 1.0).abs() < 1e-12);
        // Low-passed variant converges to the same rate.
        let mut n = Nastsm::new(NastsmConfig {
            rate_filter_s: 1e-3,
            ..NastsmConfig::default()
        })
        .unwrap();
        for k in 0..200 {
            n.step(&input(f64::from(k) * 1e-4 * 0.5, None, None));
        }
        assert!((n.state().e_dot - 0.5).abs() < 1e-6, "{}", n.state().e_dot);
    }

    #[test]
    fn reset_restores_initial_state() {
        let mut n = Nastsm::new(NastsmConfig::default()).unwrap();
        let first = n.step(&input(0.01, None, None));
        for _ in 0..100 {
            n.step(&input(0.02, None, None));
        }
        n.reset();
        assert_eq!(n.step(&input(0.01, None, None)), first);
    }

    #[test]
    fn exact_filter_update_matches_fine_euler() {
        // Integrate Eqs. 62–66 for one period with a very fine Euler and compare.
        let cfg = NastsmConfig {
            ts: 1e-2,
            h0: 3.0,
            phi_eq_init: -0.5,
            ..NastsmConfig::default()
        };
        let mut n = Nastsm::new(cfg).unwrap();
        n.integrate(1.0);
        let (mut h, mut phi, mut v) = (3.0f64, -0.5f64, 0.0f64);
        let g = h - phi.abs() / 0.9 - 1.0;
        let m = 100_000;
        let dt = 1e-2 / f64::from(m);
        for _ in 0..m {
            let dh = -15.0 * g.signum();
            v -= h * dt;
            phi += dt * (h - phi) / 1.0;
            h += dh * dt;
        }
        let st = n.state();
        assert!((st.h - h).abs() < 1e-9);
        assert!((st.v - v).abs() < 1e-8, "{} {}", st.v, v);
        assert!((st.phi_eq - phi).abs() < 1e-7, "{} {}", st.phi_eq, phi);
    }

    proptest! {
        /// h tracks the target |φ̄_eq|/ς + o and never becomes negative from h0 ≥ 0.
        #[test]
        fn gain_stays_non_negative(signs in proptest::collection::vec(-1i8..=1, 1..2000), h0 in 0.0f64..50.0) {
            let cfg = NastsmConfig { ts: 1e-3, h0, ..NastsmConfig::default() };
            let mut n = Nastsm::new(cfg).unwrap();
            let mut h_max = h0;
            for s in signs {
                n.integrate(f64::from(s));
                let st = n.state();
                h_max = h_max.max(st.h.abs());
                prop_assert!(st.h >= -((15.0 + st.rho) * 1e-3), "h = {}", st.h);
                prop_assert!(st.rho >= 0.0);
                // φ̄_eq low-passes ±h: it never exceeds the largest |h| so far.
                prop_assert!(st.phi_eq.abs() <= h_max * (1.0 + 1e-12));
            }
        }
    }
}
