//! Zero-order TSK rule bases over n inputs (Eqs. 12-13) and the complete IT2 / type-1 fuzzy
//! logic system y = ½Θᵀ(ξ_l + ξ_r) (Eq. 16).

use serde::{Deserialize, Serialize};

use super::error::FuzzyError;
use super::membership::{It2Set, LowerPolicy};
use super::membership_lanes::MembershipLanes;
use super::type_reduction::{TypeReduced, TypeReducer, TypeReductionWorkspace};

/// t-norm ⋆ of Eq. 13.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TNorm {
    /// a ⋆ b = a·b (the paper's choice).
    #[default]
    Product,
    /// a ⋆ b = min(a, b).
    Minimum,
}

impl TNorm {
    /// a ⋆ b.
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            TNorm::Product => a * b,
            TNorm::Minimum => a.min(b),
        }
    }
}

/// Which sets each rule combines.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RuleLayout {
    /// Rule j uses set j of every input (all inputs must have the same number of sets). The
    /// paper's Eq. 58: "Ã₁ʲ = Ã₂ʲ", 5 rules.
    #[default]
    Diagonal,
    /// Every combination of one set per input (M = Π n_i), first input varying slowest.
    Grid,
    /// Explicit antecedents: one list of set indices (0-based, one per input) per rule.
    Explicit(Vec<Vec<usize>>),
}

/// The term set of one input variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputConfig {
    /// Name for messages and reports (e.g. "e_hat_1").
    pub name: String,
    /// Universe of discourse [min, max] on which [`LowerPolicy::Reject`] checks LMF ≤ UMF.
    /// Inputs outside it are still evaluated.
    pub domain: [f64; 2],
    /// IT2 sets Ã_i^1, Ã_i^2, …
    pub sets: Vec<It2Set>,
}

/// A zero-order IT2 TSK rule base: antecedents only (consequents Θ are passed at evaluation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleBaseConfig {
    /// t-norm for the firing interval (Eq. 13).
    #[serde(default)]
    pub tnorm: TNorm,
    /// What to do where an LMF exceeds its UMF.
    #[serde(default)]
    pub lower_policy: LowerPolicy,
    /// One term set per input x_1 … x_n.
    pub inputs: Vec<InputConfig>,
    /// Rule antecedents.
    #[serde(default)]
    pub rules: RuleLayout,
}

impl RuleBaseConfig {
    /// Antecedent set indices, one row per rule, after checking them.
    pub fn antecedents(&self) -> Result<Vec<Vec<usize>>, FuzzyError> {
        let n = self.inputs.len();
        if n == 0 {
            return Err(FuzzyError::Structure(
                "rule base needs at least one input".into(),
            ));
        }
        let counts: Vec<usize> = self.inputs.iter().map(|i| i.sets.len()).collect();
        for (i, &c) in counts.iter().enumerate() {
            if c == 0 {
                return Err(FuzzyError::Structure(format!(
                    "inputs[{i}] (`{}`) has no sets",
                    self.inputs[i].name
                )));
            }
        }
        let rules = match &self.rules {
            RuleLayout::Diagonal => {
                if counts.iter().any(|&c| c != counts[0]) {
                    return Err(FuzzyError::Structure(format!(
                        "rules = \"diagonal\" needs the same number of sets on every input, got {counts:?}"
                    )));
                }
                (0..counts[0]).map(|j| vec![j; n]).collect()
            }
            RuleLayout::Grid => {
                let total: usize = counts.iter().product();
                (0..total)
                    .map(|mut k| {
                        let mut row = vec![0; n];
                        for i in (0..n).rev() {
                            row[i] = k % counts[i];
                            k /= counts[i];
                        }
                        row
                    })
                    .collect()
            }
            RuleLayout::Explicit(rows) => {
                for (j, row) in rows.iter().enumerate() {
                    if row.len() != n {
                        return Err(FuzzyError::Structure(format!(
                            "rules[{j}] has {} antecedents, expected one per input ({n})",
                            row.len()
                        )));
                    }
                    for (i, &s) in row.iter().enumerate() {
                        if s >= counts[i] {
                            return Err(FuzzyError::Structure(format!(
                                "rules[{j}][{i}] = {s}: input `{}` has only {} sets",
                                self.inputs[i].name, counts[i]
                            )));
                        }
                    }
                }
                rows.clone()
            }
        };
        if rules.is_empty() {
            return Err(FuzzyError::Structure("rule base has no rules".into()));
        }
        Ok(rules)
    }

