//! The baselines closing the loop on the Section 5 plant (sbw-plant, a dev-dependency):
//! NASTSM in both readings on Table 4's cases, PID on Table 1 and on Table 6's steps, and the
//! Kalman-filtered PID on a noisy sensor. Runs are 180–200 s at Ts = 1e-4 s, as in the paper.
//!
//! The `explore_*` tests are ignored; run them with `--ignored --nocapture` to print the tables.

use sbw_controller::kalman::{Filtered, KalmanConfig, MeasurementFilterConfig};
use sbw_controller::metrics::{
    Band, MetricsConfig, StepMetrics, StepResult, WindowStats, WindowedMetrics,
};
use sbw_controller::nastsm::{FrictionCompensation, Nastsm, NastsmConfig, NastsmReading};
use sbw_controller::pid::{Pid, PidConfig};
use sbw_controller::reference::{ReferenceConfig, ReferenceGenerator, ReferencePreset};
use sbw_controller::{ControlInput, Controller};
use sbw_plant::{FrictionPreset, Plant, PlantConfig, SensorConfig};

/// One closed-loop run.
#[derive(Clone)]
struct Scenario {
    friction: FrictionPreset,
    reference: ReferenceConfig,
    metrics: MetricsConfig,
    /// Give the controller the plant's rate.
    rate: bool,
    /// Give the controller the plant's true friction torque.
    friction_torque: bool,
    sensor: SensorConfig,
    /// Step metrics for a step schedule.
    band: Option<Band>,
}

impl Scenario {
    fn table4(case: FrictionPreset) -> Self {
        Self {
            friction: case,
            reference: ReferenceConfig::default(),
            metrics: MetricsConfig::table4(),
            rate: true,
            friction_torque: true,
            sensor: SensorConfig::default(),
            band: None,
        }
    }

    fn table1(env: FrictionPreset) -> Self {
        Self {
            metrics: MetricsConfig::tables_2_3(),
            rate: false,
            friction_torque: false,
            ..Self::table4(env)
        }
    }
}

struct Run {
    /// Error of the true angle (not the measurement).
    metrics: WindowedMetrics,
    steps: Vec<StepResult>,
    max_tau: f64,
}

