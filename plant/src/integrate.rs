//! Fixed-step integration of a one-degree-of-freedom mechanism with friction.
//!
//! The integrators are generic over the [`Mechanics`] (everything but friction) and the
//! [`FrictionModel`], so the same code steps the steer-by-wire plant of Eq. 5 and, in the tests,
//! the mass–spring stick-slip benchmark of Canudas de Wit et al. (1995).

use serde::{Deserialize, Serialize};

use crate::friction::{FrictionModel, FrictionState, MAX_FRICTION_STATES, StageAnchor};

/// A one-degree-of-freedom mechanism `m ẍ = force(t, x, ẋ) − τ_fric`.
pub trait Mechanics {
    /// Inverse of the (generalised) inertia, 1/m.
    fn inv_inertia(&self) -> f64;

    /// Sum of all non-friction generalised forces at absolute time `t`, position `x`, velocity `v`.
    fn force(&self, t: f64, x: f64, v: f64) -> f64;
}

/// State of a [`Mechanics`] with friction: position, velocity and the friction model's state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MechState {
    /// Position (rad for the SbW plant: δ_f).
    pub x: f64,
    /// Velocity (rad/s: δ̇_f).
    pub v: f64,
    /// Friction state (the bristle deflection z for LuGre and Dahl).
    pub z: FrictionState,
}

/// Fixed-step integration method for one substep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classic explicit fourth-order Runge–Kutta on (x, v, z). Accurate, but unstable for the
    /// LuGre bristle once the substep exceeds about 2.8 / (σ0|v|/G(v)).
    Rk4,
    /// Stiff-safe: RK4 for the mechanics (x, v) with the bristle state advanced by its exact
    /// exponential solution at each stage's velocity (ż = v − a(v) z is linear in z at fixed v).
    /// Stable for any bristle rate a·h; second order in z (the final update uses the step's mean
    /// velocity Δx/h). Identical to [`Integrator::Rk4`] for models without state.
    Rk4ExponentialBristle,
    /// Per substep, [`Integrator::Rk4`] while the bristle is mild — the bound
    /// a·h ≤ (σ0/F_c)(|v| + 2h|v̇|)·h ≤ 0.5, a sixth of RK4's stability limit — and
    /// [`Integrator::Rk4ExponentialBristle`] otherwise. Fourth order and as fast as RK4 in the
    /// Section 5 regime (a·h ≈ 0.03 at 1e-4 s), stiff-safe where it matters. The default.
    #[default]
    Hybrid,
}

impl Integrator {
    /// Advances `s` from time `t` by one substep `h`.
    #[inline]
    pub fn step<M, F>(self, mech: &M, friction: &F, t: f64, h: f64, s: &mut MechState)
    where
        M: Mechanics + ?Sized,
        F: FrictionModel + ?Sized,
    {
        let w = mech.inv_inertia();
        // Stage 1 is the same for all methods.
        let (tau1, kz1, anchor) = friction.torque_and_derivative_anchored(s.v, &s.z);
        let kv1 = w * (mech.force(t, s.x, s.v) - tau1);
        let explicit = match self {
            Self::Rk4 => true,
            Self::Rk4ExponentialBristle => false,
            Self::Hybrid => {
                let v_bound = s.v.abs() + 2.0 * h * kv1.abs();
                friction.bristle_rate_per_velocity() * v_bound * h <= HYBRID_THRESHOLD
            }
        };
        if explicit {
            rk4(mech, friction, t, h, s, (kv1, &kz1, &anchor));
        } else {
            rk4_exponential_bristle(mech, friction, t, h, s, (kv1, &anchor));
        }
    }
}

/// What stage 1 of a substep hands to the later stages: k_v1, k_z1 and the friction's anchor.
type Stage1<'a> = (f64, &'a FrictionState, &'a StageAnchor);

/// Largest estimated bristle rate × substep for which [`Integrator::Hybrid`] uses explicit RK4.
pub const HYBRID_THRESHOLD: f64 = 0.5;

#[inline(always)]
fn axpy(z: &FrictionState, a: f64, k: &FrictionState) -> FrictionState {
    let mut out = *z;
    for i in 0..MAX_FRICTION_STATES {
        out[i] += a * k[i];
    }
    out
}

#[inline]
fn rk4<M, F>(mech: &M, fr: &F, t: f64, h: f64, s: &mut MechState, stage1: Stage1)
where
    M: Mechanics + ?Sized,
    F: FrictionModel + ?Sized,
{
    let (kv1, kz1, anchor) = stage1;
    let w = mech.inv_inertia();
    let hh = 0.5 * h;
    let (x, v, z) = (s.x, s.v, s.z);

    let (x2, v2, z2) = (x + hh * v, v + hh * kv1, axpy(&z, hh, kz1));
    let (tau2, kz2) = fr.torque_and_derivative_near(v2, &z2, anchor);
    let kv2 = w * (mech.force(t + hh, x2, v2) - tau2);

    let (x3, v3, z3) = (x + hh * v2, v + hh * kv2, axpy(&z, hh, &kz2));
    let (tau3, kz3) = fr.torque_and_derivative_near(v3, &z3, anchor);
    let kv3 = w * (mech.force(t + hh, x3, v3) - tau3);

    let (x4, v4, z4) = (x + h * v3, v + h * kv3, axpy(&z, h, &kz3));
    let (tau4, kz4) = fr.torque_and_derivative_near(v4, &z4, anchor);
    let kv4 = w * (mech.force(t + h, x4, v4) - tau4);

    let h6 = h / 6.0;
    s.x = x + h6 * (v + 2.0 * (v2 + v3) + v4);
    s.v = v + h6 * (kv1 + 2.0 * (kv2 + kv3) + kv4);
    for i in 0..MAX_FRICTION_STATES {
        s.z[i] = z[i] + h6 * (kz1[i] + 2.0 * (kz2[i] + kz3[i]) + kz4[i]);
    }
}