    /// Checks every set (finite parameters, LMF policy on its input's domain) and the rules.
    pub fn validate(&self, field: &str) -> Result<(), FuzzyError> {
        for (i, input) in self.inputs.iter().enumerate() {
            let [a, b] = input.domain;
            sbw_config::require(
                a.is_finite() && b.is_finite() && a < b,
                &format!("{field}.inputs[{i}].domain"),
                format!("[{a}, {b}]"),
                "must be a finite interval [min, max] with min < max",
            )?;
            for (s, set) in input.sets.iter().enumerate() {
                set.validate(
                    &format!("{field}.inputs[{i}].sets[{s}]"),
                    self.lower_policy,
                    (a, b),
                )?;
            }
        }
        self.antecedents().map(|_| ())
    }
}

/// An IT2 rule base ready for evaluation, with preallocated membership and firing buffers.
#[derive(Clone, Debug)]
pub struct It2RuleBase {
    tnorm: TNorm,
    sets: Vec<It2Set>,
    /// Every set's UMF and LMF, evaluated together (the IT2 firing).
    lanes: MembershipLanes,
    /// The UMFs alone (the type-1 firing of [`Self::fire_upper`]).
    upper_lanes: MembershipLanes,
    /// Rule j, input i at j·n + i: where its antecedent's UMF and LMF are in `lanes`' values,
    /// and its UMF in `upper_lanes`'.
    antecedents: Vec<Antecedent>,
    n: usize,
    f_lo: Vec<f64>,
    f_hi: Vec<f64>,
}

/// Where one antecedent's membership values are.
#[derive(Clone, Copy, Debug)]
struct Antecedent {
    upper: usize,
    lower: usize,
    upper_only: usize,
}

impl It2RuleBase {
    /// Validates `config` and allocates every buffer.
    pub fn new(config: &RuleBaseConfig) -> Result<Self, FuzzyError> {
        config.validate("rule_base")?;
        let rows = config.antecedents()?;
        let n = config.inputs.len();
        let mut offsets = Vec::with_capacity(n);
        let mut sets = Vec::new();
        let mut inputs = Vec::new();
        for (i, input) in config.inputs.iter().enumerate() {
            offsets.push(sets.len());
            sets.extend(input.sets.iter().copied());
            inputs.extend(input.sets.iter().map(|_| i));
        }
        // UMF of set s at s, LMF at S + s.
        let uppers: Vec<_> = sets
            .iter()
            .zip(&inputs)
            .map(|(set, &i)| (i, set.upper))
            .collect();
        let lowers = sets.iter().zip(&inputs).map(|(set, &i)| (i, set.lower));
        let functions: Vec<_> = uppers.iter().copied().chain(lowers).collect();
        let (lanes, upper_lanes) = (
            MembershipLanes::new(&functions),
            MembershipLanes::new(&uppers),
        );
        let antecedents = rows
            .iter()
            .flat_map(|row| row.iter().enumerate().map(|(i, &s)| offsets[i] + s))
            .map(|s| Antecedent {
                upper: lanes.index(s),
                lower: lanes.index(sets.len() + s),
                upper_only: upper_lanes.index(s),
            })
            .collect();
        let m = rows.len();
        Ok(It2RuleBase {
            tnorm: config.tnorm,
            sets,
            lanes,
            upper_lanes,
            antecedents,
            n,
            f_lo: vec![0.0; m],
            f_hi: vec![0.0; m],
        })
    }

    /// Number of rules M.
    pub fn rules(&self) -> usize {
        self.f_lo.len()
    }

    /// Number of inputs n.
    pub fn inputs(&self) -> usize {
        self.n
    }

    fn check_input(&self, x: &[f64]) -> Result<(), FuzzyError> {
        if x.len() != self.n {
            return Err(FuzzyError::LengthMismatch {
                what: "inputs",
                expected: self.n,
                got: x.len(),
            });
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(FuzzyError::NonFiniteInput {
                input: i,
                value: x[i],
            });
        }
        Ok(())
    }

    /// The IT2 sets, all inputs concatenated.
    pub fn sets(&self) -> &[It2Set] {
        &self.sets
    }

    /// Firing intervals [f̲ʲ, f̄ʲ] of every rule at x (Eq. 13, singleton fuzzifier). Each set
    /// is evaluated once, however many rules use it.
    pub fn fire(&mut self, x: &[f64]) -> Result<(&[f64], &[f64]), FuzzyError> {
        self.check_input(x)?;
        let mu = self.lanes.eval(x);
        let rules = rows(&self.antecedents, self.n);
        for (ante, (f_lo, f_hi)) in rules.zip(self.f_lo.iter_mut().zip(&mut self.f_hi)) {
            let (mut lo, mut hi) = (1.0, 1.0);
            for a in ante {
                let upper = mu[a.upper];
                hi = self.tnorm.apply(hi, upper);
                // LMF clipped to the UMF, as in It2Set::eval.
                lo = self.tnorm.apply(lo, mu[a.lower].min(upper));
            }
            *f_lo = lo;
            *f_hi = hi;
        }
        Ok((&self.f_lo, &self.f_hi))
    }

