//! Membership functions: type-1 shapes and interval type-2 sets (Section 3.1, Eqs. 7-11).
//!
//! An interval type-2 (IT2) set is described by its footprint of uncertainty, i.e. by the pair
//! (UMF, LMF) of Eq. 10: [`It2Set`] `{ upper, lower }`. Every shape here is a plain type-1
//! [`MembershipFunction`]; the classic IT2 families (Gaussian with uncertain mean, Gaussian with
//! uncertain width) are built from them by constructors on [`It2Set`].

use sbw_config::{FieldError, require};
use serde::{Deserialize, Serialize};

use super::error::FuzzyError;

/// A type-1 membership function μ(x) ∈ [0, 1].
///
/// Parameters are in the units of the input variable. In TOML a shape is a table with a `kind`
/// tag, e.g. `{ kind = "gaussian", mean = 0.0, sigma = 0.03 }`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MembershipFunction {
    /// μ(x) = exp(−(x − mean)² / (2 sigma²)).
    ///
    /// The paper writes its Gaussians as exp(−a (x − c)²); that is `sigma = 1/√(2a)`, see
    /// [`MembershipFunction::gaussian_coefficient`].
    Gaussian {
        /// Centre c.
        mean: f64,
        /// Standard deviation σ > 0.
        sigma: f64,
    },
    /// μ(x) = 1 / (1 + exp(−slope (x − center))). A negative slope gives a decreasing
    /// (left-shoulder) set: the paper's 1/(1 + exp(72 (x + 0.02))) is
    /// `{ center = -0.02, slope = -72 }`.
    Sigmoid {
        /// Inflection point (μ = 1/2).
        center: f64,
        /// Steepness; non-zero.
        slope: f64,
    },
    /// Triangle with feet `left`, `right` and apex `peak` (μ(peak) = 1).
    /// `left == peak` or `peak == right` gives a vertical edge (a shoulder of a partition).
    Triangular {
        /// Left foot.
        left: f64,
        /// Apex.
        peak: f64,
        /// Right foot.
        right: f64,
    },
    /// Trapezoid with feet `left`, `right` and plateau [`left_top`, `right_top`] where μ = 1.
    Trapezoidal {
        /// Left foot.
        left: f64,
        /// Start of the plateau.
        left_top: f64,
        /// End of the plateau.
        right_top: f64,
        /// Right foot.
        right: f64,
    },
    /// Pointwise maximum of the Gaussians exp(−(x − m)²/(2σ²)) over m ∈ [`left_mean`,
    /// `right_mean`]: 1 on the interval, Gaussian tails outside. The UMF of a Gaussian set
    /// with uncertain mean.
    GaussianMaxOverMean {
        /// Smallest mean m1.
        left_mean: f64,
        /// Largest mean m2 ≥ m1.
        right_mean: f64,
        /// Common standard deviation σ > 0.
        sigma: f64,
    },
    /// Pointwise minimum of the same family: the Gaussian of the farther mean, peaking at
    /// the midpoint with height exp(−(m2 − m1)²/(8σ²)). The LMF of a Gaussian set with
    /// uncertain mean.
    GaussianMinOverMean {
        /// Smallest mean m1.
        left_mean: f64,
        /// Largest mean m2 ≥ m1.
        right_mean: f64,
        /// Common standard deviation σ > 0.
        sigma: f64,
    },
}

fn finite(field: &str, name: &str, v: f64) -> Result<(), FuzzyError> {
    sbw_config::finite(&format!("{field}.{name}"), v)?;
    Ok(())
}

fn positive(field: &str, name: &str, v: f64) -> Result<(), FuzzyError> {
    sbw_config::positive(&format!("{field}.{name}"), v)?;
    Ok(())
}

fn ordered(field: &str, names: [&str; 2], a: f64, b: f64) -> Result<(), FuzzyError> {
    let reason = if names[0] == "left" {
        "must not be smaller than `left`"
    } else {
        "must not be smaller than the previous breakpoint"
    };
    require(a <= b, &format!("{field}.{}", names[1]), b, reason)?;
    Ok(())
}

impl MembershipFunction {
    /// The paper's Gaussian exp(−a (x − c)²) (Section 5, Step 2).
    pub fn gaussian_coefficient(center: f64, a: f64) -> Self {
        MembershipFunction::Gaussian {
            mean: center,
            sigma: (0.5 / a).sqrt(),
        }
    }

    /// The paper's sigmoid 1/(1 + exp(a (x − c))) (Section 5, Step 2): slope −a.
    pub fn sigmoid_paper(a: f64, center: f64) -> Self {
        MembershipFunction::Sigmoid { center, slope: -a }
    }

