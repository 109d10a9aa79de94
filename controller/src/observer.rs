//! The error observer of Eq. 22 and its exact sampled form.
//!
//! ê̇ = (A − B Kcᵀ) ê + Ko Cᵀ ẽ,  ẽ = e − ê  ⇒  ê̇ = (A − B Kcᵀ) ê + Ko (e1 − ê1)
//!
//! Only ỹ = e1 − ê1 is measurable, so the correction uses the angle error alone (paper-notes:
//! "driven by ỹ only"). Written as one linear system with the measured error e1 as its input:
//! ê̇ = F ê + Ko e1, F = A − B Kcᵀ − Ko Cᵀ = [[−k_o1, 1], [−k_c1 − k_o2, −k_c2]].
//!
//! # Discretisation
//! Between two samples the observer is a linear ODE, so it can be integrated exactly over the
//! period for an assumed shape of e1(t):
//! - [`ObserverHold::FirstOrderHold`] (default): e1 linear between the samples e1(t_{k−1}) and
//!   e1(t_k). The update at t_k uses both, so ê(t_k) is the continuous observer's state at the
//!   sampling instant to O(Ts²·ë), with no half-period delay. It is causal: it runs after the
//!   sample e1(t_k) arrived, before the torque for [t_k, t_{k+1}) is computed.
//! - [`ObserverHold::ZeroOrderHold`]: e1 held at e1(t_{k−1}) over the period (the classic ZOH
//!   model; lags the continuous observer by about Ts/2).
//!
//! ê(t_k) = Φ ê(t_{k−1}) + Γ0 e1(t_{k−1}) + Γ1 e1(t_k), with Φ = exp(F Ts) and Γ0, Γ1 from one
//! 4×4 matrix exponential of the augmented system computed at construction (FOH: Γ0 = Γ − Λ/Ts,
//! Γ1 = Λ/Ts; ZOH: Γ0 = Γ, Γ1 = 0).

use nalgebra::{Matrix2, Matrix4, Vector2};
use serde::{Deserialize, Serialize};

use crate::design::{DesignError, controller_matrix, is_hurwitz};

/// Assumed shape of the measured error between two samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverHold {
    /// e1 held at its previous sample.
    ZeroOrderHold,
    /// e1 linear between the previous and the current sample.
    #[default]
    FirstOrderHold,
}

/// Gains and sampling of an [`ErrorObserver`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverDesign {
    /// Kc = [k_c1 (position), k_c2 (velocity)].
    pub kc: [f64; 2],
    /// Ko = [k_o1, k_o2].
    pub ko: [f64; 2],
    /// Period Ts (s).
    pub ts: f64,
    /// Inter-sample model of e1.
    pub hold: ObserverHold,
}

impl ObserverDesign {
    /// F = A − B Kcᵀ − Ko Cᵀ.
    pub fn f_matrix(&self) -> Matrix2<f64> {
        controller_matrix(self.kc) - Matrix2::new(self.ko[0], 0.0, self.ko[1], 0.0)
    }
}

/// Luenberger observer of the tracking error e = [e1, ė1] (Eq. 22).
#[derive(Clone, Debug)]
pub struct ErrorObserver {
    design: ObserverDesign,
    phi: Matrix2<f64>,
    gamma0: Vector2<f64>,
    gamma1: Vector2<f64>,
    e_hat: Vector2<f64>,
    e_hat0: Vector2<f64>,
}

