//! AIT2FLSC and AT1FLSC: the observer-based adaptive fuzzy controllers of Section 4.
//!
//! Control law (Eqs. 24-26, 35):
//! - τ̂_Δfric = ½Θᵀ(ξ_l(ê) + ξ_r(ê))                                           (Eq. 24)
//! - τ_sm = τ_c + τ_r                                                          (Eq. 25)
//! - τ_c = (δ̈_d − Kcᵀê − τ̂_Δfric) / g                                          (Eq. 26)
//! - τ_r = (ỹϖ̂² / (ϖ̂|ỹ| + σ²) + KoᵀP1ê) N(ζ),  ỹ = e1 − ê1                     (Eq. 35)
//!
//! Adaptive laws with the dead zone of Remark 3 on ζ, ϖ̂ and σ only (gate: |e| ≥ ε):
//! - ζ̇ = gate·(ỹ²ϖ̂² / (ϖ̂|ỹ| + σ²) + ỹ KoᵀP1ê)                                 (Eqs. 36, 55)
//! - Θ̇ = ½γ1 ỹ (ξ_l + ξ_r), projected onto ‖Θ‖ ≤ M when it points outward      (Eqs. 37, 40)
//! - ϖ̂̇ = gate·γ2|ỹ|,  σ̇ = −gate·γ3 σ                                       (Eqs. 38-39, 56-57)
//!
//! The dead zone is not applied to Θ: paper-notes found that doing so roughly doubles the error,
//! and Eq. 37 is printed without it.
//!
//! AT1FLSC is the same code with [`FuzzyType::Type1Upper`]: type-1 sets equal to the IT2 upper
//! membership functions, ξ_l = ξ_r = f̄/Σf̄.
//!
//! # Discretisation
//! The controller runs at period Ts and its torque is held over [t_k, t_{k+1}) (zero-order
//! hold on the output). At sample k it first integrates its own continuous-time states over
//! the elapsed period [t_{k−1}, t_k], then evaluates the law at t_k:
//! - observer: exact solution of the linear Eq. 22 with e1 linear between the two samples
//!   (first-order hold; matrix exponential precomputed, see [`crate::observer`]);
//! - Θ, ϖ̂, ζ: trapezoid of their right-hand sides at t_{k−1} and t_k; each right-hand side
//!   depends on states already known at t_k (ξ(ê_k), ỹ_k, then ϖ̂_k, σ_k), so the scheme is
//!   explicit. The dead-zone gate is sampled with the rates (a gated rate is 0);
//! - σ: exact exponential decay exp(−γ3 Ts) (half of it when only one end is gated).
//!
//! Why: the error states of the law are linear between samples, so an exact update is free
//! (one 2×2 product), and the trapezoid is second order while costing one stored rate vector:
//! one step evaluates the fuzzy system once (20 exp for the IT2 Section 5 sets). An RK4 of the
//! law would need four. The closed loop then differs from the continuous-time law (integrated
//! jointly with the plant, see [`ContinuousAit2fls`]) only by the output hold. The switch
//! points for ξ(ê_k) use the consequent order of Θ_{k−1}, which differs from Θ_k's only when
//! two consequents cross within one period.
//!
//! Non-finite measurements: a NaN or infinite δ or reference is replaced by the last valid
//! error (and δ̈_d by 0) so the states never become NaN; the step is otherwise normal.
//!
//! # Modules
//! [`config`] holds the configuration, its presets and validation and [`ConfigError`];
//! [`continuous`] the continuous-time law; `law` the parts of the law both controllers share.
//! This file holds the sampled controller, [`Ait2fls`].

pub mod config;
pub mod continuous;
mod law;

pub use config::{AdaptationRule, Ait2flsConfig, ConfigError, Discretisation};
pub use continuous::ContinuousAit2fls;

use law::Law;

use sbw_config::positive;

use crate::design::{self, DesignReport};
use crate::fuzzy::FuzzyType;
use crate::nussbaum::nussbaum;
use crate::observer::{ErrorObserver, ObserverDesign};
use crate::{ControlInput, ControlOutput, Controller, Diagnostics};

