//! Configuration of the adaptive fuzzy controllers, with the paper's presets, its validation
//! and the error that refuses one.

use sbw_config::{FieldError, finite, non_negative, positive, require};
use serde::{Deserialize, Serialize};

use crate::design::{DesignError, DesignInputs};
use crate::fuzzy::{
    FuzzyError, FuzzyType, InputConfig, It2Set, LowerPolicy, MembershipFunction, RuleBaseConfig,
    RuleLayout, TNorm, TypeReducer,
};
use crate::observer::ObserverHold;

/// How the adaptive laws (Eqs. 37-39, 55-57) are integrated over one period.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdaptationRule {
    /// Trapezoid of the (dead-zone gated) rates at t_{k−1} and t_k; σ by its exact exponential.
    #[default]
    Trapezoidal,
    /// Forward Euler with the rates at t_{k−1} (for comparison).
    ForwardEuler,
}

/// Discretisation of the continuous-time law (see the module documentation of
/// [`crate::ait2fls`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Discretisation {
    /// Inter-sample model of the measured error for the observer.
    pub observer: ObserverHold,
    /// Integration of Θ, ζ, ϖ̂ and σ.
    pub adaptation: AdaptationRule,
}

/// Everything that defines an AIT2FLSC or AT1FLSC. `Default` is Section 5 (AIT2FLSC).
///
/// Matrices are row major. Kc and Ko are [position, velocity] as printed; the literal
/// Kc = [100, 3200] reproduces the paper's P1 and tables (paper-notes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ait2flsConfig {
    /// IT2 (AIT2FLSC) or type-1 from the upper MFs (AT1FLSC).
    pub fuzzy_type: FuzzyType,
    /// Input gain g = k / J_e of Eq. 19 (known to the controller). Section 5: 18 / 5.258.
    pub g: f64,
    /// Kc = [k_c1, k_c2] of Eqs. 22-23 and 26.
    pub kc: [f64; 2],
    /// Ko = [k_o1, k_o2] of Eq. 22.
    pub ko: [f64; 2],
    /// Q1 of Eq. 23 (P1 is solved from it).
    pub q1: [[f64; 2]; 2],
    /// Q2 of Eq. 33 (only checked).
    pub q2: [[f64; 2]; 2],
    /// b1 of L(s) = s + b1 (only checked: H(s)L(s) must be SPR).
    pub l_b1: f64,
    /// γ1, adaptation gain of Θ (Eq. 37); 0 freezes Θ at Θ(0).
    pub gamma1: f64,
    /// γ2, adaptation gain of ϖ̂ (Eq. 38).
    pub gamma2: f64,
    /// γ3, decay rate of σ (Eq. 39).
    pub gamma3: f64,
    /// Dead-zone size ε on |e| (Eqs. 55-57).
    pub epsilon: f64,
    /// Θ(0), one consequent per rule.
    pub theta0: Vec<f64>,
    /// ζ(0).
    pub zeta0: f64,
    /// ϖ̂(0). Not printed in the paper; 0 reproduces its tables (paper-notes).
    pub varpi0: f64,
    /// σ(0) > 0.
    pub sigma0: f64,
    /// Projection bound M on ‖Θ‖ (Eq. 37). Not printed; inactive for M ≳ 800 in Section 5
    /// (‖Θ(0)‖ = 714, peak ≈ 729). Default 1000.
    pub projection_bound: f64,
    /// Saturation of the Nussbaum argument: ζ ∈ [−zeta_max, zeta_max] (see [`crate::nussbaum`]).
    pub zeta_max: f64,
    /// Optional limit on |τ_sm| (N·m); none in the paper.
    pub torque_limit: Option<f64>,
    /// Type reducer for the IT2 system.
    pub type_reducer: TypeReducer,
    /// Antecedents: inputs ê1, ê2 with their IT2 sets, t-norm, LMF policy, rules.
    pub rule_base: RuleBaseConfig,
    /// How the law is sampled.
    pub discretisation: Discretisation,
}

impl Default for Ait2flsConfig {
    fn default() -> Self {
        Self::section5()
    }
}

/// The five sets of Section 5, Step 2, identical for ê1 and ê2 (Eq. 58: Ã₁ʲ = Ã₂ʲ).
pub fn section5_sets() -> Vec<It2Set> {
    let gauss = MembershipFunction::gaussian_coefficient;
    let sig = MembershipFunction::sigmoid_paper;
    vec![
        // 1/(1 + exp(72(x + 0.02))) over 1/(1 + exp(70(x + 0.05))).
        It2Set::new(sig(72.0, -0.02), sig(70.0, -0.05)),
        It2Set::new(gauss(-0.02, 500.0), gauss(-0.02, 1100.0)),
        It2Set::new(gauss(0.0, 500.0), gauss(0.0, 1100.0)),
        It2Set::new(gauss(0.02, 500.0), gauss(0.02, 1100.0)),
        // 1/(1 + exp(−72(x − 0.02))) over 1/(1 + exp(−70(x − 0.05))).
        It2Set::new(sig(-72.0, 0.02), sig(-70.0, 0.05)),
    ]
}