    /// Type-1 firing strengths from the upper membership functions only (the AT1FLSC of
    /// Section 5 uses "the upper bound of the corresponding membership function").
    pub fn fire_upper(&mut self, x: &[f64]) -> Result<&[f64], FuzzyError> {
        self.check_input(x)?;
        let mu = self.upper_lanes.eval(x);
        let rules = rows(&self.antecedents, self.n);
        for (ante, (f_lo, f_hi)) in rules.zip(self.f_lo.iter_mut().zip(&mut self.f_hi)) {
            *f_hi = ante
                .iter()
                .fold(1.0, |f, a| self.tnorm.apply(f, mu[a.upper_only]));
            *f_lo = *f_hi;
        }
        Ok(&self.f_hi)
    }
}

/// The antecedents of each rule, `n` at a time. Not `chunks_exact`, whose count is an integer
/// division (tens of cycles, in every step).
fn rows(antecedents: &[Antecedent], n: usize) -> impl Iterator<Item = &[Antecedent]> {
    let mut rest = antecedents;
    std::iter::from_fn(move || {
        let (row, tail) = rest.split_at_checked(n)?;
        rest = tail;
        Some(row)
    })
}

/// IT2 or type-1 evaluation of the same antecedents.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FuzzyType {
    /// Interval type-2: firing intervals and type reduction (AIT2FLSC).
    #[default]
    It2,
    /// Type-1 sets equal to the IT2 upper membership functions (AT1FLSC).
    Type1Upper,
}

/// A complete zero-order TSK fuzzy logic system: rule base, type reducer and scratch.
///
/// `eval(x, Θ)` returns y = ½Θᵀ(ξ_l + ξ_r) and leaves ξ_l, ξ_r (original rule order) available.
#[derive(Clone, Debug)]
pub struct TskFls {
    rule_base: It2RuleBase,
    workspace: TypeReductionWorkspace,
    reducer: TypeReducer,
    fuzzy_type: FuzzyType,
}

impl TskFls {
    /// Builds the system; allocates everything it will ever need.
    pub fn new(
        config: &RuleBaseConfig,
        reducer: TypeReducer,
        fuzzy_type: FuzzyType,
    ) -> Result<Self, FuzzyError> {
        let rule_base = It2RuleBase::new(config)?;
        let workspace = TypeReductionWorkspace::new(rule_base.rules());
        Ok(TskFls {
            rule_base,
            workspace,
            reducer,
            fuzzy_type,
        })
    }

    /// Number of rules M (the length of Θ).
    pub fn rules(&self) -> usize {
        self.rule_base.rules()
    }

    /// IT2 or type-1.
    pub fn fuzzy_type(&self) -> FuzzyType {
        self.fuzzy_type
    }

    /// Evaluates the system at x with consequents `theta`.
    pub fn eval(&mut self, x: &[f64], theta: &[f64]) -> Result<TypeReduced, FuzzyError> {
        match self.fuzzy_type {
            FuzzyType::It2 => {
                let (lo, hi) = self.rule_base.fire(x)?;
                self.workspace.reduce(self.reducer, theta, lo, hi)
            }
            FuzzyType::Type1Upper => {
                let f = self.rule_base.fire_upper(x)?;
                self.workspace.reduce_type1(theta, f)
            }
        }
    }

    /// ξ_l of the last evaluation (original rule order).
    pub fn xi_l(&self) -> &[f64] {
        self.workspace.xi_l()
    }

    /// ξ_r of the last evaluation (original rule order).
    pub fn xi_r(&self) -> &[f64] {
        self.workspace.xi_r()
    }

    /// The rule base (firing buffers of the last evaluation included).
    pub fn rule_base(&self) -> &It2RuleBase {
        &self.rule_base
    }
}

#[cfg(test)]
mod tests {
    use super::super::membership::MembershipFunction;
    use super::*;

    fn two_input_config(rules: RuleLayout) -> RuleBaseConfig {
        let g = |m: f64| It2Set::gaussian_uncertain_width(m, 0.5, 1.0);
        RuleBaseConfig {
            tnorm: TNorm::Product,
            lower_policy: LowerPolicy::Reject,
            inputs: vec![
                InputConfig {
                    name: "x1".into(),
                    domain: [-3.0, 3.0],
                    sets: vec![g(-1.0), g(1.0)],
                },
                InputConfig {
                    name: "x2".into(),
                    domain: [-3.0, 3.0],
                    sets: vec![g(-2.0), g(0.0), g(2.0)],
                },
            ],
            rules,
        }
    }