/// Whether `inputs` hold the gains of Section 5 or 6 (at any period).
fn papers_gains(inputs: &design::DesignInputs) -> bool {
    let gains = |d: design::DesignInputs| (d.kc, d.ko, d.q1, d.q2, d.l_b1);
    [Ait2flsConfig::section5(), Ait2flsConfig::section6()]
        .iter()
        .any(|p| gains(p.design_inputs(inputs.ts)) == gains(*inputs))
}

/// The design warnings, once: those the paper's own gains raise are kept as printed and only
/// noted (RUST_LOG=info shows them); every other one is a warning.
fn log_warnings(report: &DesignReport, papers_gains: bool) {
    for w in &report.warnings {
        if papers_gains && w.kind.follows_from_gains() {
            tracing::info!(
                target: "sbw_controller::ait2fls",
                "{w} (the paper's own gains, kept as printed)"
            );
        } else {
            tracing::warn!(target: "sbw_controller::ait2fls", "{w}");
        }
    }
}

/// Sampled AIT2FLSC / AT1FLSC.
#[derive(Debug, Clone)]
pub struct Ait2fls {
    config: Ait2flsConfig,
    ts: f64,
    report: DesignReport,
    law: Law,
    observer: ErrorObserver,
    theta: Vec<f64>,
    zeta: f64,
    varpi: f64,
    sigma: f64,
    /// Θ̇ at the previous and at the current sample (unprojected, for the trapezoid).
    theta_rate_prev: Vec<f64>,
    theta_rate: Vec<f64>,
    zeta_rate: f64,
    varpi_rate: f64,
    gate: bool,
    e_prev: f64,
    started: bool,
    /// exp(−γ3 Ts) and exp(−γ3 Ts / 2).
    sigma_decay: [f64; 2],
    /// The last ζ and N(ζ): inside the dead zone ζ stays, and N costs an exp and a cos.
    nussbaum_memo: (f64, f64),
}

impl Ait2fls {
    /// Validates the configuration, runs the design checks (errors reject; warnings are kept in
    /// [`Self::design_report`] and logged once through `tracing`) and allocates everything.
    pub fn new(config: Ait2flsConfig, ts: f64) -> Result<Self, ConfigError> {
        positive("ts", ts)?;
        config.validate()?;
        let inputs = config.design_inputs(ts);
        let report = design::check(&inputs)?;
        log_warnings(&report, papers_gains(&inputs));
        let law = Law::new(&config, &report)?;
        let observer = ErrorObserver::new(
            ObserverDesign {
                kc: config.kc,
                ko: config.ko,
                ts,
                hold: config.discretisation.observer,
            },
            [0.0; 2],
        )?;
        let m = config.theta0.len();
        let mut c = Ait2fls {
            ts,
            report,
            law,
            observer,
            theta: config.theta0.clone(),
            zeta: 0.0,
            varpi: 0.0,
            sigma: 0.0,
            theta_rate_prev: vec![0.0; m],
            theta_rate: vec![0.0; m],
            zeta_rate: 0.0,
            varpi_rate: 0.0,
            gate: false,
            e_prev: 0.0,
            started: false,
            sigma_decay: [
                (-config.gamma3 * ts).exp(),
                (-0.5 * config.gamma3 * ts).exp(),
            ],
            nussbaum_memo: (0.0, nussbaum(0.0)),
            config,
        };
        c.reset();
        Ok(c)
    }

    /// The configuration.
    pub fn config(&self) -> &Ait2flsConfig {
        &self.config
    }

    /// P1, KoᵀP1, poles, SPR margin, P2 and the warnings of the design checks.
    pub fn design_report(&self) -> &DesignReport {
        &self.report
    }

    /// Observer state ê.
    pub fn e_hat(&self) -> [f64; 2] {
        self.observer.state()
    }

    /// Current (ζ, ϖ̂, σ).
    pub fn robust_state(&self) -> (f64, f64, f64) {
        (self.zeta, self.varpi, self.sigma)
    }