    /// μ(x). Never NaN for finite x and validated parameters; the result is in [0, 1].
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        match *self {
            MembershipFunction::Gaussian { mean, sigma } => {
                let d = (x - mean) / sigma;
                (-0.5 * d * d).exp()
            }
            MembershipFunction::Sigmoid { center, slope } => {
                // exp overflows to +inf for large arguments; 1/(1+inf) = 0 is the right limit.
                1.0 / (1.0 + (-slope * (x - center)).exp())
            }
            MembershipFunction::Triangular { left, peak, right } => {
                if x < left || x > right {
                    0.0
                } else if x < peak {
                    (x - left) / (peak - left)
                } else if x > peak {
                    (right - x) / (right - peak)
                } else {
                    1.0
                }
            }
            MembershipFunction::Trapezoidal {
                left,
                left_top,
                right_top,
                right,
            } => {
                if x < left || x > right {
                    0.0
                } else if x < left_top {
                    (x - left) / (left_top - left)
                } else if x > right_top {
                    (right - x) / (right - right_top)
                } else {
                    1.0
                }
            }
            MembershipFunction::GaussianMaxOverMean {
                left_mean,
                right_mean,
                sigma,
            } => {
                let d = if x < left_mean {
                    (x - left_mean) / sigma
                } else if x > right_mean {
                    (x - right_mean) / sigma
                } else {
                    return 1.0;
                };
                (-0.5 * d * d).exp()
            }
            MembershipFunction::GaussianMinOverMean {
                left_mean,
                right_mean,
                sigma,
            } => {
                let far = if x <= 0.5 * (left_mean + right_mean) {
                    right_mean
                } else {
                    left_mean
                };
                let d = (x - far) / sigma;
                (-0.5 * d * d).exp()
            }
        }
    }

    /// Rejects non-finite, non-positive widths and unordered breakpoints, naming `field`.
    pub fn validate(&self, field: &str) -> Result<(), FuzzyError> {
        match *self {
            MembershipFunction::Gaussian { mean, sigma } => {
                finite(field, "mean", mean)?;
                positive(field, "sigma", sigma)
            }
            MembershipFunction::Sigmoid { center, slope } => {
                finite(field, "center", center)?;
                finite(field, "slope", slope)?;
                require(
                    slope != 0.0,
                    &format!("{field}.slope"),
                    slope,
                    "must be non-zero",
                )?;
                Ok(())
            }
            MembershipFunction::Triangular { left, peak, right } => {
                finite(field, "left", left)?;
                finite(field, "peak", peak)?;
                finite(field, "right", right)?;
                ordered(field, ["left", "peak"], left, peak)?;
                ordered(field, ["peak", "right"], peak, right)?;
                require(
                    left != right,
                    &format!("{field}.right"),
                    right,
                    "must be greater than `left` (empty support)",
                )?;
                Ok(())
            }
            MembershipFunction::Trapezoidal {
                left,
                left_top,
                right_top,
                right,
            } => {
                finite(field, "left", left)?;
                finite(field, "left_top", left_top)?;
                finite(field, "right_top", right_top)?;
                finite(field, "right", right)?;
                ordered(field, ["left", "left_top"], left, left_top)?;
                ordered(field, ["left_top", "right_top"], left_top, right_top)?;
                ordered(field, ["right_top", "right"], right_top, right)
            }
            MembershipFunction::GaussianMaxOverMean {
                left_mean,
                right_mean,
                sigma,
            }
            | MembershipFunction::GaussianMinOverMean {
                left_mean,
                right_mean,
                sigma,
            } => {
                finite(field, "left_mean", left_mean)?;
                finite(field, "right_mean", right_mean)?;
                ordered(field, ["left", "right_mean"], left_mean, right_mean)?;
                positive(field, "sigma", sigma)
            }
        }
    }

    /// Points where the shape changes character (centres, breakpoints), used to place the
    /// samples of the LMF ≤ UMF check.
    fn landmarks(&self) -> [f64; 4] {
        match *self {
            MembershipFunction::Gaussian { mean, .. } => [mean; 4],
            MembershipFunction::Sigmoid { center, .. } => [center; 4],
            MembershipFunction::Triangular { left, peak, right } => [left, peak, right, peak],
            MembershipFunction::Trapezoidal {
                left,
                left_top,
                right_top,
                right,
            } => [left, left_top, right_top, right],
            MembershipFunction::GaussianMaxOverMean {
                left_mean,
                right_mean,
                ..
            }
            | MembershipFunction::GaussianMinOverMean {
                left_mean,
                right_mean,
                ..
            } => [
                left_mean,
                right_mean,
                0.5 * (left_mean + right_mean),
                left_mean,
            ],
        }
    }
}

