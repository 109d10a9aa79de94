//! The first estimate: Eq. 5 as a linear regression on smoothed derivatives.
//!
//! At every sample where the rig moves (|δ̇| above the rate noise), the Savitzky-Golay
//! estimates of δ, δ̇, δ̈ and of the torque give one row of
//! `k ū = J_e δ̈ + B δ̇ + η tanh δ + F_c s + (F_s − F_c) s e^{−(δ̇/v_s)²}`, s = sgn δ̇:
//! linear in (J_e, B, η, F_c, F_s − F_c) for a given v_s, which is searched on a grid. Samples
//! at rest are left out: there the friction is whatever holds the rig (pre-sliding), not the
//! curve. The smoothing biases J_e and the low-velocity points a little; the output-error fit
//! ([`crate::output_error`]) removes that bias, this estimate only has to start it in the right
//! basin.

use nalgebra::{DMatrix, DVector};

use crate::error::IdentifyError;
use crate::model::{Rig, Structure};
use crate::record::Record;
use crate::smooth::SavitzkyGolay;

/// Fewest moving samples the regression needs.
pub const MIN_MOVING: usize = 50;

/// The regression's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationError {
    /// The estimate (LuGre's σ0, σ1 and the lag are not in the regression: NaN / `None`).
    pub rig: Rig,
    /// Rows used (moving samples).
    pub moving: usize,
    /// RMS of the torque residual k ū − x θ (N·m).
    pub residual_rms: f64,
}

/// The regressors of one row and its target.
#[derive(Clone, Copy)]
struct Row {
    x: [f64; 4],
    target: f64,
}

fn rows(record: &Record, k_ratio: f64, sg: &SavitzkyGolay, v_min: f64) -> Vec<(f64, Row)> {
    let ts = record.ts();
    let u = record.torque();
    // The torque acting around t_k: the commands before and after the switch at t_k.
    let u_mid: Vec<f64> = (0..u.len())
        .map(|k| 0.5 * (u[k.saturating_sub(1)] + u[k]))
        .collect();
    (0..record.len())
        .filter_map(|k| {
            let y = sg.at(record.angle(), k, ts)?;
            let tau = sg.at(&u_mid, k, ts)?.value;
            (y.rate.abs() >= v_min).then(|| {
                let s = y.rate.signum();
                let row = Row {
                    x: [y.acceleration, y.rate, y.value.tanh(), s],
                    target: k_ratio * tau,
                };
                (y.rate, row)
            })
        })
        .collect()
}

/// Least squares of `rows` on (δ̈, δ̇, tanh δ, sgn δ̇): (J_e, B, η, F_c).
fn solve(rows: &[(f64, Row)]) -> Option<Vec<f64>> {
    let n = 4;
    let mut x = DMatrix::zeros(rows.len(), n);
    let mut b = DVector::zeros(rows.len());
    for (i, (_, r)) in rows.iter().enumerate() {
        for j in 0..n {
            x[(i, j)] = r.x[j];
        }
        b[i] = r.target;
    }
    // Columns scaled to unit norm: δ̈ and sgn differ by orders of magnitude.
    let norms: Vec<f64> = (0..n).map(|j| x.column(j).norm().max(1e-300)).collect();
    for (j, s) in norms.iter().enumerate() {
        x.column_mut(j).scale_mut(1.0 / s);
    }
    let svd = x.clone().svd(true, true);
    let theta_s = svd.solve(&b, 1e-12).ok()?;
    Some(theta_s.iter().zip(&norms).map(|(t, s)| t / s).collect())
}

/// v_s candidates: 40 points, log-spaced over 1 mrad/s .. 1 rad/s.
fn vs_grid() -> impl Iterator<Item = f64> {
    (0..40).map(|i| 10f64.powf(-3.0 + 3.0 * f64::from(i) / 39.0))
}

/// Largest |δ̈| (rad/s²) of a sample on the measured friction curve: the curve is the friction
/// in steady motion, and the smoothed δ̈ of a sharp turn is not to be trusted.
pub const STEADY_ACCELERATION: f64 = 1.0;

/// The measured friction curve: at every moving sample in steady motion (|δ̈| at most
/// [`STEADY_ACCELERATION`]), (δ̇, k ū − J_e δ̈ − η tanh δ) with the smoothed signals and `rig`'s
/// J_e and η: the friction plus viscous torque the record shows, to set against
/// [`Rig::static_friction`].
pub fn friction_points(
    record: &Record,
    rig: &Rig,
    k_ratio: f64,
    half_width: usize,
    v_min: f64,
) -> Vec<(f64, f64)> {
    let sg = SavitzkyGolay::new(half_width);
    rows(record, k_ratio, &sg, v_min)
        .into_iter()
        .filter(|(_, r)| r.x[0].abs() <= STEADY_ACCELERATION)
        .map(|(v, r)| (v, r.target - rig.j_e * r.x[0] - rig.eta * r.x[2]))
        .collect()
}

