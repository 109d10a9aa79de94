//! PID with a first-order derivative filter, anti-windup and an optional model feed-forward:
//! the baseline a practitioner tries first. Not in the paper.
//!
//! Control law at sample k (r = δ_d − δ_f = −e, the error as a PID sees it):
//!
//! ```text
//! u_k   = τ_ff + Kp r_k + I_k + D_k                    (unsaturated)
//! τ_sm  = clamp(u_k, −limit, limit)
//! D_k   = Tf/(Tf+Ts) D_{k−1} + Kd/(Tf+Ts) (x_k − x_{k−1})   (backward Euler of Kd s/(Tf s + 1))
//! I_k+1 = I_k + Ki Ts r_k  [+ (Ts/Tt)(τ_sm − u_k) with back-calculation]
//! ```
//!
//! with x = r (derivative on the error) or x = −δ_f (on the measurement, no derivative kick on
//! reference steps). Choices (documented in the crate README):
//! - The derivative filter is given by N (Tf = Kd / (Kp N)) or by Tf directly; backward Euler
//!   keeps it stable and non-ringing for any Tf ≥ 0. The first step has no derivative (x_{−1} = x_0).
//! - The integrator is advanced after the output is computed (forward Euler), so the output
//!   does not depend on the error through Ki in the same step.
//! - Clamping (conditional integration) stops integrating while the output is saturated and the
//!   error would drive it further into saturation; back-calculation bleeds the integrator with
//!   the saturation excess, tracking time Tt (default √(Ti Td), or Ti without derivative action,
//!   Åström–Hägglund).
//! - Feed-forward (optional) is the inverse of the nominal Eq. 5 along the reference:
//!   τ_ff = (J0 δ̈_d + B0 δ̇_d + η tanh δ_d) / k; friction is not fed forward (unknown).
//! - The rate and friction inputs are ignored.

use sbw_config::{FieldError, finite, non_negative, positive, require};
use serde::{Deserialize, Serialize};

use crate::{ControlInput, ControlOutput, Controller, Diagnostics};

/// How the derivative low-pass is specified.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DerivativeFilter {
    /// Tf = Kd / (Kp N) (the classical "N", typically 5 to 20; larger = less filtering).
    N {
        /// N > 0.
        n: f64,
    },
    /// Tf given directly (s), ≥ 0 (0 = raw backward difference).
    TimeConstant {
        /// Tf (s).
        tf: f64,
    },
}

/// Which signal is differentiated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DerivativeOn {
    /// The error r = δ_d − δ_f.
    Error,
    /// The measurement (−δ_f): no derivative kick when the reference steps.
    #[default]
    Measurement,
}

/// Anti-windup scheme (acts only with an output limit).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum AntiWindup {
    /// Integrate always (windup).
    None,
    /// Conditional integration: stop while saturated and the error pushes further.
    Clamping,
    /// Back-calculation with tracking time Tt.
    BackCalculation {
        /// Tt (s) > 0; default √(Ti Td) (Ti = Kp/Ki, Td = Kd/Kp), or Ti when Kd = 0.
        #[serde(default)]
        tracking_time_s: Option<f64>,
    },
}

/// Model feed-forward τ_ff = (J0 δ̈_d + B0 δ̇_d + η tanh δ_d) / k. Defaults: Section 5 nominal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Feedforward {
    /// J0 (kg·m²). Default 5.258.
    pub j0: f64,
    /// B0 (N·m·s/rad). Default 16.2.
    pub b0: f64,
    /// η of the self-aligning torque (N·m). Default 950.
    pub eta: f64,
    /// Transmission ratio k. Default 18.
    pub k: f64,
}

impl Default for Feedforward {
    fn default() -> Self {
        Self {
            j0: 5.258,
            b0: 16.2,
            eta: 950.0,
            k: 18.0,
        }
    }
}

/// PID configuration. The defaults were tuned on the Section 5 plant (Table 1,
/// Environment 1) tracking 0.3 sin(0.4 t) at Ts = 1e-4 s (see `tests/baselines_loop.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Control period Ts (s). Default 1e-4 (Section 5).
    pub ts: f64,
    /// Proportional gain Kp (N·m/rad).
    pub kp: f64,
    /// Integral gain Ki (N·m/(rad·s)).
    pub ki: f64,
    /// Derivative gain Kd (N·m·s/rad).
    pub kd: f64,
    /// Derivative low-pass.
    pub derivative_filter: DerivativeFilter,
    /// Differentiated signal.
    pub derivative_on: DerivativeOn,
    /// Anti-windup.
    pub anti_windup: AntiWindup,
    /// |τ_sm| ≤ limit (N·m); `None` = unlimited. Default 100 N·m (a guard, not a paper value).
    pub output_limit: Option<f64>,
    /// Optional model feed-forward. Default none.
    pub feedforward: Option<Feedforward>,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            ts: 1e-4,
            kp: 1500.0,
            ki: 30_000.0,
            kd: 30.0,
            derivative_filter: DerivativeFilter::N { n: 20.0 },
            derivative_on: DerivativeOn::Measurement,
            anti_windup: AntiWindup::BackCalculation {
                tracking_time_s: None,
            },
            output_limit: Some(100.0),
            feedforward: None,
        }
    }
}

