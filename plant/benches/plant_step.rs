//! One control period (Ts = 1e-4 s) of the plant with LuGre friction (Section 5, Environment 1).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_plant::{
    Friction, FrictionPreset, FrictionSchedule, Integrator, IntegratorConfig, LuGre, Plant,
    PlantConfig,
};

fn plant(method: Integrator, friction: FrictionSchedule) -> Plant {
    Plant::new(PlantConfig {
        friction,
        integrator: IntegratorConfig {
            method,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let lugre = || FrictionSchedule::constant(Friction::LuGre(LuGre::default()));
    for (name, method) in [
        (
            "plant_step_lugre_rk4_exponential_bristle",
            Integrator::Rk4ExponentialBristle,
        ),
        ("plant_step_lugre_rk4", Integrator::Rk4),
        ("plant_step_lugre_hybrid", Integrator::Hybrid),
    ] {
        let mut p = plant(method, lugre());
        let mut k = 0u64;
        c.bench_function(name, |b| {
            b.iter(|| {
                // A slowly varying command keeps the wheel sliding back and forth.
                k = k.wrapping_add(1);
                let tau = if (k / 20_000) % 2 == 0 { 120.0 } else { -120.0 };
                p.step(black_box(tau), black_box(1e-4));
                black_box(p.angle())
            })
        });
    }
    let mut p = plant(
        Integrator::default(),
        FrictionPreset::Table1Environment2.schedule(),
    );
    c.bench_function("plant_step_environment2_coulomb_segment", |b| {
        b.iter(|| {
            p.step(black_box(50.0), black_box(1e-4));
            black_box(p.angle())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