    /// Sets (ζ, ϖ̂, σ), e.g. to exercise the Nussbaum machinery away from its initial values;
    /// ζ is clamped to ±zeta_max, ϖ̂ and σ to ≥ 0.
    pub fn set_robust_state(&mut self, zeta: f64, varpi: f64, sigma: f64) {
        self.zeta = zeta.clamp(-self.law.zeta_max, self.law.zeta_max);
        self.varpi = varpi.max(0.0);
        self.sigma = sigma.max(0.0);
    }

    /// Overwrites Θ (length must match; extra entries are ignored, missing ones kept).
    pub fn set_theta(&mut self, theta: &[f64]) {
        for (t, &v) in self.theta.iter_mut().zip(theta) {
            if v.is_finite() {
                *t = v;
            }
        }
    }

    #[inline]
    fn increment(&self, prev: f64, now: f64) -> f64 {
        increment(self.ts, self.config.discretisation.adaptation, prev, now)
    }

    /// N(ζ), from the memo when ζ has not moved.
    #[inline]
    fn nussbaum(&mut self) -> f64 {
        let (zeta, n) = self.nussbaum_memo;
        if zeta.to_bits() == self.zeta.to_bits() {
            return n;
        }
        let n = nussbaum(self.zeta);
        self.nussbaum_memo = (self.zeta, n);
        n
    }

    /// Θ̇ = ½γ1 ỹ(ξ_l + ξ_r) (Eq. 36) and, after the first step, Θ += ΔΘ with the projection
    /// of Eqs. 37/40. Returns whether the projection acted, ‖Θ‖ and ½Θᵀ(ξ_l + ξ_r) after.
    /// Two passes over the rules (rates, then the update), however many sums they feed.
    fn adapt_theta(&mut self, y: f64, first: bool) -> (bool, f64, f64) {
        let m = self.theta.len();
        let (ts, rule) = (self.ts, self.config.discretisation.adaptation);
        let (theta, xi) = (&mut self.theta[..m], &self.law.xi_sum[..m]);
        let (rate, prev) = (&mut self.theta_rate[..m], &self.theta_rate_prev[..m]);
        let (mut norm2, mut radial) = (0.0, 0.0);
        for i in 0..m {
            rate[i] = self.law.half_gamma1 * y * xi[i];
            norm2 += theta[i] * theta[i];
            radial += increment(ts, rule, prev[i], rate[i]) * theta[i];
        }
        let bound = self.law.bound;
        // Eq. 37: on (or past) the boundary and pointing outward, remove the radial part (Eq. 40).
        let project = !first && norm2 >= bound * bound && radial > 0.0;
        // The division only where the projection acts (it is far away in most runs).
        let outward = if project { radial / norm2 } else { 0.0 };
        let (mut after2, mut tau_hat) = (0.0, 0.0);
        for i in 0..m {
            if !first {
                let d = increment(ts, rule, prev[i], rate[i]);
                theta[i] += if project { d - outward * theta[i] } else { d };
            }
            after2 += theta[i] * theta[i];
            tau_hat += theta[i] * xi[i];
        }
        // A finite step can still leave the ball (curvature of the sphere, or crossing it from
        // inside): radial projection back onto ‖Θ‖ = M. Compared squared, so that the square
        // root for the telemetry stays off the branch.
        if !first && after2 > bound * bound {
            let s = bound / after2.sqrt();
            theta.iter_mut().for_each(|t| *t *= s);
            return (true, theta_norm(theta), self.law.tau_hat(theta));
        }
        (project, after2.sqrt(), 0.5 * tau_hat)
    }

    fn sigma_factor(&self, gate_prev: bool, gate_now: bool) -> f64 {
        match self.config.discretisation.adaptation {
            AdaptationRule::Trapezoidal => match (gate_prev, gate_now) {
                (true, true) => self.sigma_decay[0],
                (false, false) => 1.0,
                _ => self.sigma_decay[1],
            },
            AdaptationRule::ForwardEuler => {
                if gate_prev {
                    self.sigma_decay[0]
                } else {
                    1.0
                }
            }
        }
    }
}

