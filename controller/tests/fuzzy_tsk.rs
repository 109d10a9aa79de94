//! Public-API properties of complete zero-order TSK systems over random rule bases: n = 1..3
//! inputs, random IT2 sets of every family, both t-norms, every reducer.

use proptest::prelude::*;
use sbw_controller::fuzzy::type_reduction::brute_force;
use sbw_controller::fuzzy::{
    FuzzyType, InputConfig, It2RuleBase, It2Set, LowerPolicy, MembershipFunction, RuleBaseConfig,
    RuleLayout, TNorm, TskFls, TypeReducer,
};

fn any_set() -> impl Strategy<Value = It2Set> {
    prop_oneof![
        (-1.0..1.0f64, 0.05..0.5f64, 1.0..3.0f64)
            .prop_map(|(m, s, f)| It2Set::gaussian_uncertain_width(m, s, s * f)),
        (-1.0..1.0f64, 0.0..0.5f64, 0.05..0.5f64)
            .prop_map(|(m, w, s)| It2Set::gaussian_uncertain_mean(m, m + w, s)),
        (-1.0..1.0f64, 0.1..1.0f64, 0.0..0.9f64).prop_map(|(p, w, shrink)| {
            It2Set::new(
                MembershipFunction::Triangular {
                    left: p - w,
                    peak: p,
                    right: p + w,
                },
                MembershipFunction::Triangular {
                    left: p - w * (1.0 - shrink),
                    peak: p,
                    right: p + w * (1.0 - shrink),
                },
            )
        }),
        (-1.0..1.0f64, 0.1..0.5f64).prop_map(|(p, w)| {
            It2Set::new(
                MembershipFunction::Trapezoidal {
                    left: p - 2.0 * w,
                    left_top: p - w,
                    right_top: p + w,
                    right: p + 2.0 * w,
                },
                MembershipFunction::Trapezoidal {
                    left: p - 1.5 * w,
                    left_top: p - 0.5 * w,
                    right_top: p + 0.5 * w,
                    right: p + 1.5 * w,
                },
            )
        }),
        (-1.0..1.0f64, 1.0..30.0f64, 0.0..0.3f64).prop_map(|(c, a, d)| {
            // Same slope, lower shifted right: LMF ≤ UMF everywhere.
            It2Set::new(
                MembershipFunction::Sigmoid {
                    center: c,
                    slope: a,
                },
                MembershipFunction::Sigmoid {
                    center: c + d,
                    slope: a,
                },
            )
        }),
    ]
}

fn system() -> impl Strategy<Value = (RuleBaseConfig, Vec<f64>, Vec<f64>)> {
    (1usize..=3, 1usize..=4).prop_flat_map(|(n, per)| {
        let inputs = proptest::collection::vec(proptest::collection::vec(any_set(), per), n);
        let tnorm = prop_oneof![Just(TNorm::Product), Just(TNorm::Minimum)];
        let x = proptest::collection::vec(-1.5..1.5f64, n);
        let m = per.pow(n as u32);
        let theta = proptest::collection::vec(-500.0..500.0f64, m);
        (inputs, tnorm, x, theta).prop_map(|(inputs, tnorm, x, theta)| {
            let cfg = RuleBaseConfig {
                tnorm,
                lower_policy: LowerPolicy::Reject,
                inputs: inputs
                    .into_iter()
                    .enumerate()
                    .map(|(i, sets)| InputConfig {
                        name: format!("x{i}"),
                        domain: [-2.0, 2.0],
                        sets,
                    })
                    .collect(),
                rules: RuleLayout::Grid,
            };
            (cfg, x, theta)
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// y_l, y_r equal brute force on the system's own firing intervals; y = ½Θᵀ(ξ_l + ξ_r);
    /// the type-1 output of the upper firing (a point of the firing box) lies in [y_l, y_r].
    #[test]
    fn tsk_systems_are_exact((cfg, x, theta) in system()) {
        let mut rb = It2RuleBase::new(&cfg).expect("valid");
        let (lo, hi) = rb.fire(&x).expect("finite");
        let (lo, hi) = (lo.to_vec(), hi.to_vec());
        prop_assert!(lo.iter().zip(&hi).all(|(l, h)| 0.0 <= *l && l <= h && *h <= 1.0));
        let want = brute_force(&theta, &lo, &hi);
        let mut t1 = TskFls::new(&cfg, TypeReducer::KarnikMendel, FuzzyType::Type1Upper).expect("ok");
        let y1 = t1.eval(&x, &theta).expect("ok");
        for reducer in [TypeReducer::KarnikMendel, TypeReducer::EnhancedKarnikMendel, TypeReducer::Eiasc] {
            let mut fls = TskFls::new(&cfg, reducer, FuzzyType::It2).expect("ok");
            let out = fls.eval(&x, &theta).expect("ok");
            match want {
                None => prop_assert!(!out.fired && out.y() == 0.0),
                Some((yl, yr)) => {
                    let tol = 1e-9 * 500.0;
                    prop_assert!(
                        (out.y_l - yl).abs() < tol && (out.y_r - yr).abs() < tol,
                        "{reducer:?}: got [{}, {}] (L {}, R {}), brute force [{yl}, {yr}]; b {theta:?} lo {lo:?} hi {hi:?}",
                        out.y_l, out.y_r, out.l, out.r
                    );
                    let y: f64 = 0.5 * theta.iter().zip(fls.xi_l().iter().zip(fls.xi_r()))
                        .map(|(t, (l, r))| t * (l + r)).sum::<f64>();
                    prop_assert!((y - out.y()).abs() < tol);
                    prop_assert!(y1.fired && out.y_l - tol <= y1.y() && y1.y() <= out.y_r + tol);
                }
            }
        }
    }
}

#[test]
fn zero_firing_far_outside_every_set() {
    // Triangles with bounded support: an input far away fires nothing; documented result 0.
    let tri = |p: f64| {
        It2Set::new(
            MembershipFunction::Triangular {
                left: p - 1.0,
                peak: p,
                right: p + 1.0,
            },
            MembershipFunction::Triangular {
                left: p - 0.5,
                peak: p,
                right: p + 0.5,
            },
        )
    };
    let cfg = RuleBaseConfig {
        tnorm: TNorm::Product,
        lower_policy: LowerPolicy::Reject,
        inputs: vec![InputConfig {
            name: "x".into(),
            domain: [-3.0, 3.0],
            sets: vec![tri(-1.0), tri(1.0)],
        }],
        rules: RuleLayout::Diagonal,
    };
    let mut fls = TskFls::new(&cfg, TypeReducer::Eiasc, FuzzyType::It2).expect("valid");
    let out = fls.eval(&[10.0], &[1.0, 2.0]).expect("finite");
    assert!(!out.fired);
    assert_eq!(out.y(), 0.0);
    assert!(fls.xi_l().iter().all(|&v| v == 0.0));
}
