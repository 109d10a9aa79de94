//! AIT2FLSC and AT1FLSC against the paper's Section 5 tables, on the sbw-plant simulator.
//!
//! Tables 2 and 3: per 30 s window, MAE (max |e|), RMSE, variance, SD of e = δ_f − δ_d sampled
//! every 1 ms, reference 0.3 sin(0.4 t), controller period Ts = 1e-4 s, torque held.

use sbw_controller::ait2fls::{Ait2fls, Ait2flsConfig};
use sbw_controller::metrics::{MetricsConfig, WindowStats, WindowedMetrics};
use sbw_controller::reference::{ReferenceConfig, ReferenceGenerator};
use sbw_controller::{ControlInput, Controller};
use sbw_plant::{FrictionPreset, Plant, PlantConfig};

const TS: f64 = 1e-4;

struct Run {
    windows: Vec<WindowStats>,
    max_theta_norm: f64,
    max_zeta_abs: f64,
    projection: bool,
}

fn run(config: Ait2flsConfig, preset: FrictionPreset, ts: f64) -> Run {
    let mut ctrl = Ait2fls::new(config, ts).expect("valid preset");
    let mut plant = Plant::new(PlantConfig {
        friction: preset.schedule(),
        ..PlantConfig::default()
    })
    .expect("valid plant");
    let reference = ReferenceGenerator::new(&ReferenceConfig::default()).expect("sine");
    let mut metrics = WindowedMetrics::new(&MetricsConfig::tables_2_3()).expect("metrics");
    let n = (180.0 / ts).round() as u64;
    let (mut max_theta_norm, mut max_zeta_abs, mut projection) = (0.0f64, 0.0f64, false);
    for k in 0..=n {
        let t = k as f64 * ts;
        let r = reference.sample(t);
        let delta = plant.measure();
        metrics.push(t, delta - r.delta_d);
        let out = ctrl.step(&ControlInput {
            t,
            delta,
            reference: r,
            rate: None,
            friction_torque: None,
        });
        assert!(out.tau_sm.is_finite(), "torque not finite at t = {t}");
        let d = out.diagnostics;
        max_theta_norm = max_theta_norm.max(d.theta_norm);
        max_zeta_abs = max_zeta_abs.max(d.zeta.abs());
        projection |= d.projection_active;
        plant.step(out.tau_sm, ts);
    }
    Run {
        windows: metrics.windows().collect(),
        max_theta_norm,
        max_zeta_abs,
        projection,
    }
}

/// Table 2 (Environment 1) and Table 3 (Environment 2): [MAE, RMSE, variance, SD] × 6 windows.
type Table = [[f64; 6]; 4];

const T2_AIT2: Table = [
    [4.30e-3, 4.28e-3, 4.30e-3, 4.34e-3, 4.39e-3, 4.28e-3],
    [2.79e-3, 2.76e-3, 2.72e-3, 2.70e-3, 2.79e-3, 2.81e-3],
    [7.75e-6, 7.63e-6, 7.37e-6, 7.29e-6, 7.77e-6, 7.93e-6],
    [2.78e-3, 2.76e-3, 2.71e-3, 2.70e-3, 2.79e-3, 2.82e-3],
];
const T2_AT1: Table = [
    [4.81e-3, 4.79e-3, 4.81e-3, 4.86e-3, 4.91e-3, 4.80e-3],
    [3.12e-3, 3.10e-3, 3.05e-3, 3.03e-3, 3.13e-3, 3.16e-3],
    [9.72e-6, 9.58e-6, 9.26e-6, 9.16e-6, 9.78e-6, 9.98e-6],
    [3.12e-3, 3.10e-3, 3.04e-3, 3.03e-3, 3.13e-3, 3.16e-3],
];
const T3_AIT2: Table = [
    [4.36e-3, 4.37e-3, 4.23e-3, 4.20e-3, 4.26e-3, 4.30e-3],
    [2.80e-3, 2.77e-3, 2.70e-3, 2.66e-3, 2.73e-3, 2.82e-3],
    [7.80e-6, 7.70e-6, 7.26e-6, 7.03e-6, 7.45e-6, 7.97e-6],
    [2.79e-3, 2.77e-3, 2.69e-3, 2.65e-3, 2.73e-3, 2.82e-3],
];
const T3_AT1: Table = [
    [4.88e-3, 4.89e-3, 4.73e-3, 4.70e-3, 4.77e-3, 4.82e-3],
    [3.13e-3, 3.11e-3, 3.02e-3, 2.98e-3, 3.06e-3, 3.17e-3],
    [9.78e-6, 9.66e-6, 9.12e-6, 8.84e-6, 9.37e-6, 1.0e-5],
    [3.13e-3, 3.11e-3, 3.02e-3, 2.97e-3, 3.06e-3, 3.17e-3],
];

const NAMES: [&str; 4] = ["MAE", "RMSE", "variance", "SD"];

fn as_table(w: &[WindowStats]) -> Table {
    let mut t = [[0.0; 6]; 4];
    for (i, s) in w.iter().enumerate() {
        t[0][i] = s.mae;
        t[1][i] = s.rmse;
        t[2][i] = s.variance;
        t[3][i] = s.sd;
    }
    t
}