impl Controller for Ait2fls {
    fn name(&self) -> &'static str {
        match self.config.fuzzy_type {
            FuzzyType::It2 => "ait2fls",
            FuzzyType::Type1Upper => "at1fls",
        }
    }

    fn period(&self) -> f64 {
        self.ts
    }

    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        let raw_e = input.delta - input.reference.delta_d;
        let e = if raw_e.is_finite() {
            raw_e
        } else if self.started {
            self.e_prev
        } else {
            0.0
        };
        let ddot_d = if input.reference.delta_d_ddot.is_finite() {
            input.reference.delta_d_ddot
        } else {
            0.0
        };
        let first = !self.started;
        if !first {
            self.observer.advance(self.e_prev, e);
        }
        let e_hat = self.observer.state();
        let y = e - e_hat[0];
        let gate = self.law.gate(e);

        // ξ(ê_k) with the consequent order of Θ_{k−1}.
        self.law.fuzzy(e_hat, &self.theta);
        let varpi_rate = if gate { self.law.gamma2 * y.abs() } else { 0.0 };
        if !first {
            self.varpi += self.increment(self.varpi_rate, varpi_rate);
            self.sigma *= self.sigma_factor(self.gate, gate);
        }
        let (projected, theta_norm, tau_hat) = self.adapt_theta(y, first);
        let robust = self.law.robust(y, e_hat, self.varpi, self.sigma);
        let zeta_rate = if gate {
            y * robust.adaptive + y * robust.linear
        } else {
            0.0
        };
        if !first {
            self.zeta = (self.zeta + self.increment(self.zeta_rate, zeta_rate))
                .clamp(-self.law.zeta_max, self.law.zeta_max);
        }
        let n = self.nussbaum();
        let tau_c = self.law.tau_c(ddot_d, e_hat, tau_hat);
        let tau_r = (robust.adaptive + robust.linear) * n;
        let mut tau = tau_c + tau_r;
        let mut saturated = false;
        if let Some(limit) = self.config.torque_limit
            && tau.abs() > limit
        {
            tau = limit.copysign(tau);
            saturated = true;
        }
        let diverged = !tau.is_finite();
        if diverged {
            tau = 0.0;
            saturated = true;
        }

        std::mem::swap(&mut self.theta_rate_prev, &mut self.theta_rate);
        self.zeta_rate = zeta_rate;
        self.varpi_rate = varpi_rate;
        self.gate = gate;
        self.e_prev = e;
        self.started = true;

        ControlOutput {
            tau_sm: tau,
            diagnostics: Diagnostics {
                e,
                e_hat,
                y_tilde: y,
                tau_c,
                tau_r,
                tau_fric_hat: tau_hat,
                zeta: self.zeta,
                nussbaum: n,
                varpi_hat: self.varpi,
                sigma: self.sigma,
                theta_norm,
                projection_active: projected,
                saturated,
                diverged,
            },
        }
    }

    fn reset(&mut self) {
        self.observer.reset();
        self.theta.copy_from_slice(&self.config.theta0);
        self.zeta = self.config.zeta0;
        self.varpi = self.config.varpi0;
        self.sigma = self.config.sigma0;
        self.theta_rate_prev.fill(0.0);
        self.theta_rate.fill(0.0);
        self.zeta_rate = 0.0;
        self.varpi_rate = 0.0;
        self.gate = false;
        self.e_prev = 0.0;
        self.started = false;
    }

    fn theta(&self) -> &[f64] {
        &self.theta
    }
}

/// The change of an adapted quantity over one period from its rates at both ends.
#[inline]
fn increment(ts: f64, rule: AdaptationRule, prev: f64, now: f64) -> f64 {
    match rule {
        AdaptationRule::Trapezoidal => 0.5 * ts * (prev + now),
        AdaptationRule::ForwardEuler => ts * prev,
    }
}

