//! Identification of emulated rigs whose parameters are known: the static parameters come back
//! within 2 %, LuGre's σ0 and σ1 within 10 %.

use sbw_identify::{FrictionKind, Identification, Options, Record, Structure, identify};
use sbw_plant::{
    ActuatorConfig, Friction, FrictionSchedule, LuGre, Plant, PlantConfig, SensorConfig, Stribeck,
};

const TS: f64 = 1e-3;

/// An open-loop excitation of the motor torque (N·m) for a rig whose spring η holds it: slow
/// triangles (the rig creeps at δ̇ ≈ k u̇ / η: the Stribeck curve at several velocities), a chirp
/// (inertia, damping, lag) and a sine below break-away (pre-sliding, σ0 and σ1).
fn excitation(t: f64, scale: f64) -> f64 {
    let triangle = |t: f64, period: f64, amp: f64| {
        let p = (t / period).fract();
        amp * if p < 0.25 {
            4.0 * p
        } else if p < 0.75 {
            2.0 - 4.0 * p
        } else {
            4.0 * p - 4.0
        }
    };
    let u = if t < 19.0 {
        triangle(t, 19.0, 5.0)
    } else if t < 26.6 {
        triangle(t - 19.0, 7.6, 5.0)
    } else if t < 31.6 {
        triangle(t - 26.6, 2.5, 5.0)
    } else if t < 39.6 {
        let s = t - 31.6;
        let f = 0.2 + (4.0 - 0.2) * s / 8.0 / 2.0;
        3.0 * (2.0 * std::f64::consts::PI * f * s).sin()
    } else {
        1.2 * (2.0 * std::f64::consts::PI * (t - 39.6)).sin()
    };
    u * scale
}

/// The record of `plant` under the excitation (torque scaled by `scale`) for `duration` s.
fn record(config: PlantConfig, scale: f64, duration: f64) -> Record {
    let mut plant = Plant::new(config).unwrap();
    let n = (duration / TS).round() as usize;
    let (mut y, mut u) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let tau = excitation(k as f64 * TS, scale);
        y.push(plant.measure());
        u.push(tau);
        plant.step(tau, TS);
    }
    Record::new(TS, y, u).unwrap()
}

fn rig(friction: Friction, sensor: SensorConfig, lag: Option<f64>) -> PlantConfig {
    PlantConfig {
        sensor,
        friction: FrictionSchedule::constant(friction),
        actuator: ActuatorConfig {
            torque_limit: None,
            lag_time_constant: lag,
        },
        ..PlantConfig::default()
    }
}

fn value(id: &Identification, name: &str) -> f64 {
    id.parameters.iter().find(|p| p.name == name).unwrap().value
}

fn check(id: &Identification, name: &str, truth: f64, tol: f64) {
    let got = value(id, name);
    let err = (got / truth - 1.0).abs();
    println!(
        "{name:8} true {truth:12.6} identified {got:12.6} error {:6.3} %",
        100.0 * err
    );
    assert!(
        err <= tol,
        "{name}: {got} vs {truth} ({:.2} %)",
        100.0 * err
    );
}

fn run(truth: &PlantConfig, structure: Structure, scale: f64) -> Identification {
    let rec = record(truth.clone(), scale, 42.6);
    let options = Options {
        structure,
        ..Options::default()
    };
    let id = identify(&rec, truth, &options, &|_, _| {}).unwrap();
    println!(
        "residual {:.3e} rad, {} simulations, {}",
        id.residual_rms, id.simulations, id.termination
    );
    id
}

fn stribeck(structure_lag: bool) -> Structure {
    Structure {
        friction: FrictionKind::Stribeck,
        lag: structure_lag,
    }
}

fn check_static(id: &Identification, truth: &PlantConfig, fc: f64, fs: f64, vs: f64, sigma2: f64) {
    let p = truth.params;
    check(id, "j_e", p.j_e(), 0.02);
    check(id, "viscous", p.b_e() + sigma2, 0.02);
    check(id, "eta", p.eta, 0.02);
    check(id, "fc", fc, 0.02);
    check(id, "fs", fs, 0.02);
    check(id, "vs", vs, 0.02);
}

/// 80 / 110 N·m of friction (three times Section 5's), 2 mrad of sensor noise.
#[test]
fn heavy_friction_rig() {
    let s = Stribeck {
        fc: 80.0,
        fs: 110.0,
        vs: 0.05,
        sigma2: 60.0,
        width: 1e-3,
    };
    let sensor = SensorConfig {
        noise_std: 2e-3,
        seed: 3,
        ..SensorConfig::default()
    };
    let truth = rig(Friction::Stribeck(s), sensor, None);
    let id = run(&truth, stribeck(false), 2.5);
    check_static(&id, &truth, s.fc, s.fs, s.vs, s.sigma2);
    assert!(
        (id.sensor.noise_std / 2e-3 - 1.0).abs() < 0.05,
        "{:?}",
        id.sensor
    );
    assert_eq!(id.sensor.quantization, 0.0);
}

/// A 10 ms motor lag and a 16-bit angle reading (1.83e-5 rad per count), no noise.
#[test]
fn lagged_quantised_rig() {
    let s = Stribeck::new(25.0, 30.0);
    let q = 1.83e-5;
    let sensor = SensorConfig {
        quantization: q,
        ..SensorConfig::default()
    };
    let truth = rig(Friction::Stribeck(s), sensor, Some(0.01));
    let id = run(&truth, stribeck(true), 1.0);
    check_static(&id, &truth, s.fc, s.fs, s.vs, s.sigma2);
    check(&id, "lag", 0.01, 0.02);
    assert!(
        (id.sensor.quantization / q - 1.0).abs() < 1e-6,
        "{:?}",
        id.sensor
    );
}

/// The Section 5 plant: LuGre with Table 1's first levels, 0.1 mrad of noise.
#[test]
fn section5_lugre_rig() {
    let l = LuGre::default();
    let sensor = SensorConfig {
        noise_std: 1e-4,
        seed: 5,
        ..SensorConfig::default()
    };
    let truth = rig(Friction::LuGre(l), sensor, None);
    let structure = Structure {
        friction: FrictionKind::LuGre,
        lag: false,
    };
    let id = run(&truth, structure, 1.0);
    check_static(&id, &truth, l.fc, l.fs, l.vs, l.sigma2);
    check(&id, "sigma0", l.sigma0, 0.10);
    check(&id, "sigma1", l.sigma1, 0.10);
}