/// What to do with an IT2 set whose lower membership function exceeds its upper one.
///
/// The paper's Section 5 sigmoids do exactly that for |x| > 1.03 (slopes 72 vs 70), far outside
/// the operating range of the observer errors; its presets therefore use [`LowerPolicy::Clip`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LowerPolicy {
    /// Refuse the set at construction if μ̲ > μ̄ anywhere on the checked domain.
    Reject,
    /// Accept it and evaluate μ̲ as min(μ̲, μ̄).
    #[default]
    Clip,
}

/// An interval type-2 fuzzy set, given by its upper and lower membership functions (Eq. 10).
///
/// [`It2Set::eval`] always returns `lower ≤ upper` (the lower value is clipped); the
/// [`LowerPolicy::Reject`] check at construction makes that clipping a no-op on the domain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct It2Set {
    /// UMF μ̄.
    pub upper: MembershipFunction,
    /// LMF μ̲.
    pub lower: MembershipFunction,
}

/// Samples of the LMF ≤ UMF check on the domain (in addition to the sets' landmarks).
const CHECK_SAMPLES: usize = 4097;

impl It2Set {
    /// A set from its UMF and LMF.
    pub fn new(upper: MembershipFunction, lower: MembershipFunction) -> Self {
        It2Set { upper, lower }
    }

    /// A degenerate IT2 set equal to a type-1 set (no footprint of uncertainty).
    pub fn type1(mf: MembershipFunction) -> Self {
        It2Set {
            upper: mf,
            lower: mf,
        }
    }

    /// Gaussian with uncertain mean m ∈ [m1, m2] and fixed σ.
    pub fn gaussian_uncertain_mean(m1: f64, m2: f64, sigma: f64) -> Self {
        It2Set {
            upper: MembershipFunction::GaussianMaxOverMean {
                left_mean: m1,
                right_mean: m2,
                sigma,
            },
            lower: MembershipFunction::GaussianMinOverMean {
                left_mean: m1,
                right_mean: m2,
                sigma,
            },
        }
    }

    /// Gaussian with fixed mean and uncertain σ ∈ [σ1, σ2]: UMF uses σ2, LMF σ1.
    pub fn gaussian_uncertain_width(mean: f64, sigma1: f64, sigma2: f64) -> Self {
        It2Set {
            upper: MembershipFunction::Gaussian {
                mean,
                sigma: sigma2,
            },
            lower: MembershipFunction::Gaussian {
                mean,
                sigma: sigma1,
            },
        }
    }