    #[test]
    fn grid_layout_enumerates_all_combinations() {
        let cfg = two_input_config(RuleLayout::Grid);
        let rows = cfg.antecedents().expect("valid");
        assert_eq!(rows.len(), 6);
        assert_eq!(rows[0], vec![0, 0]);
        assert_eq!(rows[5], vec![1, 2]);
        assert!(
            two_input_config(RuleLayout::Diagonal)
                .validate("rb")
                .is_err()
        );
    }

    #[test]
    fn firing_is_tnorm_of_memberships() {
        let mut cfg = two_input_config(RuleLayout::Explicit(vec![vec![0, 2], vec![1, 1]]));
        let x = [0.3, 0.7];
        for tnorm in [TNorm::Product, TNorm::Minimum] {
            cfg.tnorm = tnorm;
            let mut rb = It2RuleBase::new(&cfg).expect("valid");
            let (lo, hi) = rb.fire(&x).expect("finite");
            let (lo, hi) = (lo.to_vec(), hi.to_vec());
            let a = cfg.inputs[0].sets[0].eval(x[0]);
            let b = cfg.inputs[1].sets[2].eval(x[1]);
            assert!((lo[0] - tnorm.apply(a.0, b.0)).abs() < 1e-15);
            assert!((hi[0] - tnorm.apply(a.1, b.1)).abs() < 1e-15);
            let up = rb.fire_upper(&x).expect("finite");
            assert_eq!(up[0], hi[0]);
        }
    }

    #[test]
    fn explicit_rules_are_checked() {
        let cfg = two_input_config(RuleLayout::Explicit(vec![vec![0, 3]]));
        let msg = cfg.validate("rb").unwrap_err().to_string();
        assert!(msg.contains("rules[0][1] = 3"), "{msg}");
        let cfg = two_input_config(RuleLayout::Explicit(vec![vec![0]]));
        assert!(cfg.validate("rb").is_err());
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut rb = It2RuleBase::new(&two_input_config(RuleLayout::Grid)).expect("valid");
        assert!(rb.fire(&[0.0]).is_err());
        assert!(rb.fire(&[0.0, f64::NAN]).is_err());
    }

    #[test]
    fn tsk_type1_is_weighted_average_of_upper_firing() {
        let cfg = two_input_config(RuleLayout::Grid);
        let theta = [1.0, -2.0, 3.0, 0.5, 4.0, -1.0];
        let mut t1 = TskFls::new(&cfg, TypeReducer::Eiasc, FuzzyType::Type1Upper).expect("ok");
        let mut it2 = TskFls::new(&cfg, TypeReducer::Eiasc, FuzzyType::It2).expect("ok");
        let x = [0.2, -0.4];
        let y1 = t1.eval(&x, &theta).expect("ok");
        let f = t1.rule_base().f_hi.clone();
        let want = f.iter().zip(&theta).map(|(f, b)| f * b).sum::<f64>() / f.iter().sum::<f64>();
        assert!((y1.y() - want).abs() < 1e-14);
        let y2 = it2.eval(&x, &theta).expect("ok");
        assert!(y2.y_l <= want + 1e-12 && want <= y2.y_r + 1e-12);
        let recon: f64 = 0.5
            * theta
                .iter()
                .zip(it2.xi_l().iter().zip(it2.xi_r()))
                .map(|(t, (l, r))| t * (l + r))
                .sum::<f64>();
        assert!((recon - y2.y()).abs() < 1e-12);
    }

    #[test]
    fn rule_base_config_from_toml() {
        let text = r#"
            tnorm = "minimum"
            lower_policy = "reject"
            rules = "grid"
            [[inputs]]
            name = "a"
            domain = [-1.0, 1.0]
            sets = [
              { upper = { kind = "triangular", left = -1.0, peak = 0.0, right = 1.0 },
                lower = { kind = "triangular", left = -0.5, peak = 0.0, right = 0.5 } },
            ]
        "#;
        let cfg: RuleBaseConfig = toml::from_str(text).expect("parses");
        assert_eq!(cfg.tnorm, TNorm::Minimum);
        assert!(matches!(
            cfg.inputs[0].sets[0].upper,
            MembershipFunction::Triangular { .. }
        ));
        assert!(It2RuleBase::new(&cfg).is_ok());
        let explicit = "rules = { explicit = [[0]] }\ninputs = []";
        let cfg: RuleBaseConfig = toml::from_str(explicit).expect("parses");
        assert_eq!(cfg.rules, RuleLayout::Explicit(vec![vec![0]]));
    }
}