/// The five sets of Section 6, Step 2, as we read the partly garbled text:
/// - set 1: upper 1/(1 + exp(3(x − 0.4))), lower 1/(1 + exp(3(x − 0.2))) (printed);
/// - set 2: upper exp(−0.2(x + 0.01)²) (printed), lower exp(−0.3(x + 0.01)²) (missing; the
///   0.3 of sets 3 and 4);
/// - set 3: exp(−0.2x²) over exp(−0.3x²) (printed);
/// - set 4: exp(−0.2(x − 0.01)²) over exp(−0.3(x − 0.01)²) (printed with the label of set 3);
/// - set 5: only 1/(1 + exp(−3(x + 0.2))) is printed. By mirror symmetry with set 1 (upper at
///   +0.4, lower at +0.2) we read it as the LOWER function and take the upper at −0.4:
///   upper 1/(1 + exp(−3(x + 0.4))), lower 1/(1 + exp(−3(x + 0.2))).
pub fn section6_sets() -> Vec<It2Set> {
    let gauss = MembershipFunction::gaussian_coefficient;
    let sig = MembershipFunction::sigmoid_paper;
    vec![
        It2Set::new(sig(3.0, 0.4), sig(3.0, 0.2)),
        It2Set::new(gauss(-0.01, 0.2), gauss(-0.01, 0.3)),
        It2Set::new(gauss(0.0, 0.2), gauss(0.0, 0.3)),
        It2Set::new(gauss(0.01, 0.2), gauss(0.01, 0.3)),
        It2Set::new(sig(-3.0, -0.4), sig(-3.0, -0.2)),
    ]
}

fn two_inputs(sets: Vec<It2Set>, domains: [[f64; 2]; 2], policy: LowerPolicy) -> RuleBaseConfig {
    RuleBaseConfig {
        tnorm: TNorm::Product,
        lower_policy: policy,
        inputs: vec![
            InputConfig {
                name: "e_hat_1".into(),
                domain: domains[0],
                sets: sets.clone(),
            },
            InputConfig {
                name: "e_hat_2".into(),
                domain: domains[1],
                sets,
            },
        ],
        rules: RuleLayout::Diagonal,
    }
}

impl Ait2flsConfig {
    /// Section 5 (simulation), AIT2FLSC: Kc = [100, 3200], Ko = [80, 10000],
    /// Θ(0) = [−420, −280, 0, 280, 420], γ1 = 2.2e6, γ2 = 0.1, γ3 = 1e-4, ε = 0.005,
    /// σ(0) = 0.001, ζ(0) = 0, ϖ̂(0) = 0. The lower sigmoids exceed the upper ones for
    /// |x| > 1.03, so the LMF policy is `clip`.
    pub fn section5() -> Self {
        Ait2flsConfig {
            fuzzy_type: FuzzyType::It2,
            g: 18.0 / 5.258,
            kc: [100.0, 3200.0],
            ko: [80.0, 10000.0],
            q1: [[0.01, -0.002], [-0.002, 1.0]],
            q2: [[154.0, -0.02], [-0.02, 0.0006]],
            l_b1: 3.0,
            gamma1: 2.2e6,
            gamma2: 0.1,
            gamma3: 1e-4,
            epsilon: 0.005,
            theta0: vec![-420.0, -280.0, 0.0, 280.0, 420.0],
            zeta0: 0.0,
            varpi0: 0.0,
            sigma0: 0.001,
            projection_bound: 1000.0,
            zeta_max: 10.0,
            torque_limit: None,
            type_reducer: TypeReducer::KarnikMendel,
            rule_base: two_inputs(
                section5_sets(),
                [[-0.5, 0.5], [-5.0, 5.0]],
                LowerPolicy::Clip,
            ),
            discretisation: Discretisation::default(),
        }
    }

    /// Section 5, AT1FLSC: the same with type-1 sets equal to the upper MFs.
    pub fn section5_at1fls() -> Self {
        Ait2flsConfig {
            fuzzy_type: FuzzyType::Type1Upper,
            ..Self::section5()
        }
    }