/// Largest relative deviation from the printed table, printing every entry.
fn compare(label: &str, got: &Table, want: &Table) -> f64 {
    let mut worst = 0.0f64;
    eprintln!("{label}");
    for m in 0..4 {
        let mut line = format!("  {:8}", NAMES[m]);
        for w in 0..6 {
            // The paper prints three significant figures: half a unit of the last digit is
            // up to 0.12 % of the value, well inside the 1 % target.
            let rel = got[m][w] / want[m][w] - 1.0;
            worst = worst.max(rel.abs());
            line += &format!(" {:.3e}({:+.2}%)", got[m][w], 100.0 * rel);
        }
        eprintln!("{line}");
    }
    eprintln!("  worst deviation {:.2} %", 100.0 * worst);
    worst
}

#[test]
fn environment1_reproduces_table2() {
    let it2 = run(
        Ait2flsConfig::section5(),
        FrictionPreset::Table1Environment1,
        TS,
    );
    let t1 = run(
        Ait2flsConfig::section5_at1fls(),
        FrictionPreset::Table1Environment1,
        TS,
    );
    let (a, b) = (as_table(&it2.windows), as_table(&t1.windows));
    let wa = compare("AIT2FLSC, Environment 1", &a, &T2_AIT2);
    let wb = compare("AT1FLSC, Environment 1", &b, &T2_AT1);
    eprintln!(
        "max ‖Θ‖ = {:.1} / {:.1}, max |ζ| = {} / {}, projection {} / {}",
        it2.max_theta_norm,
        t1.max_theta_norm,
        it2.max_zeta_abs,
        t1.max_zeta_abs,
        it2.projection,
        t1.projection
    );
    assert!(
        wa < 0.01,
        "AIT2FLSC deviates {:.2} % from Table 2",
        100.0 * wa
    );
    assert!(
        wb < 0.01,
        "AT1FLSC deviates {:.2} % from Table 2",
        100.0 * wb
    );
    for m in 0..4 {
        for w in 0..6 {
            assert!(
                a[m][w] < b[m][w],
                "AIT2FLSC not better: {} window {w}",
                NAMES[m]
            );
        }
    }
    // The dead zone is never left in the paper's run: ζ stays 0 and M = 1000 is inactive.
    assert_eq!(it2.max_zeta_abs, 0.0);
    assert!(!it2.projection && it2.max_theta_norm < 800.0);
}

#[test]
fn environment2_reproduces_table3() {
    let it2 = run(
        Ait2flsConfig::section5(),
        FrictionPreset::Table1Environment2,
        TS,
    );
    let t1 = run(
        Ait2flsConfig::section5_at1fls(),
        FrictionPreset::Table1Environment2,
        TS,
    );
    let (a, b) = (as_table(&it2.windows), as_table(&t1.windows));
    let wa = compare("AIT2FLSC, Environment 2", &a, &T3_AIT2);
    let wb = compare("AT1FLSC, Environment 2", &b, &T3_AT1);
    assert!(
        wa < 0.01,
        "AIT2FLSC deviates {:.2} % from Table 3",
        100.0 * wa
    );
    assert!(
        wb < 0.01,
        "AT1FLSC deviates {:.2} % from Table 3",
        100.0 * wb
    );
    for m in 0..4 {
        for w in 0..6 {
            assert!(
                a[m][w] < b[m][w],
                "AIT2FLSC not better: {} window {w}",
                NAMES[m]
            );
        }
    }
}

/// The Section 6 (HIL) preset on the simulated Section 5 plant. The paper's Table 5 comes from a
/// real bench (MAE 0.0652 AIT2FLSC, 0.0718 AT1FLSC), so only the qualitative result is checked:
/// stable at a dSPACE-like Ts = 1 ms, no design warning, AIT2FLSC better than AT1FLSC.
/// Measured: max |e| ≈ 0.091 vs 0.094 rad over 60 s.
#[test]
fn section6_preset_is_stable_on_the_simulated_plant() {
    let max_err = |config: Ait2flsConfig| {
        let ts = 1e-3;
        let mut ctrl = Ait2fls::new(config, ts).expect("valid preset");
        assert!(ctrl.design_report().warnings.is_empty());
        let mut plant = Plant::new(PlantConfig::default()).expect("plant");
        let reference = ReferenceGenerator::new(&ReferenceConfig::default()).expect("sine");
        let mut worst = 0.0f64;
        for k in 0..60_000u32 {
            let t = f64::from(k) * ts;
            let r = reference.sample(t);
            let delta = plant.measure();
            worst = worst.max((delta - r.delta_d).abs());
            let out = ctrl.step(&ControlInput {
                t,
                delta,
                reference: r,
                rate: None,
                friction_torque: None,
            });
            plant.step(out.tau_sm, ts);
        }
        worst
    };
    let (a, b) = (
        max_err(Ait2flsConfig::section6()),
        max_err(Ait2flsConfig::section6_at1fls()),
    );
    eprintln!("Section 6 preset, simulated plant: max |e| AIT2FLSC {a:.4e}, AT1FLSC {b:.4e}");
    assert!(a < 0.15 && b < 0.15, "{a} {b}");
    assert!(a < b);
}