    /// (μ̲(x), μ̄(x)) with μ̲ clipped to μ̄.
    #[inline]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let hi = self.upper.eval(x);
        let lo = self.lower.eval(x);
        (lo.min(hi), hi)
    }

    /// The largest excess μ̲(x) − μ̄(x) found on `domain` and the point where it occurs, or
    /// `None` if the lower function never exceeds the upper one there (relative tolerance
    /// 1e-9, so tiny excesses in the tails count).
    ///
    /// The check samples 4097 evenly spaced points of the domain plus both sets' landmarks
    /// (centres, breakpoints) that fall inside it; it is a numerical check, not a proof.
    pub fn max_lower_excess(&self, domain: (f64, f64)) -> Option<(f64, f64)> {
        let (a, b) = domain;
        let mut worst: Option<(f64, f64)> = None;
        let mut probe = |x: f64| {
            let (lo, hi) = (self.lower.eval(x), self.upper.eval(x));
            let excess = lo - hi;
            // Relative test: the paper's sigmoid pair crosses where both are ~1e-45, and such a
            // crossing is still a crossing; 1e-9 tolerates rounding where both coincide.
            if excess > 1e-9 * hi && excess > 0.0 && worst.is_none_or(|(w, _)| excess > w) {
                worst = Some((excess, x));
            }
        };
        for i in 0..CHECK_SAMPLES {
            let x = a + (b - a) * (i as f64) / ((CHECK_SAMPLES - 1) as f64);
            probe(x);
        }
        for x in self
            .upper
            .landmarks()
            .into_iter()
            .chain(self.lower.landmarks())
        {
            if x >= a && x <= b {
                probe(x);
            }
        }
        worst
    }

    /// Validates both functions and applies the [`LowerPolicy`] on `domain`.
    pub fn validate(
        &self,
        field: &str,
        policy: LowerPolicy,
        domain: (f64, f64),
    ) -> Result<(), FuzzyError> {
        self.upper.validate(&format!("{field}.upper"))?;
        self.lower.validate(&format!("{field}.lower"))?;
        if policy == LowerPolicy::Reject
            && let Some((excess, x)) = self.max_lower_excess(domain)
        {
            return Err(FieldError::without_value(
                field,
                format!(
                    "lower membership exceeds upper by {excess:.3e} at x = {x} \
                         (lower_policy = \"reject\"; use \"clip\" to accept it clipped)"
                ),
            )
            .into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn paper_shapes_match_their_printed_formulas() {
        let g = MembershipFunction::gaussian_coefficient(-0.02, 500.0);
        let s = MembershipFunction::sigmoid_paper(72.0, -0.02);
        for x in [-0.3f64, -0.05, -0.02, 0.0, 0.013, 0.2] {
            let want_g = (-(500.0 * (x + 0.02) * (x + 0.02))).exp();
            let want_s = 1.0 / (1.0 + (72.0 * (x + 0.02)).exp());
            assert!((g.eval(x) - want_g).abs() < 1e-14, "gaussian at {x}");
            assert!((s.eval(x) - want_s).abs() < 1e-14, "sigmoid at {x}");
        }
    }

    #[test]
    fn paper_sigmoid_pair_crosses_at_1_03() {
        // Section 5, set 1: upper 1/(1+exp(72(x+0.02))), lower 1/(1+exp(70(x+0.05))).
        let set = It2Set::new(
            MembershipFunction::sigmoid_paper(72.0, -0.02),
            MembershipFunction::sigmoid_paper(70.0, -0.05),
        );
        assert!(set.max_lower_excess((-1.0, 1.0)).is_none());
        let (excess, x) = set.max_lower_excess((-1.0, 2.0)).expect("crosses");
        assert!(excess > 0.0 && x > 1.03);
        assert!(set.validate("s", LowerPolicy::Reject, (-2.0, 2.0)).is_err());
        assert!(set.validate("s", LowerPolicy::Clip, (-2.0, 2.0)).is_ok());
        let (lo, hi) = set.eval(1.5);
        assert!(lo <= hi);
    }

    #[test]
    fn sigmoid_extremes_are_finite() {
        let s = MembershipFunction::Sigmoid {
            center: 0.0,
            slope: 1e6,
        };
        assert_eq!(s.eval(-1.0), 0.0);
        assert_eq!(s.eval(1.0), 1.0);
    }

    #[test]
    fn triangle_and_trapezoid_shapes() {
        let t = MembershipFunction::Triangular {
            left: -1.0,
            peak: 0.0,
            right: 2.0,
        };
        assert_eq!(t.eval(-2.0), 0.0);
        assert_eq!(t.eval(-0.5), 0.5);
        assert_eq!(t.eval(0.0), 1.0);
        assert_eq!(t.eval(1.0), 0.5);
        assert_eq!(t.eval(2.5), 0.0);
        let shoulder = MembershipFunction::Triangular {
            left: 0.0,
            peak: 0.0,
            right: 1.0,
        };
        assert_eq!(shoulder.eval(0.0), 1.0);
        let z = MembershipFunction::Trapezoidal {
            left: 0.0,
            left_top: 1.0,
            right_top: 2.0,
            right: 4.0,
        };
        assert_eq!(z.eval(0.5), 0.5);
        assert_eq!(z.eval(1.5), 1.0);
        assert_eq!(z.eval(3.0), 0.5);
        assert_eq!(z.eval(5.0), 0.0);
    }

    #[test]
    fn uncertain_mean_and_width() {
        let s = It2Set::gaussian_uncertain_mean(-0.1, 0.1, 0.2);
        assert_eq!(s.upper.eval(0.05), 1.0);
        let (lo, hi) = s.eval(0.0);
        assert!((lo - (-0.5f64 * 0.25).exp()).abs() < 1e-15);
        assert_eq!(hi, 1.0);
        assert!(s.validate("s", LowerPolicy::Reject, (-5.0, 5.0)).is_ok());
        let w = It2Set::gaussian_uncertain_width(0.0, 0.1, 0.3);
        assert!(w.validate("w", LowerPolicy::Reject, (-5.0, 5.0)).is_ok());
        let bad = It2Set::gaussian_uncertain_width(0.0, 0.3, 0.1);
        let err = bad
            .validate("w", LowerPolicy::Reject, (-5.0, 5.0))
            .unwrap_err();
        assert!(err.to_string().contains("w"), "{err}");
    }

    #[test]
    fn validation_names_field_and_value() {
        let g = MembershipFunction::Gaussian {
            mean: 0.0,
            sigma: -1.0,
        };
        let msg = g
            .validate("inputs[0].sets[2].upper")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("inputs[0].sets[2].upper.sigma") && msg.contains("-1"),
            "{msg}"
        );
        let nan = MembershipFunction::Sigmoid {
            center: f64::NAN,
            slope: 1.0,
        };
        assert!(nan.validate("x").is_err());
        let tri = MembershipFunction::Triangular {
            left: 1.0,
            peak: 0.0,
            right: 2.0,
        };
        assert!(tri.validate("t").is_err());
    }

    #[test]
    fn toml_round_trip_and_unknown_fields() {
        #[derive(Serialize, Deserialize, Debug, PartialEq)]
        struct W {
            set: It2Set,
        }
        let text = r#"
            [set]
            upper = { kind = "gaussian", mean = 0.0, sigma = 0.5 }
            lower = { kind = "sigmoid", center = 0.1, slope = -3.0 }
        "#;
        let w: W = toml::from_str(text).expect("parses");
        assert_eq!(
            w.set.upper,
            MembershipFunction::Gaussian {
                mean: 0.0,
                sigma: 0.5
            }
        );
        let back: W = toml::from_str(&toml::to_string(&w).expect("ser")).expect("de");
        assert_eq!(back, w);
        let typo = r#"
            [set]
            upper = { kind = "gaussian", mean = 0.0, sigmaa = 0.5 }
            lower = { kind = "gaussian", mean = 0.0, sigma = 0.5 }
        "#;
        assert!(toml::from_str::<W>(typo).is_err());
    }

    fn any_mf() -> impl Strategy<Value = MembershipFunction> {
        prop_oneof![
            (-2.0..2.0f64, 0.01..2.0f64)
                .prop_map(|(mean, sigma)| MembershipFunction::Gaussian { mean, sigma }),
            (-2.0..2.0f64, prop_oneof![-100.0..-0.1f64, 0.1..100.0f64])
                .prop_map(|(center, slope)| MembershipFunction::Sigmoid { center, slope }),
            (-2.0..2.0f64, 0.0..1.0f64, 0.0..1.0f64).prop_map(|(p, a, b)| {
                MembershipFunction::Triangular {
                    left: p - a - 1e-3,
                    peak: p,
                    right: p + b,
                }
            }),
            (-2.0..2.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64).prop_map(|(p, a, b, c)| {
                MembershipFunction::Trapezoidal {
                    left: p - a,
                    left_top: p,
                    right_top: p + b,
                    right: p + b + c,
                }
            }),
            (-2.0..2.0f64, 0.0..1.0f64, 0.01..2.0f64).prop_map(|(m, w, sigma)| {
                MembershipFunction::GaussianMaxOverMean {
                    left_mean: m,
                    right_mean: m + w,
                    sigma,
                }
            }),
            (-2.0..2.0f64, 0.0..1.0f64, 0.01..2.0f64).prop_map(|(m, w, sigma)| {
                MembershipFunction::GaussianMinOverMean {
                    left_mean: m,
                    right_mean: m + w,
                    sigma,
                }
            }),
        ]
    }

    proptest! {
        #[test]
        fn memberships_are_in_unit_interval(mf in any_mf(), x in -1e3..1e3f64) {
            prop_assert!(mf.validate("mf").is_ok());
            let m = mf.eval(x);
            prop_assert!((0.0..=1.0).contains(&m), "{mf:?} at {x}: {m}");
        }

        #[test]
        fn it2_eval_keeps_lower_below_upper(a in any_mf(), b in any_mf(), x in -10.0..10.0f64) {
            let (lo, hi) = It2Set::new(a, b).eval(x);
            prop_assert!(lo <= hi && lo >= 0.0 && hi <= 1.0);
        }

        #[test]
        fn uncertain_mean_lower_is_min_of_extreme_gaussians(m in -1.0..1.0f64, w in 0.0..1.0f64,
                                                           s in 0.05..1.0f64, x in -3.0..3.0f64) {
            let set = It2Set::gaussian_uncertain_mean(m, m + w, s);
            let g = |c: f64| (-0.5 * ((x - c) / s).powi(2)).exp();
            let (lo, hi) = set.eval(x);
            prop_assert!((lo - g(m).min(g(m + w))).abs() < 1e-12);
            let hi_want = if x < m { g(m) } else if x > m + w { g(m + w) } else { 1.0 };
            prop_assert!((hi - hi_want).abs() < 1e-12);
        }
    }
}
