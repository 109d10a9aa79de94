//! The classic LuGre stick-slip benchmark (Canudas de Wit, Olsson, Åström, Lischinsky 1995):
//! a 1 kg mass on a 2 N/m spring whose free end is pulled at 0.1 m/s, LuGre friction with
//! σ0 = 1e5, σ1 = √1e5, σ2 = 0.4, Fc = 1, Fs = 1.5, vs = 1e-3, simulated for 30 s.

use std::sync::OnceLock;

use sbw_plant::{FrictionModel, Integrator, LuGre, MechState, Mechanics};

struct PulledSpring;

impl Mechanics for PulledSpring {
    fn inv_inertia(&self) -> f64 {
        1.0
    }
    fn force(&self, t: f64, x: f64, _v: f64) -> f64 {
        2.0 * (0.1 * t - x)
    }
}

fn friction() -> LuGre {
    LuGre {
        sigma0: 1e5,
        sigma1: 1e5_f64.sqrt(),
        sigma2: 0.4,
        fc: 1.0,
        fs: 1.5,
        vs: 1e-3,
    }
}

/// Samples (x, v, F_fric) every 10 ms over 30 s.
fn simulate(method: Integrator, h: f64) -> Vec<(f64, f64, f64)> {
    let fr = friction();
    let steps_per_sample = (0.01 / h).round() as usize;
    let mut s = MechState::default();
    let mut out = Vec::with_capacity(3001);
    out.push((s.x, s.v, fr.torque(s.v, &s.z)));
    let mut k = 0usize;
    for _ in 0..3000 {
        for _ in 0..steps_per_sample {
            method.step(&PulledSpring, &fr, k as f64 * h, h, &mut s);
            k += 1;
        }
        out.push((s.x, s.v, fr.torque(s.v, &s.z)));
    }
    out
}

fn max_diff(a: &[(f64, f64, f64)], b: &[(f64, f64, f64)]) -> (f64, f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0, 0.0), |m, (p, q)| {
        (
            f64::max(m.0, (p.0 - q.0).abs()),
            f64::max(m.1, (p.1 - q.1).abs()),
            f64::max(m.2, (p.2 - q.2).abs()),
        )
    })
}

/// Fine-step reference: explicit RK4 at h = 5e-6 s, where a·h = σ0|v|h/G(v) ≤ 0.2 (RK4 at 1e-5
/// already agrees with 1e-6 to 1e-12 m).
fn reference() -> &'static [(f64, f64, f64)] {
    static REF: OnceLock<Vec<(f64, f64, f64)>> = OnceLock::new();
    REF.get_or_init(|| simulate(Integrator::Rk4, 5e-6))
}

#[test]
fn reference_shows_the_stick_slip_cycle() {
    let r = reference();
    // Sticking for the first ~7 s while the spring loads up to nearly F_s, then slip.
    assert!(r[700].0 < 1e-4, "x(7) = {}", r[700].0);
    let f_peak = r.iter().map(|p| p.2).fold(0.0, f64::max);
    assert!((1.4..1.5).contains(&f_peak), "peak friction {f_peak}");
    // Count slip phases: v rising through 0.05 m/s.
    let slips = r
        .windows(2)
        .filter(|w| w[0].1 < 0.05 && w[1].1 >= 0.05)
        .count();
    assert_eq!(slips, 4);
    // The mass never moves backwards appreciably, and ends near 2.545 m.
    assert!(r.iter().all(|p| p.1 > -1e-3));
    assert!((r[3000].0 - 2.545).abs() < 1e-3, "x(30) = {}", r[3000].0);
}

#[test]
fn stiff_safe_integrator_reproduces_the_reference() {
    let r = reference();
    // (method, h, tolerance on x [m], on v [m/s], on F [N]). Measured errors are about a third of
    // these. The stiff-safe method is second order (errors shrink 100-fold per 10-fold step); the
    // hybrid one is RK4 in the sticking phases and stiff-safe only in the slips, hence far better.
    for (method, h, tx, tv, tf) in [
        (Integrator::Rk4ExponentialBristle, 1e-4, 3e-6, 5e-6, 6e-4),
        (Integrator::Rk4ExponentialBristle, 1e-3, 3e-4, 5e-4, 0.05),
        (Integrator::Hybrid, 1e-4, 1e-9, 4e-8, 1.5e-5),
        (Integrator::Hybrid, 1e-3, 8e-6, 1.5e-5, 3e-3),
    ] {
        let s = simulate(method, h);
        let (dx, dv, df) = max_diff(&s, r);
        eprintln!("{method:?} h = {h}: errors x {dx:e} v {dv:e} F {df:e}");
        assert!(
            s.iter()
                .all(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite()),
            "{method:?} h = {h}: non-finite state"
        );
        assert!(
            dx < tx && dv < tv && df < tf,
            "{method:?} h = {h}: errors {dx:e} {dv:e} {df:e}"
        );
    }
}

#[test]
fn explicit_rk4_fails_at_a_coarse_step_where_the_stiff_safe_one_does_not() {
    // At h = 1e-3, a·h = σ0 |v| h / G(v) reaches 37 in the slip phases: far outside RK4's
    // stability interval (about 2.8). The bristle state is thrown out of its physical range
    // |z| <= F_s/σ0 and the friction force is garbage, while the stiff-safe run stays bounded.
    let fr = friction();
    let run = |method: Integrator| {
        let h = 1e-3;
        let mut s = MechState::default();
        let (mut z_max, mut f_max) = (0.0_f64, 0.0_f64);
        for k in 0..30_000 {
            method.step(&PulledSpring, &fr, k as f64 * h, h, &mut s);
            z_max = z_max.max(s.z[0].abs());
            f_max = f_max.max(fr.torque(s.v, &s.z).abs());
            if !s.z[0].is_finite() {
                return (f64::INFINITY, f64::INFINITY);
            }
        }
        (z_max, f_max)
    };
    let z_bound = fr.fs / fr.sigma0;
    let (z_rk4, f_rk4) = run(Integrator::Rk4);
    assert!(
        z_rk4 > 10.0 * z_bound && f_rk4 > 100.0 * fr.fs,
        "rk4: z {z_rk4:e}, F {f_rk4:e}"
    );
    eprintln!("rk4 at 1e-3: max |z| {z_rk4:e} (bound {z_bound:e}), max |F| {f_rk4:e}");
    for method in [Integrator::Rk4ExponentialBristle, Integrator::Hybrid] {
        let (z_exp, f_exp) = run(method);
        assert!(z_exp <= z_bound * (1.0 + 1e-9), "{method:?} z {z_exp:e}");
        assert!(f_exp < 1.6, "{method:?} F {f_exp}");
    }
}

#[test]
fn both_integrators_converge_to_the_same_solution() {
    let a = simulate(Integrator::Rk4ExponentialBristle, 1e-5);
    let (dx, dv, df) = max_diff(&a, reference());
    assert!(dx < 3e-8 && dv < 5e-8 && df < 6e-6, "{dx:e} {dv:e} {df:e}");
}
