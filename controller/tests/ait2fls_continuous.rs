//! The sampled controller (Ts = 1e-4 s, torque held) against the continuous-time law integrated
//! jointly with the plant by RK4 at 1e-5 s: the discretisation reproduces the continuous loop.

use sbw_controller::ait2fls::continuous::ContinuousAit2fls;
use sbw_controller::ait2fls::{AdaptationRule, Ait2fls, Ait2flsConfig, Discretisation};
use sbw_controller::observer::ObserverHold;
use sbw_controller::reference::{ReferenceConfig, ReferenceGenerator};
use sbw_controller::{ControlInput, Controller};
use sbw_plant::{FrictionModel, FrictionPreset, IntegratorConfig, Plant, PlantConfig, PlantParams};

/// Horizon: the first 30 s window of Environment 1 (LuGre 25 / 30 N·m), plus the switch to
/// the second segment at 30 s.
const T_END: f64 = 32.0;
/// Error samples every 1 ms.
const GRID: f64 = 1e-3;

/// e(t) on the 1 ms grid from the continuous-time loop, RK4 at `h`.
fn continuous(config: Ait2flsConfig, h: f64) -> Vec<f64> {
    let mut law = ContinuousAit2fls::new(config).expect("valid");
    let p = PlantParams::default();
    let (j_e, b_e, k, eta) = (p.j_e(), p.b_e(), p.k, p.eta);
    let schedule = FrictionPreset::Table1Environment1.schedule();
    let reference = ReferenceGenerator::new(&ReferenceConfig::default()).expect("sine");
    let nc = law.state_len();
    let n = 3 + nc;
    let mut x = vec![0.0; n];
    law.initial_state(&mut x[3..]);
    let rhs = |t: f64, x: &[f64], dx: &mut [f64], law: &mut ContinuousAit2fls| {
        let r = reference.sample(t);
        let (delta, v, z) = (x[0], x[1], [x[2]]);
        let out = law.rhs(delta - r.delta_d, r.delta_d_ddot, &x[3..], &mut dx[3..]);
        let fr = schedule.friction_at(t);
        let tau_f = fr.torque(v, &z);
        dx[0] = v;
        dx[1] = (k * out.tau_sm - b_e * v - eta * delta.tanh() - tau_f) / j_e;
        dx[2] = fr.state_derivative(v, &z)[0];
    };
    let steps = (T_END / h).round() as usize;
    let every = (GRID / h).round() as usize;
    let mut e = Vec::with_capacity(steps / every + 1);
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    for i in 0..=steps {
        let t = i as f64 * h;
        if i % every == 0 {
            e.push(x[0] - reference.sample(t).delta_d);
        }
        if i == steps {
            break;
        }
        rhs(t, &x, &mut k1, &mut law);
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k1[j];
        }
        rhs(t + 0.5 * h, &tmp, &mut k2, &mut law);
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k2[j];
        }
        rhs(t + 0.5 * h, &tmp, &mut k3, &mut law);
        for j in 0..n {
            tmp[j] = x[j] + h * k3[j];
        }
        rhs(t + h, &tmp, &mut k4, &mut law);
        for j in 0..n {
            x[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
        }
    }
    e
}

/// e(t) on the 1 ms grid from the sampled controller at `ts`, plant substeps of 1e-5 s.
fn sampled(config: Ait2flsConfig, ts: f64) -> Vec<f64> {
    let mut ctrl = Ait2fls::new(config, ts).expect("valid");
    let mut plant = Plant::new(PlantConfig {
        friction: FrictionPreset::Table1Environment1.schedule(),
        integrator: IntegratorConfig {
            max_substep: 1e-5,
            ..IntegratorConfig::default()
        },
        ..PlantConfig::default()
    })
    .expect("plant");
    let reference = ReferenceGenerator::new(&ReferenceConfig::default()).expect("sine");
    let steps = (T_END / ts).round() as usize;
    let every = (GRID / ts).round() as usize;
    let mut e = Vec::new();
    for i in 0..=steps {
        let t = i as f64 * ts;
        let r = reference.sample(t);
        let delta = plant.measure();
        if i % every == 0 {
            e.push(delta - r.delta_d);
        }
        let out = ctrl.step(&ControlInput {
            t,
            delta,
            reference: r,
            rate: None,
            friction_torque: None,
        });
        plant.step(out.tau_sm, ts);
    }
    e
}

struct Agreement {
    /// max_t |e_s − e_c| / max_t |e_c|.
    trajectory: f64,
    /// Relative difference of max |e| over [0, 30] s.
    mae: f64,
    /// Relative difference of the RMS error over [0, 30] s.
    rmse: f64,
}

fn agreement(a: &[f64], c: &[f64]) -> Agreement {
    let n = a.len().min(c.len()).min((30.0 / GRID) as usize + 1);
    let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let diff = a[..n]
        .iter()
        .zip(&c[..n])
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    let (ma, mc) = (max_abs(&a[..n]), max_abs(&c[..n]));
    Agreement {
        trajectory: diff / mc,
        mae: (ma / mc - 1.0).abs(),
        rmse: (rms(&a[..n]) / rms(&c[..n]) - 1.0).abs(),
    }
}

fn with(observer: ObserverHold, adaptation: AdaptationRule) -> Ait2flsConfig {
    Ait2flsConfig {
        discretisation: Discretisation {
            observer,
            adaptation,
        },
        ..Ait2flsConfig::section5()
    }
}

#[test]
fn sampled_loop_matches_continuous_time_law() {
    let reference = continuous(Ait2flsConfig::section5(), 1e-5);
    let ours = sampled(Ait2flsConfig::section5(), 1e-4);
    let a = agreement(&ours, &reference);
    eprintln!(
        "FOH + trapezoid, Ts = 1e-4: trajectory {:.3} %, MAE {:.3} %, RMSE {:.3} %",
        100.0 * a.trajectory,
        100.0 * a.mae,
        100.0 * a.rmse
    );
    let mut others = Vec::new();
    for (label, cfg) in [
        (
            "ZOH observer",
            with(ObserverHold::ZeroOrderHold, AdaptationRule::Trapezoidal),
        ),
        (
            "forward Euler laws",
            with(ObserverHold::FirstOrderHold, AdaptationRule::ForwardEuler),
        ),
    ] {
        let b = agreement(&sampled(cfg, 1e-4), &reference);
        eprintln!(
            "{label}, Ts = 1e-4: trajectory {:.3} %, MAE {:.3} %, RMSE {:.3} %",
            100.0 * b.trajectory,
            100.0 * b.mae,
            100.0 * b.rmse
        );
        others.push(b);
    }
    // Measured: 0.001 % on MAE and RMSE, 0.19 % of max |e| along the trajectory.
    assert!(
        a.mae < 1e-3 && a.rmse < 1e-3,
        "window metrics differ by more than 0.1 %"
    );
    assert!(
        a.trajectory < 5e-3,
        "trajectories differ by {:.2} % of max |e|",
        100.0 * a.trajectory
    );
    // The first-order hold in the observer is what buys the agreement (ZOH: ~0.3 % on the metrics).
    assert!(others[0].rmse > 10.0 * a.rmse.max(1e-5));
}