    /// Section 6 (hardware in the loop), AIT2FLSC: Kc = [40, 130], Ko = [8, 1000],
    /// Θ(0) = [−500, −250, 0, 250, 500], γ1 = 25000, γ2 = γ3 = 1e-4, ε = 0.1, σ(0) = 1e-4,
    /// Q1 = [[0.01, −0.005], [−0.005, 0.25]], Q2 = [[10.144, −0.033], [−0.033, 0.006]],
    /// membership functions as read in [`section6_sets`].
    pub fn section6() -> Self {
        Ait2flsConfig {
            kc: [40.0, 130.0],
            ko: [8.0, 1000.0],
            q1: [[0.01, -0.005], [-0.005, 0.25]],
            q2: [[10.144, -0.033], [-0.033, 0.006]],
            gamma1: 25000.0,
            gamma2: 1e-4,
            gamma3: 1e-4,
            epsilon: 0.1,
            theta0: vec![-500.0, -250.0, 0.0, 250.0, 500.0],
            sigma0: 1e-4,
            rule_base: two_inputs(
                section6_sets(),
                [[-3.0, 3.0], [-10.0, 10.0]],
                LowerPolicy::Reject,
            ),
            ..Self::section5()
        }
    }

    /// Section 6, AT1FLSC.
    pub fn section6_at1fls() -> Self {
        Ait2flsConfig {
            fuzzy_type: FuzzyType::Type1Upper,
            ..Self::section6()
        }
    }

    /// A preset by name: `section5`, `section5_at1fls`, `section6`, `section6_at1fls`.
    pub fn preset(name: &str) -> Option<Self> {
        Some(match name {
            "section5" => Self::section5(),
            "section5_at1fls" => Self::section5_at1fls(),
            "section6" => Self::section6(),
            "section6_at1fls" => Self::section6_at1fls(),
            _ => return None,
        })
    }

    /// Names accepted by [`Self::preset`].
    pub const PRESETS: [&'static str; 4] =
        ["section5", "section5_at1fls", "section6", "section6_at1fls"];
}

/// Why a configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A scalar parameter or Θ(0) is out of range.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The fuzzy system is invalid.
    #[error("rule_base: {0}")]
    Fuzzy(#[from] FuzzyError),
    /// A design condition of Section 4 fails.
    #[error("design check: {0}")]
    Design(#[from] DesignError),
}

impl From<ConfigError> for FieldError {
    /// The refusal as a complaint about one field of the controller's section: the scalar or
    /// set parameter itself, `rule_base` for a structural problem of the rules, or the gains
    /// and weights a failed design condition is built from.
    fn from(e: ConfigError) -> Self {
        match e {
            ConfigError::Field(f) | ConfigError::Fuzzy(FuzzyError::Field(f)) => f,
            ConfigError::Fuzzy(other) => FieldError::without_value("rule_base", other.to_string()),
            ConfigError::Design(d) => d.into(),
        }
    }
}

impl Ait2flsConfig {
    /// Checks every scalar (finite, in range) and Θ(0); the rule base and the design conditions
    /// are checked by [`Ait2fls::new`](super::Ait2fls::new).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, v) in [
            ("g", self.g),
            ("sigma0", self.sigma0),
            ("projection_bound", self.projection_bound),
            ("zeta_max", self.zeta_max),
        ] {
            positive(field, v)?;
        }
        // γ1 = 0 freezes Θ (adaptation switched off, for fair comparisons); allowed.
        for (field, v) in [
            ("gamma1", self.gamma1),
            ("gamma2", self.gamma2),
            ("gamma3", self.gamma3),
            ("epsilon", self.epsilon),
            ("varpi0", self.varpi0),
        ] {
            non_negative(field, v)?;
        }
        finite("zeta0", self.zeta0)?;
        require(
            self.zeta0.abs() <= self.zeta_max,
            "zeta0",
            self.zeta0,
            "must be within ±zeta_max",
        )?;
        if let Some(l) = self.torque_limit {
            positive("torque_limit", l)?;
        }
        for (i, &t) in self.theta0.iter().enumerate() {
            finite(&format!("theta0[{i}]"), t)?;
        }
        let norm = self.theta0.iter().map(|t| t * t).sum::<f64>().sqrt();
        require(
            norm <= self.projection_bound,
            "projection_bound",
            self.projection_bound,
            "must be at least ‖theta0‖ (Θ starts inside the ball ‖Θ‖ ≤ M)",
        )
    }

    /// The design-check inputs of this configuration at period `ts`.
    pub fn design_inputs(&self, ts: f64) -> DesignInputs {
        DesignInputs {
            kc: self.kc,
            ko: self.ko,
            q1: self.q1,
            q2: self.q2,
            l_b1: self.l_b1,
            ts,
        }
    }
}
