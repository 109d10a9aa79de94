//! No heap allocation in a control step, a reference sample or a metrics update: a counting
//! global allocator wraps the system one and the steady-state loops must not touch it.

// A `GlobalAlloc` implementation is `unsafe` by definition; this test binary is the only place
// in the crate that needs it.
#![allow(unsafe_code)]

use sbw_controller::kalman::{Filtered, KalmanConfig, MeasurementFilterConfig};
use sbw_controller::metrics::{Band, MetricsConfig, StepMetrics, WindowedMetrics};
use sbw_controller::nastsm::{Nastsm, NastsmConfig, NastsmReading};
use sbw_controller::pid::{AntiWindup, Pid, PidConfig};
use sbw_controller::reference::{
    ChirpConfig, ReferenceConfig, ReferenceGenerator, ReferencePreset, StepsConfig, TableReference,
    Transition,
};
use sbw_controller::{ControlInput, Controller};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations_in;

fn drive(ctrl: &mut dyn Controller, reference: &ReferenceGenerator, steps: u32) -> f64 {
    // A crude plant (double integrator with stiffness) so that the states move.
    let (mut x, mut v) = (0.0f64, 0.0f64);
    let ts = ctrl.period();
    let mut acc = 0.0;
    for k in 0..steps {
        let t = f64::from(k) * ts;
        let input = ControlInput {
            t,
            delta: x,
            reference: reference.sample(t),
            rate: (k % 2 == 0).then_some(v),
            friction_torque: Some(10.0 * (v / 1e-3).tanh()),
        };
        let tau = ctrl.step(&input).tau_sm;
        let a = (18.0 * tau - 16.2 * v - 950.0 * x.tanh()) / 5.258;
        v += a * ts;
        x += v * ts;
        acc += tau;
    }
    acc
}

#[test]
fn the_counter_counts() {
    let n = allocations_in(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(n, 1);
}

#[test]
fn control_steps_do_not_allocate() {
    let sine = ReferenceGenerator::new(&ReferenceConfig::default()).unwrap();
    let mut controllers: Vec<Box<dyn Controller>> = vec![
        Box::new(Nastsm::new(NastsmConfig::default()).unwrap()),
        Box::new(
            Nastsm::new(NastsmConfig {
                reading: NastsmReading::Completed,
                rate_filter_s: 1e-3,
                ..NastsmConfig::default()
            })
            .unwrap(),
        ),
        Box::new(Pid::new(PidConfig::default()).unwrap()),
        Box::new(
            Pid::new(PidConfig {
                anti_windup: AntiWindup::Clamping,
                output_limit: Some(5.0),
                ..PidConfig::default()
            })
            .unwrap(),
        ),
        Box::new(
            Filtered::new(
                Pid::new(PidConfig::default()).unwrap(),
                &MeasurementFilterConfig::Kalman(KalmanConfig::section6()),
            )
            .unwrap(),
        ),
        Box::new(
            Filtered::new(
                Nastsm::new(NastsmConfig::default()).unwrap(),
                &MeasurementFilterConfig::LowPass {
                    time_constant: 1e-3,
                },
            )
            .unwrap(),
        ),
    ];
    for c in &mut controllers {
        let mut out = 0.0;
        let n = allocations_in(|| out = drive(c.as_mut(), &sine, 20_000));
        assert!(out.is_finite());
        assert_eq!(n, 0, "{} allocated {n} times in 20 000 steps", c.name());
        let n = allocations_in(|| c.reset());
        assert_eq!(n, 0, "{} reset allocated", c.name());
    }
}

#[test]
fn reference_samples_do_not_allocate() {
    let csv: String = (0..100)
        .map(|i| format!("{},{}\n", f64::from(i) * 0.1, (f64::from(i) * 0.1).sin()))
        .collect();
    let generators = [
        ReferenceGenerator::new(&ReferenceConfig::default()).unwrap(),
        ReferenceGenerator::new(&ReferenceConfig::Preset {
            name: ReferencePreset::Table6Steps,
        })
        .unwrap(),
        ReferenceGenerator::new(&ReferenceConfig::Steps(StepsConfig {
            transition: Transition::Smoothstep { duration_s: 1.0 },
            ..StepsConfig::table6()
        }))
        .unwrap(),
        ReferenceGenerator::new(&ReferenceConfig::Chirp(ChirpConfig::default())).unwrap(),
        ReferenceGenerator::Table(TableReference::parse_csv(&csv).unwrap()),
    ];
    for g in &generators {
        let mut acc = 0.0;
        let n = allocations_in(|| {
            for k in 0..10_000u32 {
                let r = g.sample(f64::from(k) * 0.04 - 5.0);
                acc += r.delta_d + r.delta_d_dot + r.delta_d_ddot;
            }
        });
        assert!(acc.is_finite());
        assert_eq!(n, 0, "{g:?}");
    }
}

#[test]
fn metrics_updates_do_not_allocate() {
    let mut m = WindowedMetrics::new(&MetricsConfig::default()).unwrap();
    let mut s = StepMetrics::new([(1.0, 0.0, 0.3), (2.0, 0.3, 0.0)], Band::default()).unwrap();
    let n = allocations_in(|| {
        for k in 0..200_000u32 {
            let t = f64::from(k) * 1e-3;
            m.push(t, (t * 0.1).sin() * 1e-3);
            s.push(t * 0.02, 0.3);
        }
        let _ = m.overall();
        let _ = m.windows().map(|w| w.rmse).sum::<f64>();
        let _ = s.results().count();
    });
    assert_eq!(n, 0);
    assert_eq!(m.overall().samples, 180_001);
}
