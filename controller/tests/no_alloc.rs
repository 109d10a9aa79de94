//! No heap allocation in a control step of AIT2FLSC / AT1FLSC, in type reduction (any reducer,
//! re-sorting included) or in the continuous-time law: a counting global allocator wraps the
//! system one and the steady-state loops must not touch it.

// A `GlobalAlloc` implementation is `unsafe` by definition; this test binary needs it.
#![allow(unsafe_code)]

use sbw_controller::ait2fls::continuous::ContinuousAit2fls;
use sbw_controller::ait2fls::{AdaptationRule, Ait2fls, Ait2flsConfig, Discretisation};
use sbw_controller::fuzzy::{TNorm, TypeReducer, TypeReductionWorkspace};
use sbw_controller::observer::ObserverHold;
use sbw_controller::{ControlInput, Controller, Reference};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations_in;

#[test]
fn the_counter_counts() {
    // Guard against a counter that never fires (which would make every test below vacuous).
    let n = allocations_in(|| {
        let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
        drop(v);
    });
    assert!(n >= 1);
}

fn input(t: f64, delta: f64) -> ControlInput {
    let w = 0.4;
    ControlInput {
        t,
        delta,
        reference: Reference {
            delta_d: 0.3 * (w * t).sin(),
            delta_d_dot: 0.3 * w * (w * t).cos(),
            delta_d_ddot: -0.3 * w * w * (w * t).sin(),
        },
        rate: None,
        friction_torque: None,
    }
}

fn configs() -> Vec<(String, Ait2flsConfig)> {
    let mut out = Vec::new();
    for reducer in [
        TypeReducer::KarnikMendel,
        TypeReducer::EnhancedKarnikMendel,
        TypeReducer::Eiasc,
    ] {
        out.push((
            format!("ait2fls {reducer:?}"),
            Ait2flsConfig {
                type_reducer: reducer,
                ..Ait2flsConfig::section5()
            },
        ));
    }
    out.push(("at1fls".into(), Ait2flsConfig::section5_at1fls()));
    out.push(("section6".into(), Ait2flsConfig::section6()));
    // Everything switched on: dead zone exceeded (ζ, ϖ̂, σ move), projection acting, minimum
    // t-norm, ZOH observer, forward Euler, torque limit.
    let mut busy = Ait2flsConfig {
        epsilon: 0.0,
        varpi0: 1.0,
        projection_bound: 715.0,
        zeta_max: 3.0,
        torque_limit: Some(500.0),
        discretisation: Discretisation {
            observer: ObserverHold::ZeroOrderHold,
            adaptation: AdaptationRule::ForwardEuler,
        },
        ..Ait2flsConfig::section5()
    };
    busy.rule_base.tnorm = TNorm::Minimum;
    out.push(("busy".into(), busy));
    out
}

#[test]
fn control_steps_do_not_allocate() {
    for (label, cfg) in configs() {
        let mut c = Ait2fls::new(cfg, 1e-4).expect("valid");
        let mut projected = false;
        let n = allocations_in(|| {
            for k in 0..20_000 {
                let t = k as f64 * 1e-4;
                // A crude closed loop is not needed: a wandering measurement exercises every branch.
                let delta = 0.3 * (0.4 * t).sin() + 0.02 * (7.0 * t).sin() + 0.005;
                let out = c.step(&input(t, delta));
                projected |= out.diagnostics.projection_active;
                std::hint::black_box(out);
            }
            c.reset();
            std::hint::black_box(c.step(&input(0.0, f64::NAN)));
        });
        assert_eq!(n, 0, "{label}: {n} allocations in 20 000 steps");
        if label == "busy" {
            assert!(projected, "busy configuration never projected");
        }
    }
}

#[test]
fn type_reduction_does_not_allocate_even_when_resorting() {
    for m in [5usize, 20, 100] {
        let mut ws = TypeReductionWorkspace::new(m);
        let mut b: Vec<f64> = (0..m)
            .map(|i| ((i * 37) % m) as f64 - 0.5 * m as f64)
            .collect();
        let lo: Vec<f64> = (0..m)
            .map(|i| 0.1 + 0.3 * ((i * 13 % 7) as f64 / 7.0))
            .collect();
        let hi: Vec<f64> = lo.iter().map(|l| l + 0.2).collect();
        let n = allocations_in(|| {
            for round in 0..200 {
                // Shuffle the consequents deterministically: forces the sort paths.
                b.rotate_left(round % m);
                for r in [
                    TypeReducer::KarnikMendel,
                    TypeReducer::EnhancedKarnikMendel,
                    TypeReducer::Eiasc,
                ] {
                    std::hint::black_box(ws.reduce(r, &b, &lo, &hi).expect("valid"));
                }
                std::hint::black_box(ws.reduce_type1(&b, &hi).expect("valid"));
            }
        });
        assert_eq!(n, 0, "M = {m}: {n} allocations");
    }
}

#[test]
fn continuous_law_does_not_allocate() {
    let mut law = ContinuousAit2fls::new(Ait2flsConfig::section5()).expect("valid");
    let mut x = vec![0.0; law.state_len()];
    let mut dx = vec![0.0; law.state_len()];
    law.initial_state(&mut x);
    let n = allocations_in(|| {
        for k in 0..10_000 {
            let e = 0.004 * (k as f64 * 1e-3).sin();
            std::hint::black_box(law.rhs(e, 0.0, &x, &mut dx));
            x[0] += 1e-6 * dx[0];
        }
    });
    assert_eq!(n, 0);
}