impl PidConfig {
    /// Rejects non-finite or out-of-range values, naming the field and the value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("ts", self.ts)?;
        non_negative("kp", self.kp)?;
        non_negative("ki", self.ki)?;
        non_negative("kd", self.kd)?;
        match self.derivative_filter {
            DerivativeFilter::N { n } => {
                positive("derivative_filter.n", n)?;
                require(
                    !(self.kd > 0.0 && self.kp == 0.0),
                    "kp",
                    self.kp,
                    "the N form (Tf = Kd / (Kp N)) needs Kp > 0; give `tf` instead",
                )?;
            }
            DerivativeFilter::TimeConstant { tf } => {
                non_negative("derivative_filter.tf", tf)?;
            }
        }
        if let AntiWindup::BackCalculation {
            tracking_time_s: Some(tt),
        } = self.anti_windup
        {
            positive("anti_windup.tracking_time_s", tt)?;
        }
        if let Some(l) = self.output_limit {
            positive("output_limit", l)?;
        }
        if let Some(ff) = self.feedforward {
            non_negative("feedforward.j0", ff.j0)?;
            non_negative("feedforward.b0", ff.b0)?;
            finite("feedforward.eta", ff.eta)?;
            positive("feedforward.k", ff.k)?;
        }
        Ok(())
    }

    /// The derivative filter time constant Tf (s).
    pub fn derivative_time_constant(&self) -> f64 {
        match self.derivative_filter {
            DerivativeFilter::N { n } if self.kd > 0.0 => self.kd / (self.kp * n),
            DerivativeFilter::N { .. } => 0.0,
            DerivativeFilter::TimeConstant { tf } => tf,
        }
    }

    /// The back-calculation tracking time Tt (s), if that scheme is selected.
    pub fn tracking_time(&self) -> Option<f64> {
        match self.anti_windup {
            AntiWindup::BackCalculation {
                tracking_time_s: Some(tt),
            } => Some(tt),
            AntiWindup::BackCalculation {
                tracking_time_s: None,
            } => {
                if self.ki == 0.0 {
                    // No integrator to bleed; any value works.
                    return Some(1.0);
                }
                let ti = self.kp / self.ki;
                let tt = if self.kd > 0.0 && self.kp > 0.0 {
                    (ti * self.kd / self.kp).sqrt()
                } else {
                    ti
                };
                // Never faster than one period (the update would overshoot).
                Some(tt.max(self.ts))
            }
            _ => None,
        }
    }
}

/// Internal state of the PID (for tests and telemetry).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PidState {
    /// Integrator I.
    pub integral: f64,
    /// Filtered derivative term D.
    pub derivative: f64,
    /// Last differentiated signal x_{k−1} (None before the first step).
    pub previous: Option<f64>,
}

/// The PID controller.
#[derive(Clone, Debug)]
pub struct Pid {
    config: PidConfig,
    /// Tf / (Tf + Ts) and Kd / (Tf + Ts).
    d_pole: f64,
    d_gain: f64,
    tracking_time: Option<f64>,
    state: PidState,
}