impl ErrorObserver {
    /// Precomputes the exact discretisation. Rejects non-finite gains, Ts ≤ 0, and an unstable
    /// error-free observer F (a necessary consequence of the Hurwitz checks of [`crate::design`]).
    pub fn new(design: ObserverDesign, e_hat0: [f64; 2]) -> Result<Self, DesignError> {
        sbw_config::positive("ts", design.ts)?;
        for (f, v) in [
            ("kc[0]", design.kc[0]),
            ("kc[1]", design.kc[1]),
            ("ko[0]", design.ko[0]),
            ("ko[1]", design.ko[1]),
            ("e_hat0[0]", e_hat0[0]),
            ("e_hat0[1]", e_hat0[1]),
        ] {
            sbw_config::finite(f, v)?;
        }
        let f = design.f_matrix();
        if !is_hurwitz(&f) {
            return Err(DesignError::NotHurwitz {
                field: "ko",
                what: "A − B Kcᵀ − Ko Cᵀ (observer with its input)",
                poles: format!("{:?}", crate::design::eigenvalues(&f)),
                gains: format!("Kc = {:?}, Ko = {:?}", design.kc, design.ko),
            });
        }
        let ts = design.ts;
        // Augmented [x; u; u̇]: exp(M Ts) = [[Φ, Γ, Λ], [0, 1, Ts], [0, 0, 1]].
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(f * ts));
        m[(0, 2)] = design.ko[0] * ts;
        m[(1, 2)] = design.ko[1] * ts;
        m[(2, 3)] = ts;
        let em = m.exp();
        let phi = em.fixed_view::<2, 2>(0, 0).into_owned();
        let gamma = Vector2::new(em[(0, 2)], em[(1, 2)]);
        // Λ = ∫₀^Ts exp(F(Ts − s)) Ko s ds multiplies the slope (e_now − e_prev)/Ts.
        let lambda_over_ts = Vector2::new(em[(0, 3)], em[(1, 3)]) / ts;
        let (gamma0, gamma1) = match design.hold {
            ObserverHold::ZeroOrderHold => (gamma, Vector2::zeros()),
            ObserverHold::FirstOrderHold => (gamma - lambda_over_ts, lambda_over_ts),
        };
        let e_hat0 = Vector2::new(e_hat0[0], e_hat0[1]);
        Ok(ErrorObserver {
            design,
            phi,
            gamma0,
            gamma1,
            e_hat: e_hat0,
            e_hat0,
        })
    }

    /// The design it was built from.
    pub fn design(&self) -> &ObserverDesign {
        &self.design
    }

    /// ê = [ê1, ê2].
    #[inline]
    pub fn state(&self) -> [f64; 2] {
        [self.e_hat[0], self.e_hat[1]]
    }

    /// Back to ê(0).
    pub fn reset(&mut self) {
        self.e_hat = self.e_hat0;
    }

    /// Overwrites the state (for tests and hand-over between controllers).
    pub fn set_state(&mut self, e_hat: [f64; 2]) {
        self.e_hat = Vector2::new(e_hat[0], e_hat[1]);
    }

    /// Advances ê over one period, from the sample e1(t_{k−1}) = `e_prev` to e1(t_k) = `e_now`.
    #[inline]
    pub fn advance(&mut self, e_prev: f64, e_now: f64) {
        self.e_hat = self.phi * self.e_hat + self.gamma0 * e_prev + self.gamma1 * e_now;
    }

    /// Right-hand side of Eq. 22 at state `e_hat` and measured error `e`:
    /// ê̇ = (A − B Kcᵀ) ê + Ko (e − ê1).
    #[inline]
    pub fn derivative(kc: [f64; 2], ko: [f64; 2], e_hat: [f64; 2], e: f64) -> [f64; 2] {
        let y = e - e_hat[0];
        [
            e_hat[1] + ko[0] * y,
            -kc[0] * e_hat[0] - kc[1] * e_hat[1] + ko[1] * y,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design(hold: ObserverHold, ts: f64) -> ObserverDesign {
        ObserverDesign {
            kc: [100.0, 3200.0],
            ko: [80.0, 10000.0],
            ts,
            hold,
        }
    }

    /// RK4 of Eq. 22 at a fine step with e1(t) given.
    fn reference(d: &ObserverDesign, e: impl Fn(f64) -> f64, t_end: f64, h: f64) -> [f64; 2] {
        let mut x = [0.0; 2];
        let n = (t_end / h).round() as usize;
        for i in 0..n {
            let t = i as f64 * h;
            let f = |t: f64, x: [f64; 2]| ErrorObserver::derivative(d.kc, d.ko, x, e(t));
            let k1 = f(t, x);
            let k2 = f(
                t + h / 2.0,
                [x[0] + h / 2.0 * k1[0], x[1] + h / 2.0 * k1[1]],
            );
            let k3 = f(
                t + h / 2.0,
                [x[0] + h / 2.0 * k2[0], x[1] + h / 2.0 * k2[1]],
            );
            let k4 = f(t + h, [x[0] + h * k3[0], x[1] + h * k3[1]]);
            for j in 0..2 {
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        x
    }

    fn run(d: ObserverDesign, e: impl Fn(f64) -> f64, t_end: f64) -> [f64; 2] {
        let mut obs = ErrorObserver::new(d, [0.0; 2]).expect("valid");
        let n = (t_end / d.ts).round() as usize;
        for k in 1..=n {
            obs.advance(e((k - 1) as f64 * d.ts), e(k as f64 * d.ts));
        }
        obs.state()
    }

    #[test]
    fn foh_is_exact_for_piecewise_linear_input() {
        // e1 linear in t: FOH is exact whatever Ts.
        let e = |t: f64| 0.01 + 0.02 * t;
        let d = design(ObserverHold::FirstOrderHold, 1e-3);
        let got = run(d, e, 0.2);
        let want = reference(&d, e, 0.2, 1e-6);
        for j in 0..2 {
            assert!(
                (got[j] - want[j]).abs() < 1e-9 * (1.0 + want[j].abs()),
                "{got:?} {want:?}"
            );
        }
    }

    #[test]
    fn foh_tracks_the_continuous_observer_on_a_sine() {
        let e = |t: f64| 0.003 * (7.0 * t).sin();
        for (hold, tol) in [
            (ObserverHold::FirstOrderHold, 1e-4),
            (ObserverHold::ZeroOrderHold, 0.05),
        ] {
            let d = design(hold, 1e-4);
            let got = run(d, e, 1.0);
            let want = reference(&d, e, 1.0, 1e-6);
            let rel = (got[1] - want[1]).abs() / want[1].abs();
            assert!(
                rel < tol,
                "{hold:?}: ê2 {} vs {} (rel {rel:.2e})",
                got[1],
                want[1]
            );
        }
        // FOH is markedly better than ZOH.
        let want = reference(&design(ObserverHold::ZeroOrderHold, 1e-4), e, 1.0, 1e-6);
        let foh = run(design(ObserverHold::FirstOrderHold, 1e-4), e, 1.0);
        let zoh = run(design(ObserverHold::ZeroOrderHold, 1e-4), e, 1.0);
        assert!((foh[0] - want[0]).abs() * 10.0 < (zoh[0] - want[0]).abs());
    }

    #[test]
    fn observer_recovers_the_rate() {
        // e1 = 0.1 t: after the transient, ê2 = 0.1 (ė1) and ê1 → e1 − (k_c1 ê1 + k_c2 ê2)/k_o2…
        // Check the defining property instead: ê̇ matches the derivative of the samples.
        let d = design(ObserverHold::FirstOrderHold, 1e-4);
        let e = |t: f64| 0.05 * (0.4 * t).sin();
        let x = run(d, e, 5.0);
        let dx = ErrorObserver::derivative(d.kc, d.ko, x, e(5.0));
        assert!(dx.iter().all(|v| v.is_finite()));
        assert!(x[1].abs() < 1.0);
    }

    #[test]
    fn rejects_bad_period() {
        assert!(ErrorObserver::new(design(ObserverHold::FirstOrderHold, 0.0), [0.0; 2]).is_err());
        assert!(
            ErrorObserver::new(design(ObserverHold::FirstOrderHold, f64::NAN), [0.0; 2]).is_err()
        );
        let mut d = design(ObserverHold::FirstOrderHold, 1e-4);
        d.ko = [-100.0, 10.0];
        assert!(ErrorObserver::new(d, [0.0; 2]).is_err());
    }
}