#[inline]
fn rk4_exponential_bristle<M, F>(
    mech: &M,
    fr: &F,
    t: f64,
    h: f64,
    s: &mut MechState,
    (kv1, anchor): (f64, &StageAnchor),
) where
    M: Mechanics + ?Sized,
    F: FrictionModel + ?Sized,
{
    let w = mech.inv_inertia();
    let hh = 0.5 * h;
    let (x, v, z) = (s.x, s.v, s.z);

    // Each stage sees the bristle state the exact solution gives after the stage offset c·h at the
    // stage velocity, instead of an explicit extrapolation z + c·h·ż that overshoots when a·h > 2.
    let (x2, v2) = (x + hh * v, v + hh * kv1);
    let (_, tau2) = fr.advance_and_torque_near(v2, &z, hh, anchor);
    let kv2 = w * (mech.force(t + hh, x2, v2) - tau2);

    let (x3, v3) = (x + hh * v2, v + hh * kv2);
    let (_, tau3) = fr.advance_and_torque_near(v3, &z, hh, anchor);
    let kv3 = w * (mech.force(t + hh, x3, v3) - tau3);

    let (x4, v4) = (x + h * v3, v + h * kv3);
    let (_, tau4) = fr.advance_and_torque_near(v4, &z, h, anchor);
    let kv4 = w * (mech.force(t + h, x4, v4) - tau4);

    // Mean velocity over the substep (Δx / h): the exponential-midpoint rule for z.
    let v_mean = (v + 2.0 * (v2 + v3) + v4) / 6.0;
    s.x = x + h * v_mean;
    s.v = v + h / 6.0 * (kv1 + 2.0 * (kv2 + kv3) + kv4);
    fr.advance_state(v_mean, &mut s.z, h);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::friction::{Coulomb, LuGre, Viscous};

    /// Free mass with a linear spring: x'' = -x (m = 1, k = 1).
    struct Oscillator;
    impl Mechanics for Oscillator {
        fn inv_inertia(&self) -> f64 {
            1.0
        }
        fn force(&self, _t: f64, x: f64, _v: f64) -> f64 {
            -x
        }
    }

    #[test]
    fn rk4_is_fourth_order_on_a_damped_oscillator() {
        // Viscous friction gives x'' + c x' + x = 0 with a closed-form solution.
        let c = 0.5;
        let fr = Viscous { sigma2: c };
        let exact = |t: f64| {
            let wd = (1.0 - c * c / 4.0_f64).sqrt();
            (-c * t / 2.0).exp() * ((wd * t).cos() + c / (2.0 * wd) * (wd * t).sin())
        };
        let err = |n: usize| {
            let h = 10.0 / n as f64;
            let mut s = MechState {
                x: 1.0,
                ..Default::default()
            };
            for i in 0..n {
                Integrator::Rk4.step(&Oscillator, &fr, i as f64 * h, h, &mut s);
            }
            (s.x - exact(10.0)).abs()
        };
        let ratio = err(200) / err(400);
        assert!((12.0..20.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn both_integrators_agree_for_static_models() {
        let fr = Coulomb::new(0.3);
        let mut a = MechState {
            x: 1.0,
            ..Default::default()
        };
        let (mut b, mut c) = (a, a);
        for i in 0..1000 {
            let t = i as f64 * 1e-3;
            Integrator::Rk4.step(&Oscillator, &fr, t, 1e-3, &mut a);
            Integrator::Rk4ExponentialBristle.step(&Oscillator, &fr, t, 1e-3, &mut b);
            Integrator::Hybrid.step(&Oscillator, &fr, t, 1e-3, &mut c);
        }
        assert_eq!(a, b);
        assert_eq!(a, c);
    }

    #[test]
    fn exponential_bristle_stays_bounded_where_rk4_diverges() {
        // Constant drive at high speed: a = σ0 |v| / G is huge, a·h ≫ 2.8.
        struct Drive;
        impl Mechanics for Drive {
            fn inv_inertia(&self) -> f64 {
                1.0
            }
            fn force(&self, _t: f64, _x: f64, _v: f64) -> f64 {
                2.0
            }
        }
        let fr = LuGre {
            sigma0: 1e5,
            sigma1: 0.0,
            sigma2: 0.0,
            fc: 1.0,
            fs: 1.5,
            vs: 1e-3,
        };
        let start = MechState {
            x: 0.0,
            v: 1.0,
            z: [0.0],
        };
        let (mut a, mut b, mut c) = (start, start, start);
        for i in 0..100 {
            let t = i as f64 * 1e-3;
            Integrator::Rk4.step(&Drive, &fr, t, 1e-3, &mut a);
            Integrator::Rk4ExponentialBristle.step(&Drive, &fr, t, 1e-3, &mut b);
            Integrator::Hybrid.step(&Drive, &fr, t, 1e-3, &mut c);
        }
        assert_eq!(b, c, "hybrid must take the stiff-safe branch here");
        assert!(
            a.z[0].is_nan() || a.z[0].abs() >= 1.0,
            "rk4 should diverge, z = {}",
            a.z[0]
        );
        // The bristle never leaves |z| <= Fs/σ0 and the mass accelerates at (2 - Fc)/m.
        assert!(b.z[0].abs() <= 1.5e-5 + 1e-18, "z = {}", b.z[0]);
        assert!((b.v - (1.0 + 0.1)).abs() < 1e-3, "v = {}", b.v);
    }
}
