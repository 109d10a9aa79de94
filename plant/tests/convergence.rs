//! Convergence of a Section 5 closed-loop trajectory: halving the step changes it by less than a
//! stated tolerance, for both integrators and across the Table 1 friction switches.

use sbw_plant::{FrictionPreset, Integrator, IntegratorConfig, Plant, PlantConfig, PlantParams};

/// A test-side tracking law for δ_d = 0.3 sin(0.4 t): model feedforward without friction plus PD
/// on the true state, held over each control period (zero-order hold).
fn control(p: &PlantParams, t: f64, angle: f64, rate: f64) -> f64 {
    let (w, a) = (0.4, 0.3);
    let (d, dd, ddd) = (
        a * (w * t).sin(),
        a * w * (w * t).cos(),
        -a * w * w * (w * t).sin(),
    );
    let acc = ddd + 400.0 * (d - angle) + 40.0 * (dd - rate);
    (p.j_e() * acc + p.b_e() * dd + p.eta * d.tanh()) / p.k
}

/// Runs `seconds` with control period `ts` and `substeps`; samples δ_f every 1 ms.
fn trajectory(
    preset: FrictionPreset,
    method: Integrator,
    ts: f64,
    substeps: u32,
    seconds: f64,
) -> Vec<f64> {
    let cfg = PlantConfig {
        friction: preset.schedule(),
        integrator: IntegratorConfig {
            method,
            substeps: Some(substeps),
            stiffness_guard: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut plant = Plant::new(cfg).unwrap();
    let params = *plant.params();
    let per_sample = (1e-3 / ts).round() as usize;
    let samples = (seconds / 1e-3).round() as usize;
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        for _ in 0..per_sample {
            let u = control(&params, plant.time(), plant.angle(), plant.rate());
            plant.step(u, ts);
        }
        out.push(plant.angle());
    }
    out
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

const SECONDS: f64 = 65.0; // covers the switches at 30 s and 60 s

#[test]
fn halving_the_substep_changes_the_trajectory_by_less_than_2e_9_rad() {
    for preset in [
        FrictionPreset::Table1Environment1,
        FrictionPreset::Table1Environment2,
    ] {
        for method in [
            Integrator::Rk4,
            Integrator::Rk4ExponentialBristle,
            Integrator::Hybrid,
        ] {
            let a = trajectory(preset, method, 1e-4, 1, SECONDS);
            let b = trajectory(preset, method, 1e-4, 2, SECONDS);
            let d = max_diff(&a, &b);
            eprintln!("{preset:?} {method:?} substep halving: {d:e}");
            // Measured: RK4 1e-11, stiff-safe 7e-10 (second order in z) for Environment 1.
            assert!(d < 2e-9, "{preset:?} {method:?}: {d:e}");
            // The loop tracks (so the comparison is of a meaningful trajectory).
            let err = a.iter().enumerate().map(|(i, x)| {
                let t = (i + 1) as f64 * 1e-3;
                (x - 0.3 * (0.4 * t).sin()).abs()
            });
            assert!(err.fold(0.0, f64::max) < 0.05);
        }
    }
}

#[test]
fn both_integrators_give_the_same_section_5_trajectory() {
    for preset in [
        FrictionPreset::Table1Environment1,
        FrictionPreset::Table1Environment2,
    ] {
        let a = trajectory(preset, Integrator::Rk4, 1e-4, 1, SECONDS);
        let b = trajectory(preset, Integrator::Rk4ExponentialBristle, 1e-4, 1, SECONDS);
        let d = max_diff(&a, &b);
        eprintln!("{preset:?} rk4 vs stiff-safe: {d:e}");
        // Measured: 1e-9 rad, against tracking errors of order 1e-2 rad.
        assert!(d < 3e-9, "{preset:?}: {d:e}");
        // In this regime (a·h ≈ 0.03) the hybrid method never leaves RK4.
        let c = trajectory(preset, Integrator::Hybrid, 1e-4, 1, SECONDS);
        assert_eq!(a, c);
    }
}

#[test]
fn halving_the_control_period_changes_the_trajectory_by_less_than_2e_6_rad() {
    // The zero-order hold itself converges at first order in Ts.
    let a = trajectory(
        FrictionPreset::Table1Environment1,
        Integrator::default(),
        1e-4,
        1,
        SECONDS,
    );
    let b = trajectory(
        FrictionPreset::Table1Environment1,
        Integrator::default(),
        5e-5,
        1,
        SECONDS,
    );
    let d = max_diff(&a, &b);
    eprintln!("control period halving: {d:e}");
    assert!(d < 2e-6, "{d:e}");
}