/// ‖Θ‖.
#[inline]
fn theta_norm(theta: &[f64]) -> f64 {
    theta.iter().map(|t| t * t).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use sbw_config::FieldError;

    use super::*;
    use crate::Reference;

    fn input(t: f64, delta: f64) -> ControlInput {
        ControlInput {
            t,
            delta,
            reference: Reference::default(),
            rate: None,
            friction_torque: None,
        }
    }

    /// Drives the controller with a measured angle sequence δ(t) for `n` steps.
    fn drive(c: &mut Ait2fls, n: usize, delta: impl Fn(f64) -> f64) -> Vec<ControlOutput> {
        let ts = c.period();
        (0..n)
            .map(|k| {
                let t = k as f64 * ts;
                c.step(&input(t, delta(t)))
            })
            .collect()
    }

    #[test]
    fn names_and_presets() {
        for name in Ait2flsConfig::PRESETS {
            let cfg = Ait2flsConfig::preset(name).expect("known");
            let c = Ait2fls::new(cfg, 1e-4).expect("preset builds");
            let want = if name.ends_with("at1fls") {
                "at1fls"
            } else {
                "ait2fls"
            };
            assert_eq!(c.name(), want);
            assert_eq!(c.theta().len(), 5);
        }
        assert!(Ait2flsConfig::preset("section7").is_none());
        assert_eq!(Ait2flsConfig::default(), Ait2flsConfig::section5());
    }

    #[test]
    fn presets_round_trip_through_toml() {
        for name in Ait2flsConfig::PRESETS {
            let cfg = Ait2flsConfig::preset(name).expect("known");
            let text = toml::to_string(&cfg).expect("serialises");
            let back: Ait2flsConfig = toml::from_str(&text).expect("parses");
            assert_eq!(back, cfg, "{name}:\n{text}");
        }
    }

    #[test]
    fn partial_toml_falls_back_to_section5_and_typos_are_rejected() {
        let cfg: Ait2flsConfig =
            toml::from_str("fuzzy_type = \"type1_upper\"\ngamma1 = 1e6\n").expect("parses");
        assert_eq!(cfg.gamma1, 1e6);
        assert_eq!(cfg.kc, [100.0, 3200.0]);
        assert_eq!(cfg.fuzzy_type, FuzzyType::Type1Upper);
        assert!(toml::from_str::<Ait2flsConfig>("gama1 = 1e6").is_err());
        let nested =
            "[discretisation]\nobserver = \"zero_order_hold\"\nadaptaton = \"forward_euler\"\n";
        assert!(toml::from_str::<Ait2flsConfig>(nested).is_err());
    }

    #[test]
    fn refusals_become_field_errors_naming_the_field() {
        let field = |cfg: Ait2flsConfig| FieldError::from(Ait2fls::new(cfg, 1e-4).unwrap_err());
        let s5 = Ait2flsConfig::section5;
        let e = field(Ait2flsConfig {
            gamma2: -1.0,
            ..s5()
        });
        assert_eq!((e.field.as_str(), e.value.as_str()), ("gamma2", "-1"));
        let e = field(Ait2flsConfig {
            kc: [100.0, -1.0],
            ..s5()
        });
        assert_eq!(e.field, "kc");
        assert!(
            e.reason
                .starts_with("design check: A − B Kcᵀ is not Hurwitz"),
            "{e}"
        );
        let e = field(Ait2flsConfig {
            q2: [[1.0, 2.0], [2.0, 1.0]],
            ..s5()
        });
        assert_eq!(e.field, "q2", "{e}");
        let e = field(Ait2flsConfig { l_b1: -3.0, ..s5() });
        assert_eq!(e.field, "l_b1", "{e}");
        let mut bad_mf = s5();
        bad_mf.rule_base.inputs[0].sets[1].lower = crate::fuzzy::MembershipFunction::Gaussian {
            mean: f64::NAN,
            sigma: 0.1,
        };
        let e = field(bad_mf);
        assert_eq!(e.field, "rule_base.inputs[0].sets[1].lower.mean");
        let mut no_sets = s5();
        no_sets.rule_base.inputs[1].sets.clear();
        let e = field(no_sets);
        assert_eq!(e.field, "rule_base");
        assert!(e.reason.contains("has no sets"), "{e}");
    }

    #[test]
    fn bad_configurations_name_field_and_value() {
        let msg = |cfg: Ait2flsConfig, ts: f64| Ait2fls::new(cfg, ts).unwrap_err().to_string();
        let s5 = Ait2flsConfig::section5;
        let m = msg(
            Ait2flsConfig {
                gamma1: f64::NAN,
                ..s5()
            },
            1e-4,
        );
        assert!(m.contains("gamma1") && m.contains("NaN"), "{m}");
        let m = msg(
            Ait2flsConfig {
                sigma0: 0.0,
                ..s5()
            },
            1e-4,
        );
        assert!(m.contains("sigma0 = 0"), "{m}");
        let m = msg(
            Ait2flsConfig {
                theta0: vec![0.0; 4],
                ..s5()
            },
            1e-4,
        );
        assert!(
            m.contains("theta0: has 4 entries") && m.contains("5 rules"),
            "{m}"
        );
        let m = msg(s5(), 0.0);
        assert!(m.contains("ts = 0"), "{m}");
        let m = msg(
            Ait2flsConfig {
                kc: [100.0, -1.0],
                ..s5()
            },
            1e-4,
        );
        assert!(m.contains("Hurwitz") && m.contains("-1"), "{m}");
        let m = msg(
            Ait2flsConfig {
                projection_bound: 500.0,
                ..s5()
            },
            1e-4,
        );
        assert!(m.contains("projection_bound = 500"), "{m}");
        let mut bad_mf = s5();
        bad_mf.rule_base.inputs[1].sets[2].upper = crate::fuzzy::MembershipFunction::Gaussian {
            mean: 0.0,
            sigma: -0.1,
        };
        let m = msg(bad_mf, 1e-4);
        assert!(m.contains("inputs[1].sets[2].upper.sigma = -0.1"), "{m}");
        // The paper's sigmoids cross beyond |x| = 1.03: rejected if asked to.
        let mut reject = s5();
        reject.rule_base.lower_policy = crate::fuzzy::LowerPolicy::Reject;
        let m = msg(reject, 1e-4);
        assert!(m.contains("lower membership exceeds upper"), "{m}");
    }

    #[test]
    fn design_report_carries_the_papers_numbers() {
        let c = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        let r = c.design_report();
        assert!((r.ko_p1[0] - 14.71).abs() < 0.01 && (r.ko_p1[1] - 1.567).abs() < 1e-3);
        assert!(!r.warnings.is_empty());
    }

    #[test]
    fn the_papers_gains_are_recognised_at_any_period() {
        for cfg in [Ait2flsConfig::section5(), Ait2flsConfig::section6()] {
            assert!(papers_gains(&cfg.design_inputs(1e-3)));
        }
        let mut other = Ait2flsConfig::section5();
        other.kc[0] = 101.0;
        assert!(!papers_gains(&other.design_inputs(1e-4)));
        let c = Ait2fls::new(Ait2flsConfig::section5(), 1e-3).expect("builds");
        let kinds: Vec<_> = c.design_report().warnings.iter().map(|w| w.kind).collect();
        // At 1 ms the period is too coarse for the paper's gains: that one stays a warning.
        assert!(
            kinds.contains(&design::DesignWarningKind::CoarsePeriod),
            "{kinds:?}"
        );
        assert!(!design::DesignWarningKind::CoarsePeriod.follows_from_gains());
        assert!(design::DesignWarningKind::Stiff.follows_from_gains());
    }

    #[test]
    fn at_rest_with_zero_error_the_output_is_zero() {
        for cfg in [Ait2flsConfig::section5(), Ait2flsConfig::section5_at1fls()] {
            let mut c = Ait2fls::new(cfg, 1e-4).expect("builds");
            // Θ(0) is antisymmetric and the sets symmetric: τ̂(0) = 0.
            let out = drive(&mut c, 10, |_| 0.0);
            for o in out {
                assert!(o.tau_sm.abs() < 1e-9, "{}", o.tau_sm);
            }
        }
    }

    #[test]
    fn in_the_dead_zone_only_theta_adapts() {
        let mut c = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        // |e| = 0.002 < ε = 0.005.
        let out = drive(&mut c, 2000, |_| 0.002);
        let last = out.last().expect("steps").diagnostics;
        assert_eq!((last.zeta, last.varpi_hat, last.sigma), (0.0, 0.0, 0.001));
        assert_eq!(last.nussbaum, 1.0);
        assert!(c.theta() != Ait2flsConfig::section5().theta0.as_slice());
        // τ_r = KoᵀP1ê only (ϖ̂ = 0), N = 1.
        let kp = c.design_report().ko_p1;
        let want = kp[0] * last.e_hat[0] + kp[1] * last.e_hat[1];
        assert!((last.tau_r - want).abs() < 1e-12 * (1.0 + want.abs()));
    }

    #[test]
    fn outside_the_dead_zone_the_nussbaum_machinery_moves() {
        let cfg = Ait2flsConfig {
            epsilon: 0.001,
            varpi0: 1.0,
            gamma2: 10.0,
            gamma3: 50.0,
            ..Ait2flsConfig::section5()
        };
        let mut c = Ait2fls::new(cfg, 1e-4).expect("builds");
        let out = drive(&mut c, 5000, |t| 0.02 * (1.0 + (3.0 * t).sin()));
        let d = out.last().expect("steps").diagnostics;
        assert!(d.zeta != 0.0, "ζ stayed 0");
        assert!(d.varpi_hat > 1.0, "ϖ̂ did not grow: {}", d.varpi_hat);
        // σ decays as exp(−γ3 t) while gated: 0.001·exp(−50·0.5) (0.5 s).
        let want_sigma = 0.001 * (-50.0f64 * 0.4999).exp();
        assert!(
            (d.sigma / want_sigma - 1.0).abs() < 1e-2,
            "{} vs {want_sigma}",
            d.sigma
        );
        assert_eq!(d.nussbaum, nussbaum(d.zeta));
        let robust = d.tau_r / d.nussbaum;
        let want = d.y_tilde * d.varpi_hat * d.varpi_hat
            / (d.varpi_hat * d.y_tilde.abs() + d.sigma * d.sigma)
            + c.design_report().ko_p1[0] * d.e_hat[0]
            + c.design_report().ko_p1[1] * d.e_hat[1];
        assert!(
            (robust - want).abs() < 1e-9 * (1.0 + want.abs()),
            "{robust} vs {want}"
        );
    }

    #[test]
    fn zeta_saturates_without_overflow() {
        let cfg = Ait2flsConfig {
            epsilon: 0.0,
            varpi0: 1e3,
            zeta_max: 4.0,
            ..Ait2flsConfig::section5()
        };
        let mut c = Ait2fls::new(cfg, 1e-4).expect("builds");
        let out = drive(&mut c, 20000, |t| 0.5 * (5.0 * t).sin());
        for o in &out {
            assert!(o.tau_sm.is_finite());
            assert!(o.diagnostics.zeta.abs() <= 4.0);
        }
        assert!(
            out.iter().any(|o| o.diagnostics.zeta.abs() == 4.0),
            "never saturated"
        );
        // A Nussbaum gain of the wrong sign flips the robust term (first step after a reset
        // integrates nothing, so ζ is exactly the value set).
        c.reset();
        c.set_robust_state(2.0, 0.0, 1e-3);
        let o = c.step(&input(2.0, 0.01));
        assert!((o.diagnostics.nussbaum + 4f64.exp()).abs() < 1e-9);
        let kp = c.design_report().ko_p1;
        let e_hat = o.diagnostics.e_hat;
        let linear = kp[0] * e_hat[0] + kp[1] * e_hat[1];
        assert!((o.diagnostics.tau_r - linear * o.diagnostics.nussbaum).abs() < 1e-12);
    }

    #[test]
    fn projection_keeps_theta_in_the_ball() {
        let theta0 = Ait2flsConfig::section5().theta0;
        let norm0 = theta0.iter().map(|t| t * t).sum::<f64>().sqrt();
        let cfg = Ait2flsConfig {
            projection_bound: norm0 + 1.0,
            ..Ait2flsConfig::section5()
        };
        let mut c = Ait2fls::new(cfg, 1e-4).expect("builds");
        let out = drive(&mut c, 20000, |t| 0.03 * (2.0 * t).sin() + 0.01);
        assert!(
            out.iter().any(|o| o.diagnostics.projection_active),
            "never projected"
        );
        for o in &out {
            assert!(o.diagnostics.theta_norm <= (norm0 + 1.0) * (1.0 + 1e-12));
        }
        // Without the tight bound the same drive leaves the ball.
        let mut free = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        let out = drive(&mut free, 20000, |t| 0.03 * (2.0 * t).sin() + 0.01);
        assert!(out.iter().any(|o| o.diagnostics.theta_norm > norm0 + 1.0));
    }

    #[test]
    fn non_finite_measurements_keep_the_state_finite() {
        let mut c = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        drive(&mut c, 100, |_| 0.001);
        for bad in [f64::NAN, f64::INFINITY] {
            let o = c.step(&input(0.01, bad));
            assert!(o.tau_sm.is_finite());
        }
        let o = c.step(&input(0.0101, 0.001));
        assert!(o.tau_sm.is_finite() && c.theta().iter().all(|t| t.is_finite()));
    }

    #[test]
    fn an_overflowing_input_is_reported_as_divergence() {
        let mut c = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        let normal = drive(&mut c, 100, |_| 0.001);
        assert!(normal.iter().all(|o| !o.diagnostics.diverged));
        // Finite, but far past anything physical: the observer and the law overflow.
        let o = c.step(&input(0.01, 1e300));
        let o2 = c.step(&input(0.0101, -1e300));
        assert!(o.diagnostics.diverged || o2.diagnostics.diverged);
        for o in [o, o2] {
            assert!(o.tau_sm.is_finite(), "a simulation gets 0, not NaN");
            assert_eq!(
                o.diagnostics.diverged,
                o.tau_sm == 0.0 && o.diagnostics.saturated
            );
        }
    }

    #[test]
    fn reset_reproduces_the_run_bit_for_bit() {
        let mut c = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        let a = drive(&mut c, 3000, |t| 0.01 * (4.0 * t).sin());
        c.reset();
        let b = drive(&mut c, 3000, |t| 0.01 * (4.0 * t).sin());
        assert_eq!(a, b);
    }

    #[test]
    fn type1_and_it2_differ_only_in_the_fuzzy_part() {
        let mut it2 = Ait2fls::new(Ait2flsConfig::section5(), 1e-4).expect("builds");
        let mut t1 = Ait2fls::new(Ait2flsConfig::section5_at1fls(), 1e-4).expect("builds");
        let a = drive(&mut it2, 500, |t| 0.01 * (4.0 * t).sin());
        let b = drive(&mut t1, 500, |t| 0.01 * (4.0 * t).sin());
        let (da, db) = (a[499].diagnostics, b[499].diagnostics);
        // Same observer (driven by the same measurements), different fuzzy estimate.
        assert_eq!(da.e_hat, db.e_hat);
        assert!(da.tau_fric_hat != db.tau_fric_hat);
    }

    #[test]
    fn torque_limit_saturates_and_flags() {
        let cfg = Ait2flsConfig {
            torque_limit: Some(1.0),
            ..Ait2flsConfig::section5()
        };
        let mut c = Ait2fls::new(cfg, 1e-4).expect("builds");
        let out = drive(&mut c, 100, |_| 0.2);
        assert!(out.iter().all(|o| o.tau_sm.abs() <= 1.0));
        assert!(out.iter().any(|o| o.diagnostics.saturated));
    }
}