fn run(ctrl: &mut dyn Controller, sc: &Scenario) -> Run {
    let plant_cfg = PlantConfig {
        friction: sc.friction.schedule(),
        sensor: sc.sensor,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(plant_cfg).unwrap();
    let reference = ReferenceGenerator::new(&sc.reference).unwrap();
    let mut steps = match (&reference, sc.band) {
        (ReferenceGenerator::Steps(s), Some(band)) => {
            Some(StepMetrics::new(s.switches(), band).unwrap())
        }
        _ => None,
    };
    let mut m = WindowedMetrics::new(&sc.metrics).unwrap();
    let ts = ctrl.period();
    let n = (m.overall().end_s / ts).round() as u64;
    let mut max_tau: f64 = 0.0;
    for k in 0..=n {
        let t = k as f64 * ts;
        let r = reference.sample(t);
        m.push(t, plant.angle() - r.delta_d);
        if let Some(s) = steps.as_mut() {
            s.push(t, plant.angle());
        }
        let input = ControlInput {
            t,
            delta: plant.measure(),
            reference: r,
            rate: sc.rate.then(|| plant.rate()),
            friction_torque: sc.friction_torque.then(|| plant.friction_torque()),
        };
        let out = ctrl.step(&input);
        assert!(
            out.tau_sm.is_finite() && plant.angle().is_finite(),
            "{} diverged at t = {t}",
            ctrl.name()
        );
        max_tau = max_tau.max(out.tau_sm.abs());
        plant.step(out.tau_sm, ts);
    }
    Run {
        metrics: m,
        steps: steps.map(|s| s.results().collect()).unwrap_or_default(),
        max_tau,
    }
}

fn show(label: &str, r: &Run) {
    eprintln!("{label}: max|tau| = {:.2} N·m", r.max_tau);
    for w in r
        .metrics
        .windows()
        .chain(std::iter::once(r.metrics.overall()))
    {
        let WindowStats {
            start_s,
            end_s,
            mae,
            rmse,
            variance,
            sd,
            ..
        } = w;
        eprintln!(
            "  [{start_s:6.1}, {end_s:6.1}] MAE {mae:.3e} RMSE {rmse:.3e} var {variance:.3e} SD {sd:.3e}"
        );
    }
    for s in &r.steps {
        eprintln!(
            "  step {:.0} s {:+.1} -> {:+.1}: overshoot {:.4} rad, settling {:?} s",
            s.switch_s, s.from, s.to, s.overshoot, s.settling_time_s
        );
    }
}

fn nastsm(reading: NastsmReading, friction: FrictionCompensation) -> Nastsm {
    Nastsm::new(NastsmConfig {
        reading,
        friction,
        ..NastsmConfig::default()
    })
    .unwrap()
}

fn halves(r: &Run) -> (WindowStats, WindowStats) {
    (r.metrics.window(0).unwrap(), r.metrics.window(1).unwrap())
}

/// The literal reading with the true friction torque tracks at the AIT2FLSC's level (Table 2:
/// MAE ≈ 4.3e-3) in both halves of Table 4's Case 1: exact friction compensation leaves
/// nothing for the change at 100 s to disturb.
#[test]
fn nastsm_literal_with_true_friction_tracks_at_the_papers_level() {
    let r = run(
        &mut nastsm(NastsmReading::Literal, FrictionCompensation::Input),
        &Scenario::table4(FrictionPreset::Table4Case1),
    );
    show("nastsm literal, true friction, case 1", &r);
    let (a, b) = halves(&r);
    for w in [a, b] {
        assert!(w.mae < 6e-3 && w.mae > 2e-3, "{w:?}");
        assert!(w.rmse < 3e-3, "{w:?}");
    }
    assert!(
        (b.rmse / a.rmse - 1.0).abs() < 0.1,
        "no change at 100 s: {a:?} {b:?}"
    );
}

/// The paper's story (similar before the friction change at 100 s, worse after) appears with
/// the literal reading when its friction knowledge is the nominal model identified before the
/// change (Coulomb F_c = 10 N·m), or none at all.
#[test]
fn nastsm_literal_with_stale_friction_degrades_after_the_change() {
    for friction in [
        FrictionCompensation::Coulomb {
            fc: 10.0,
            velocity_scale: 1e-3,
        },
        FrictionCompensation::None,
    ] {
        for case in [FrictionPreset::Table4Case1, FrictionPreset::Table4Case2] {
            let sc = Scenario {
                friction_torque: false,
                ..Scenario::table4(case)
            };
            let r = run(&mut nastsm(NastsmReading::Literal, friction), &sc);
            show(&format!("nastsm literal, {friction:?}, {case:?}"), &r);
            let (a, b) = halves(&r);
            assert!(a.mae < 6e-3, "similar to AIT2FLSC before 100 s: {a:?}");
            assert!(
                b.rmse > 1.5 * a.rmse && b.mae > 1.3 * a.mae,
                "worse after 100 s: {a:?} {b:?}"
            );
        }
    }
}

/// The completed (model-based) reading is a proper equivalent control: with the model and the
/// friction exact it tracks two orders of magnitude better than the literal one; without
/// friction knowledge it is still exact before 100 s and the 200 N·m friction then shows.
#[test]
fn nastsm_completed_is_model_exact() {
    let case1 = Scenario::table4(FrictionPreset::Table4Case1);
    let r = run(
        &mut nastsm(NastsmReading::Completed, FrictionCompensation::Input),
        &case1,
    );
    show("nastsm completed, true friction", &r);
    let (a, b) = halves(&r);
    assert!(a.mae < 1e-4 && b.mae < 1e-4, "{a:?} {b:?}");
    // The first samples dominate the MAE; after them the error is tiny.
    assert!(a.rmse < 1e-5 && b.rmse < 1e-6, "{a:?} {b:?}");

    let blind = Scenario {
        friction_torque: false,
        ..case1
    };
    let r = run(
        &mut nastsm(NastsmReading::Completed, FrictionCompensation::Input),
        &blind,
    );
    show("nastsm completed, no friction input", &r);
    let (a, b) = halves(&r);
    assert!(a.rmse < 1e-5, "{a:?}");
    assert!(b.rmse > 100.0 * a.rmse && b.mae < 1e-2, "{a:?} {b:?}");
}

/// Without a rate sensor the backward difference gives practically the same result.
#[test]
fn nastsm_rate_estimate_matches_measured_rate() {
    let with = Scenario::table4(FrictionPreset::Table4Case2);
    let without = Scenario {
        rate: false,
        ..with.clone()
    };
    for reading in [NastsmReading::Literal, NastsmReading::Completed] {
        let a = run(&mut nastsm(reading, FrictionCompensation::Input), &with)
            .metrics
            .overall();
        let b = run(&mut nastsm(reading, FrictionCompensation::Input), &without)
            .metrics
            .overall();
        assert!(
            (b.rmse / a.rmse - 1.0).abs() < 0.2,
            "{reading:?}: {a:?} vs {b:?}"
        );
    }
}

/// The default PID tracks 0.3 sin(0.4 t) on Table 1's environments within 1 mrad after the
/// start-up transient, inside its torque limit.
#[test]
fn pid_defaults_track_the_paper_sine() {
    for env in [
        FrictionPreset::Table1Environment1,
        FrictionPreset::Table1Environment2,
    ] {
        let r = run(
            &mut Pid::new(PidConfig::default()).unwrap(),
            &Scenario::table1(env),
        );
        show(&format!("pid default, {env:?}"), &r);
        let windows: Vec<_> = r.metrics.windows().collect();
        assert_eq!(windows.len(), 6);
        assert!(windows[0].mae < 5e-3, "{:?}", windows[0]);
        for w in &windows[1..] {
            assert!(w.mae < 1.5e-3 && w.rmse < 5e-4, "{w:?}");
        }
        assert!(r.max_tau < PidConfig::default().output_limit.unwrap());
    }
}

/// The PID rides through Table 4's 200 N·m friction with its integrator.
#[test]
fn pid_survives_table4_friction_change() {
    let sc = Scenario {
        rate: false,
        friction_torque: false,
        ..Scenario::table4(FrictionPreset::Table4Case2)
    };
    let r = run(&mut Pid::new(PidConfig::default()).unwrap(), &sc);
    show("pid default, Table 4 case 2", &r);
    let (a, b) = halves(&r);
    assert!(a.mae < 5e-3 && b.mae < 5e-3, "{a:?} {b:?}");
}

/// Table 6's steps: the PID settles within the 2 % band after every step (rad-size overshoot
/// as Table 6 reports it stays below 30 % of the step).
#[test]
fn pid_step_schedule_settles() {
    let sc = Scenario {
        reference: ReferenceConfig::Preset {
            name: ReferencePreset::Table6Steps,
        },
        metrics: MetricsConfig {
            end_s: 360.0,
            window_s: 60.0,
            ..MetricsConfig::default()
        },
        band: Some(Band::default()),
        ..Scenario::table1(FrictionPreset::Table1Environment1)
    };
    let r = run(&mut Pid::new(PidConfig::default()).unwrap(), &sc);
    show("pid default, Table 6 steps", &r);
    assert_eq!(r.steps.len(), 4);
    for s in &r.steps {
        let ts = s.settling_time_s.unwrap_or(f64::INFINITY);
        assert!(ts < 0.5, "{s:?}");
        assert!(s.overshoot < 0.3 * 0.3, "{s:?}");
    }
}

/// A noisy sensor (σ = 2 mrad): the Section 6 Kalman filter in front of the PID lowers the
/// error of the true angle, because the derivative term no longer amplifies the noise.
#[test]
fn kalman_filtered_pid_beats_raw_pid_on_a_noisy_sensor() {
    let sc = Scenario {
        sensor: SensorConfig {
            noise_std: 2e-3,
            seed: 7,
            ..SensorConfig::default()
        },
        metrics: MetricsConfig {
            end_s: 60.0,
            ..MetricsConfig::default()
        },
        ..Scenario::table1(FrictionPreset::Table1Environment1)
    };
    let raw = run(&mut Pid::new(PidConfig::default()).unwrap(), &sc);
    let filter = MeasurementFilterConfig::Kalman(KalmanConfig::section6());
    let mut filtered = Filtered::new(Pid::new(PidConfig::default()).unwrap(), &filter).unwrap();
    let kal = run(&mut filtered, &sc);
    show("pid raw, noisy sensor", &raw);
    show("pid + Kalman, noisy sensor", &kal);
    let (a, b) = (
        raw.metrics.window(1).unwrap(),
        kal.metrics.window(1).unwrap(),
    );
    assert!(b.rmse < 0.7 * a.rmse, "raw {a:?} filtered {b:?}");
}

#[test]
#[ignore = "exploration: prints the Table 4 comparison for every NASTSM variant"]
fn explore_nastsm() {
    for case in [FrictionPreset::Table4Case1, FrictionPreset::Table4Case2] {
        for reading in [NastsmReading::Literal, NastsmReading::Completed] {
            for friction in [
                FrictionCompensation::Input,
                FrictionCompensation::None,
                FrictionCompensation::Coulomb {
                    fc: 10.0,
                    velocity_scale: 1e-3,
                },
            ] {
                let r = run(&mut nastsm(reading, friction), &Scenario::table4(case));
                show(&format!("{case:?} {reading:?} {friction:?}"), &r);
            }
        }
    }
}

#[test]
#[ignore = "exploration: NASTSM start-up for several h(0)"]
fn explore_nastsm_h0() {
    let sc = Scenario {
        metrics: MetricsConfig {
            end_s: 40.0,
            window_s: 10.0,
            ..MetricsConfig::table4()
        },
        ..Scenario::table4(FrictionPreset::Table4Case1)
    };
    for h0 in [0.0, 5.0, 25.0, 100.0] {
        let mut c = Nastsm::new(NastsmConfig {
            h0,
            ..NastsmConfig::default()
        })
        .unwrap();
        let r = run(&mut c, &sc);
        show(&format!("literal h0 = {h0}"), &r);
    }
}