impl Pid {
    /// Validates and builds.
    pub fn new(config: PidConfig) -> Result<Self, FieldError> {
        config.validate()?;
        let tf = config.derivative_time_constant();
        Ok(Self {
            d_pole: tf / (tf + config.ts),
            d_gain: config.kd / (tf + config.ts),
            tracking_time: config.tracking_time(),
            config,
            state: PidState::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// The internal state.
    pub fn state(&self) -> &PidState {
        &self.state
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn period(&self) -> f64 {
        self.config.ts
    }

    /// One PID step. Diagnostics: `e`, `tau_c` (the unsaturated output u_k) and `saturated`.
    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        let c = &self.config;
        let reference = input.reference;
        let r = reference.delta_d - input.delta;
        let x = match c.derivative_on {
            DerivativeOn::Error => r,
            DerivativeOn::Measurement => -input.delta,
        };
        let previous = self.state.previous.unwrap_or(x);
        self.state.derivative = self.d_pole * self.state.derivative + self.d_gain * (x - previous);
        self.state.previous = Some(x);

        let ff = c.feedforward.map_or(0.0, |f| {
            (f.j0 * reference.delta_d_ddot
                + f.b0 * reference.delta_d_dot
                + f.eta * reference.delta_d.tanh())
                / f.k
        });
        let u = ff + c.kp * r + self.state.integral + self.state.derivative;
        let tau = match c.output_limit {
            Some(l) => u.clamp(-l, l),
            None => u,
        };
        let saturated = tau != u;

        let di = c.ki * c.ts * r;
        match c.anti_windup {
            AntiWindup::None => self.state.integral += di,
            AntiWindup::Clamping => {
                // Integrate unless saturated with the error pushing further out.
                let pushes_out = saturated && (u - tau) * di > 0.0;
                if !pushes_out {
                    self.state.integral += di;
                }
            }
            AntiWindup::BackCalculation { .. } => {
                let tt = self.tracking_time.unwrap_or(1.0);
                self.state.integral += di + (c.ts / tt) * (tau - u);
            }
        }

        ControlOutput {
            tau_sm: tau,
            diagnostics: Diagnostics {
                e: -r,
                tau_c: u,
                saturated,
                ..Diagnostics::default()
            },
        }
    }

    fn reset(&mut self) {
        self.state = PidState::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Reference;
    use proptest::prelude::*;

    fn input(delta: f64, delta_d: f64) -> ControlInput {
        ControlInput {
            delta,
            reference: Reference {
                delta_d,
                ..Reference::default()
            },
            ..ControlInput::default()
        }
    }

    #[test]
    fn defaults_validate_and_toml() {
        PidConfig::default().validate().unwrap();
        let c: PidConfig = toml::from_str(
            "kp = 10.0\nki = 0.0\nanti_windup = { kind = \"clamping\" }\nderivative_filter = { kind = \"time_constant\", tf = 0.01 }\nfeedforward = {}\n",
        )
        .unwrap();
        assert_eq!(c.kp, 10.0);
        assert_eq!(c.anti_windup, AntiWindup::Clamping);
        assert_eq!(c.feedforward, Some(Feedforward::default()));
        assert_eq!(c.derivative_time_constant(), 0.01);
        assert!(toml::from_str::<PidConfig>("kpp = 1.0").is_err());
        let text = toml::to_string(&PidConfig::default()).unwrap();
        assert_eq!(
            toml::from_str::<PidConfig>(&text).unwrap(),
            PidConfig::default()
        );
    }

    #[test]
    fn validation_names_field_and_value() {
        let e = |c: PidConfig| c.validate().unwrap_err().to_string();
        assert!(
            e(PidConfig {
                kp: -1.0,
                ..PidConfig::default()
            })
            .contains("kp = -1")
        );
        assert!(
            e(PidConfig {
                ts: f64::NAN,
                ..PidConfig::default()
            })
            .contains("ts = NaN")
        );
        assert!(
            e(PidConfig {
                output_limit: Some(0.0),
                ..PidConfig::default()
            })
            .contains("output_limit")
        );
        assert!(
            e(PidConfig {
                derivative_filter: DerivativeFilter::N { n: 0.0 },
                ..PidConfig::default()
            })
            .contains("derivative_filter.n")
        );
        assert!(
            e(PidConfig {
                kp: 0.0,
                ..PidConfig::default()
            })
            .contains("kp = 0")
        );
        let bad = PidConfig {
            anti_windup: AntiWindup::BackCalculation {
                tracking_time_s: Some(-1.0),
            },
            ..PidConfig::default()
        };
        assert!(e(bad).contains("tracking_time_s"));
        let bad = PidConfig {
            feedforward: Some(Feedforward {
                k: 0.0,
                ..Feedforward::default()
            }),
            ..PidConfig::default()
        };
        assert!(e(bad).contains("feedforward.k"));
    }

    #[test]
    fn proportional_only_and_sign() {
        let cfg = PidConfig {
            kp: 2.0,
            ki: 0.0,
            kd: 0.0,
            output_limit: None,
            ..PidConfig::default()
        };
        let mut pid = Pid::new(cfg).unwrap();
        let out = pid.step(&input(0.1, 0.3));
        assert!((out.tau_sm - 0.4).abs() < 1e-15, "{}", out.tau_sm);
        assert!((out.diagnostics.e + 0.2).abs() < 1e-15, "e = δ − δ_d");
    }

    #[test]
    fn derivative_filter_step_response() {
        // Derivative on the error with Tf: a unit step of r after a first sample gives
        // D = Kd/(Tf+Ts), then decays by Tf/(Tf+Ts) per sample.
        let cfg = PidConfig {
            ts: 0.01,
            kp: 0.0,
            ki: 0.0,
            kd: 1.0,
            derivative_filter: DerivativeFilter::TimeConstant { tf: 0.09 },
            derivative_on: DerivativeOn::Error,
            output_limit: None,
            ..PidConfig::default()
        };
        let mut pid = Pid::new(cfg).unwrap();
        assert_eq!(pid.step(&input(0.0, 0.0)).tau_sm, 0.0);
        let d1 = pid.step(&input(0.0, 1.0)).tau_sm;
        assert!((d1 - 10.0).abs() < 1e-12, "{d1}");
        let d2 = pid.step(&input(0.0, 1.0)).tau_sm;
        assert!((d2 - 9.0).abs() < 1e-12, "{d2}");
        // On the measurement a reference step gives no kick.
        let mut pid = Pid::new(PidConfig {
            derivative_on: DerivativeOn::Measurement,
            ..cfg
        })
        .unwrap();
        pid.step(&input(0.0, 0.0));
        assert_eq!(pid.step(&input(0.0, 1.0)).tau_sm, 0.0);
    }

    #[test]
    fn integrator_ramps_and_reset() {
        let cfg = PidConfig {
            ts: 0.1,
            kp: 0.0,
            ki: 1.0,
            kd: 0.0,
            output_limit: None,
            ..PidConfig::default()
        };
        let mut pid = Pid::new(cfg).unwrap();
        let outs: Vec<f64> = (0..3).map(|_| pid.step(&input(0.0, 1.0)).tau_sm).collect();
        assert!(
            (outs[0]).abs() < 1e-15
                && (outs[1] - 0.1).abs() < 1e-15
                && (outs[2] - 0.2).abs() < 1e-15,
            "{outs:?}"
        );
        pid.reset();
        assert_eq!(*pid.state(), PidState::default());
    }

    #[test]
    fn feedforward_inverts_the_nominal_model() {
        let cfg = PidConfig {
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
            output_limit: None,
            feedforward: Some(Feedforward::default()),
            ..PidConfig::default()
        };
        let mut pid = Pid::new(cfg).unwrap();
        let mut inp = input(0.0, 0.2);
        inp.reference.delta_d_dot = 0.1;
        inp.reference.delta_d_ddot = -0.5;
        let tau = pid.step(&inp).tau_sm;
        let expected = (5.258 * -0.5 + 16.2 * 0.1 + 950.0 * 0.2f64.tanh()) / 18.0;
        assert!((tau - expected).abs() < 1e-12);
    }

    #[test]
    fn windup_without_anti_windup_is_unbounded() {
        let cfg = PidConfig {
            anti_windup: AntiWindup::None,
            output_limit: Some(1.0),
            ..PidConfig::default()
        };
        let mut pid = Pid::new(cfg).unwrap();
        for _ in 0..10_000 {
            pid.step(&input(0.0, 1.0));
        }
        // Ki Ts r N = 30000 · 1e-4 · 1 · 1e4.
        assert!(
            (pid.state().integral - 30_000.0).abs() < 1e-6,
            "{}",
            pid.state().integral
        );
    }

    proptest! {
        /// With an output limit and a persistent error, either anti-windup scheme keeps the
        /// integrator bounded by limit + |Kp r| + |Kd-term| (plus one step), and the output
        /// stays within the limit.
        #[test]
        fn anti_windup_bounds_the_integrator(kp in 0.1f64..100.0, ki in 0.1f64..1e4, limit in 0.1f64..50.0,
                                             r in -2.0f64..2.0, steps in 10usize..3000, back_calc in any::<bool>()) {
            let anti_windup = if back_calc { AntiWindup::BackCalculation { tracking_time_s: None } } else { AntiWindup::Clamping };
            let cfg = PidConfig { ts: 1e-3, kp, ki, kd: 0.0, anti_windup, output_limit: Some(limit), ..PidConfig::default() };
            let mut pid = Pid::new(cfg).unwrap();
            let tt = cfg.tracking_time().unwrap_or(1.0);
            let bound = limit + kp * r.abs() + ki * 1e-3 * r.abs() + if back_calc { tt * ki * r.abs() } else { 0.0 };
            for _ in 0..steps {
                let out = pid.step(&input(0.0, r));
                prop_assert!(out.tau_sm.abs() <= limit);
                prop_assert!(pid.state().integral.abs() <= bound * (1.0 + 1e-9), "I = {} bound {}", pid.state().integral, bound);
            }
        }

        /// Without saturation the output is linear in the error sequence.
        #[test]
        fn linear_when_unsaturated(es in proptest::collection::vec(-1.0f64..1.0, 1..50), scale in -3.0f64..3.0) {
            let cfg = PidConfig { output_limit: None, derivative_on: DerivativeOn::Error, ..PidConfig::default() };
            let (mut a, mut b) = (Pid::new(cfg).unwrap(), Pid::new(cfg).unwrap());
            for e in es {
                let ya = a.step(&input(0.0, e)).tau_sm;
                let yb = b.step(&input(0.0, scale * e)).tau_sm;
                prop_assert!((yb - scale * ya).abs() <= 1e-9 * (1.0 + ya.abs() * scale.abs()));
            }
        }
    }
}
