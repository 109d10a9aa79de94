//! One control period (Ts = 1e-4 s) of the plant with LuGre friction (Section 5, Environment 1),
//! inside a realistic closed loop: a PD law with model feedforward tracking δ_d = 0.3 sin(0.4 t)
//! (a few ns; the reference comes from a rotation recurrence, no trigonometry per step).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_plant::{
    Friction, FrictionPreset, FrictionSchedule, Integrator, IntegratorConfig, LuGre, Plant,
    PlantConfig,
};

const TS: f64 = 1e-4;

struct Loop {
    plant: Plant,
    /// (sin, cos) of 0.4 t, advanced by a rotation each step.
    sc: (f64, f64),
    rot: (f64, f64),
}

impl Loop {
    fn new(method: Integrator, friction: FrictionSchedule) -> Self {
        let plant = Plant::new(PlantConfig {
            friction,
            integrator: IntegratorConfig {
                method,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        Self {
            plant,
            sc: (0.0, 1.0),
            rot: ((0.4 * TS).sin(), (0.4 * TS).cos()),
        }
    }

    #[inline]
    fn control(&mut self) -> f64 {
        let (s, c) = self.sc;
        self.sc = (
            s * self.rot.1 + c * self.rot.0,
            c * self.rot.1 - s * self.rot.0,
        );
        let (d, dd) = (0.3 * s, 0.12 * c);
        let p = &self.plant;
        // J_e (Kp e + Kd ė) + B_e δ̇_d + η δ_d (tanh δ_d ≈ δ_d is fine for a load generator).
        (5.258 * (400.0 * (d - p.angle()) + 40.0 * (dd - p.rate())) + 16.2 * dd + 950.0 * d) / 18.0
    }
}

fn bench(c: &mut Criterion) {
    let lugre = || FrictionSchedule::constant(Friction::LuGre(LuGre::default()));
    for (name, method, friction) in [
        ("plant_step_lugre_hybrid", Integrator::Hybrid, lugre()),
        ("plant_step_lugre_rk4", Integrator::Rk4, lugre()),
        (
            "plant_step_lugre_rk4_exponential_bristle",
            Integrator::Rk4ExponentialBristle,
            lugre(),
        ),
        (
            "plant_step_environment2_hybrid",
            Integrator::Hybrid,
            FrictionPreset::Table1Environment2.schedule(),
        ),
    ] {
        let mut l = Loop::new(method, friction);
        c.bench_function(name, |b| {
            b.iter(|| {
                let tau = l.control();
                l.plant.step(black_box(tau), black_box(TS));
                black_box(l.plant.angle())
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