/// The `q`-quantile of |δ̇| over the rows.
fn rate_quantile(rows: &[(f64, Row)], q: f64) -> f64 {
    let mut v: Vec<f64> = rows.iter().map(|(v, _)| v.abs()).collect();
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * q) as usize)
        .copied()
        .unwrap_or(0.0)
}

/// F_s − F_c and v_s of the Stribeck term from the torque left over by the Coulomb fit:
/// r ≈ ΔF sgn(δ̇) e^{−(δ̇/v_s)²}, ΔF ≥ 0 by least squares at each v_s of the grid.
/// v_s is searched only down to half the slowest row's rate (below it the term is zero at every
/// row and ΔF undetermined), ΔF up to 3 F_c.
fn stribeck_term(rows: &[(f64, Row)], coulomb: &[f64], v_min: f64) -> (f64, f64) {
    let residual: Vec<f64> = rows
        .iter()
        .map(|(_, r)| r.target - (0..4).map(|j| r.x[j] * coulomb[j]).sum::<f64>())
        .collect();
    let mut best = (0.0, 0.03, f64::INFINITY);
    let df_max = 3.0 * coulomb[3].abs();
    for vs in vs_grid().filter(|vs| *vs >= 0.5 * v_min) {
        let (mut xy, mut xx) = (0.0, 0.0);
        for ((v, r), res) in rows.iter().zip(&residual) {
            let x = r.x[3] * (-(v / vs).powi(2)).exp();
            xy += x * res;
            xx += x * x;
        }
        let df = if xx > 0.0 {
            (xy / xx).clamp(0.0, df_max)
        } else {
            0.0
        };
        let rss: f64 = rows
            .iter()
            .zip(&residual)
            .map(|((v, r), res)| (res - df * r.x[3] * (-(v / vs).powi(2)).exp()).powi(2))
            .sum();
        if rss < best.2 {
            best = (df, vs, rss);
        }
    }
    (best.0, best.1)
}

/// The regression estimate of `structure`'s static parameters; `k_ratio` is the transmission
/// ratio k, `half_width` the smoothing half-width m and `v_min` the rate below which a sample
/// counts as at rest.
///
/// Two passes keep the regression well conditioned: (J_e, B, η, F_c) from the fast samples
/// (the top 70 % of |δ̇|, where the Stribeck term has died out and the sign is sure), then the
/// Stribeck term from what that leaves at every moving sample. One regression of all five
/// columns is not: sgn and sgn e^{−(δ̇/v_s)²} are nearly collinear, and stick-slip bursts trade
/// them against B.
pub fn estimate(
    record: &Record,
    structure: Structure,
    k_ratio: f64,
    half_width: usize,
    v_min: f64,
) -> Result<EquationError, IdentifyError> {
    let sg = SavitzkyGolay::new(half_width);
    let rows = rows(record, k_ratio, &sg, v_min);
    if rows.len() < MIN_MOVING {
        return Err(IdentifyError::NoMotion {
            moving: rows.len(),
            samples: record.len(),
            v_min,
        });
    }
    let v_fast = rate_quantile(&rows, 0.3).max(v_min);
    let fast: Vec<(f64, Row)> = rows
        .iter()
        .filter(|(v, _)| v.abs() >= v_fast)
        .copied()
        .collect();
    let theta = solve(&fast).ok_or_else(|| {
        IdentifyError::Singular("the regression of Eq. 5 (equation error)".into())
    })?;
    let (delta_f, vs) = if structure.friction.has_stribeck() {
        stribeck_term(&rows, &theta, v_min)
    } else {
        (0.0, f64::NAN)
    };
    let rss: f64 = rows
        .iter()
        .map(|(v, r)| {
            let mut fit: f64 = (0..4).map(|j| r.x[j] * theta[j]).sum();
            if vs.is_finite() {
                fit += delta_f * r.x[3] * (-(v / vs).powi(2)).exp();
            }
            (r.target - fit).powi(2)
        })
        .sum();
    let rig = Rig {
        j_e: theta[0],
        viscous: theta[1],
        eta: theta[2],
        fc: theta[3],
        fs: theta[3] + delta_f,
        vs,
        sigma0: f64::NAN,
        sigma1: f64::NAN,
        lag: None,
    };
    Ok(EquationError {
        rig,
        moving: rows.len(),
        residual_rms: (rss / rows.len() as f64).sqrt(),
    })
}
