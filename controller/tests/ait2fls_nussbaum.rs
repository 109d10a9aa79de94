//! The robust machinery of Eqs. 35-39 and 55-57 in closed loop, where it is NOT inert: with the
//! paper's ε = 0.005 the error never leaves the dead zone (ζ ≡ 0, N ≡ 1, σ constant), so these
//! runs shrink ε below the tracking error and check what then moves, on the sbw-plant simulator.

use sbw_controller::ait2fls::{Ait2fls, Ait2flsConfig};
use sbw_controller::reference::{ReferenceConfig, ReferenceGenerator};
use sbw_controller::{ControlInput, Controller, Diagnostics};
use sbw_plant::{FrictionPreset, Plant, PlantConfig};

struct Trace {
    max_abs_e: f64,
    last: Diagnostics,
    max_abs_zeta: f64,
    gated_fraction: f64,
}

fn run(config: Ait2flsConfig, t_end: f64) -> Trace {
    let ts = 1e-4;
    let eps = config.epsilon;
    let mut ctrl = Ait2fls::new(config, ts).expect("valid");
    let mut plant = Plant::new(PlantConfig {
        friction: FrictionPreset::Table1Environment1.schedule(),
        ..PlantConfig::default()
    })
    .expect("plant");
    let reference = ReferenceGenerator::new(&ReferenceConfig::default()).expect("sine");
    let n = (t_end / ts).round() as u64;
    let (mut max_abs_e, mut max_abs_zeta, mut gated) = (0.0f64, 0.0f64, 0u64);
    let mut last = Diagnostics::default();
    for k in 0..=n {
        let t = k as f64 * ts;
        let r = reference.sample(t);
        let delta = plant.measure();
        let out = ctrl.step(&ControlInput {
            t,
            delta,
            reference: r,
            rate: None,
            friction_torque: None,
        });
        assert!(out.tau_sm.is_finite(), "torque not finite at t = {t}");
        last = out.diagnostics;
        max_abs_e = max_abs_e.max(last.e.abs());
        max_abs_zeta = max_abs_zeta.max(last.zeta.abs());
        gated += u64::from(last.e.abs() >= eps);
        plant.step(out.tau_sm, ts);
    }
    Trace {
        max_abs_e,
        last,
        max_abs_zeta,
        gated_fraction: gated as f64 / (n + 1) as f64,
    }
}

#[test]
fn outside_the_dead_zone_zeta_varpi_and_sigma_adapt_and_the_loop_stays_bounded() {
    let paper = run(Ait2flsConfig::section5(), 30.0);
    let cfg = Ait2flsConfig {
        epsilon: 0.001,
        ..Ait2flsConfig::section5()
    };
    let active = run(cfg, 30.0);
    eprintln!(
        "ε = 0.005: max|e| {:.3e}, ζ {:.3e}, ϖ̂ {:.3e}, σ {:.3e}, gated {:.1} %",
        paper.max_abs_e,
        paper.last.zeta,
        paper.last.varpi_hat,
        paper.last.sigma,
        100.0 * paper.gated_fraction
    );
    eprintln!(
        "ε = 0.001: max|e| {:.3e}, ζ {:.3e} (max {:.3e}), N {:.6}, ϖ̂ {:.3e}, σ {:.6e}, gated {:.1} %",
        active.max_abs_e,
        active.last.zeta,
        active.max_abs_zeta,
        active.last.nussbaum,
        active.last.varpi_hat,
        active.last.sigma,
        100.0 * active.gated_fraction
    );
    // The paper's run: inert.
    assert_eq!(paper.gated_fraction, 0.0);
    assert_eq!((paper.last.zeta, paper.last.varpi_hat), (0.0, 0.0));
    assert_eq!(paper.last.sigma, 0.001);
    // Shrunk dead zone: every robust state moved, N(ζ) follows ζ, and tracking stays bounded.
    assert!(active.gated_fraction > 0.1);
    assert!(active.max_abs_zeta > 0.0);
    assert!(active.last.varpi_hat > 0.0);
    assert!(active.last.sigma < 0.001);
    assert_eq!(
        active.last.nussbaum,
        sbw_controller::nussbaum::nussbaum(active.last.zeta)
    );
    assert!(active.max_abs_e < 0.05, "max |e| = {}", active.max_abs_e);
    // ỹ stays ~1e-6, so ζ moves by ~1e-6 and N(ζ) ≈ 1: the robust term barely changes the
    // tracking (measured: max |e| identical to 4 digits). The machinery only matters when the
    // observer output error is large; see the unit tests for saturation and N(ζ) < 0.
    assert!((active.max_abs_e / paper.max_abs_e - 1.0).abs() < 0.01);
}
