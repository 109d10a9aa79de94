//! Design checks of Section 4 for the observer-based controllers, run when a configuration is
//! loaded: the closed-loop and observer matrices are Hurwitz, P1 solves the Lyapunov equation
//! (Eq. 23), H(s)L(s) is strictly positive real (Eqs. 30-31) and P2 satisfies Eq. 33.
//!
//! Model (Eq. 19, with the printed transpose of A read as a typo, see paper-notes):
//! A = [[0, 1], [0, 0]], B = [0, 1]ᵀ, C = [1, 0]ᵀ; Kc = [k_c1, k_c2] acts on [ê1, ê2]
//! (position, velocity), Ko = [k_o1, k_o2].
//!
//! P2, B_c and L(s) never enter the control law; they are existence conditions of the proof
//! (Kalman-Yakubovich lemma). We check them and report the numbers:
//! - B_c is the input vector that makes C^T(sI − A_o)^{-1} B_c = H(s)L(s), A_o = A − Ko Cᵀ;
//!   for L(s) = s + b1 that is B_c = [1, b1]ᵀ.
//! - P2 B_c = C fixes P2 up to one parameter t = p22 > 0: P2(t) = [[1 + b1² t, −b1 t],
//!   [−b1 t, t]], and Q2(t) = −(A_oᵀP2 + P2 A_o) is affine in t. The paper's Section 6 Q2 and P2
//!   are exactly P2(0.001), Q2(0.001); its Section 5 Q2 is Q2(1e-4) rounded (q12 = −0.0249
//!   printed −0.02) and its P2 = [[1.0009, −3e-4], …] is printed 1.009. We therefore solve Eq. 33
//!   in this family with the t that matches the configured Q2's (2,2) entry, q22 = 2 b1 t (the
//!   one entry that does not involve Ko), report that exact pair, and also report the Lyapunov
//!   P2 of the configured Q2 with its residual ‖P2 B_c − C‖ (9e-4 for the printed Section 5 Q2:
//!   a warning, not a rejection).

use nalgebra::{Complex, Matrix2, Vector2};
use sbw_config::FieldError;

/// One closed-loop or observer pole pair.
pub type Poles = [Complex<f64>; 2];

/// A configuration that fails a design condition. Each case names the configuration field
/// (`kc`, `ko`, `q1`, `q2`, `l_b1`) whose choice makes the condition fail.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A matrix that must be Hurwitz is not.
    #[error("{what} is not Hurwitz: eigenvalues {poles} (with {gains})")]
    NotHurwitz {
        /// The gains it is built from (`kc` or `ko`).
        field: &'static str,
        /// "A − B Kcᵀ" or "A − Ko Cᵀ".
        what: &'static str,
        /// Its eigenvalues, formatted.
        poles: String,
        /// The gains that produced them, formatted.
        gains: String,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what} = {matrix} is not symmetric positive definite")]
    NotPositiveDefinite {
        /// The weight it is given or solved from (`q1` or `q2`).
        field: &'static str,
        /// Which matrix (Q1, Q2, P1, P2).
        what: &'static str,
        /// Its entries, formatted.
        matrix: String,
    },
    /// H(s)L(s) is not strictly positive real.
    #[error("H(s)L(s) = {transfer} is not strictly positive real: {reason}")]
    NotSpr {
        /// The field to change (`l_b1`, the zero of L(s) = s + b1).
        field: &'static str,
        /// The transfer function, formatted.
        transfer: String,
        /// Why.
        reason: String,
    },
    /// A parameter is out of range (its path relative to the controller's section).
    #[error(transparent)]
    Field(#[from] FieldError),
}

impl From<DesignError> for FieldError {
    /// The failed condition as a complaint about the field it names.
    fn from(e: DesignError) -> Self {
        match e {
            DesignError::Field(f) => f,
            DesignError::NotHurwitz { field, .. }
            | DesignError::NotPositiveDefinite { field, .. }
            | DesignError::NotSpr { field, .. } => {
                FieldError::without_value(field, format!("design check: {e}"))
            }
        }
    }
}

/// Everything the design checks computed, for reports and telemetry headers.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignReport {
    /// Eigenvalues of A − B Kcᵀ.
    pub controller_poles: Poles,
    /// Eigenvalues of A − Ko Cᵀ.
    pub observer_poles: Poles,
    /// P1 of Eq. 23.
    pub p1: Matrix2<f64>,
    /// Koᵀ P1, the gain of the robust term (Eq. 35): τ_r ∋ (Koᵀ P1) ê.
    pub ko_p1: Vector2<f64>,
    /// B_c with C^T(sI − A_o)^{-1} B_c = H(s)L(s).
    pub b_c: Vector2<f64>,
    /// min over ω of Re H(jω)L(jω)·|den(jω)|² (the numerator of the real part); > 0 for SPR.
    pub spr_margin: f64,
    /// P2 solving the Lyapunov equation of Eq. 33 with the configured Q2.
    pub p2_lyapunov: Matrix2<f64>,
    /// ‖P2 B_c − C‖ for [`Self::p2_lyapunov`] (0 when the configured Q2 is KYP-consistent).
    pub kyp_residual: f64,
    /// The pair (P2, Q2) that satisfies both lines of Eq. 33 exactly, with the configured q22.
    pub p2_kyp: Matrix2<f64>,
    /// Its Q2.
    pub q2_kyp: Matrix2<f64>,
    /// Conditions that hold but deserve attention, with the numbers.
    pub warnings: Vec<DesignWarning>,
}

/// What a [`DesignWarning`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DesignWarningKind {
    /// No Kalman-Yakubovich pair (P2, Q2) of Eq. 33 for the configured Q2.
    NoKypPair,
    /// The configured Q2 gives a P2 that misses P2 B_c = C.
    KypResidual,
    /// The poles of A − B Kcᵀ lie decades apart.
    Stiff,
    /// Ts·|λ|max is too large for the sampled loop to follow the continuous design.
    CoarsePeriod,
}

impl DesignWarningKind {
    /// Whether the gains alone raise it, whatever the period: the paper's own gains raise the
    /// first three (they are kept as printed), a coarse period never.
    pub fn follows_from_gains(self) -> bool {
        self != Self::CoarsePeriod
    }
}

/// A condition of the design that holds but deserves attention: the numbers and what to do.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignWarning {
    /// What it is about.
    pub kind: DesignWarningKind,
    /// The finding, with the numbers and the remedy.
    pub message: String,
}

impl std::fmt::Display for DesignWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

fn warn(warnings: &mut Vec<DesignWarning>, kind: DesignWarningKind, message: String) {
    warnings.push(DesignWarning { kind, message });
}

/// Inputs of the design checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignInputs {
    /// Kc = [position gain, velocity gain].
    pub kc: [f64; 2],
    /// Ko.
    pub ko: [f64; 2],
    /// Q1 of Eq. 23 (row major).
    pub q1: [[f64; 2]; 2],
    /// Q2 of Eq. 33 (row major).
    pub q2: [[f64; 2]; 2],
    /// b1 of L(s) = s + b1.
    pub l_b1: f64,
    /// Control period Ts (s), for the stiffness warning.
    pub ts: f64,
}

fn a_matrix() -> Matrix2<f64> {
    Matrix2::new(0.0, 1.0, 0.0, 0.0)
}

/// A − B Kcᵀ = [[0, 1], [−k_c1, −k_c2]].
pub fn controller_matrix(kc: [f64; 2]) -> Matrix2<f64> {
    Matrix2::new(0.0, 1.0, -kc[0], -kc[1])
}

/// A − Ko Cᵀ = [[−k_o1, 1], [−k_o2, 0]].
pub fn observer_matrix(ko: [f64; 2]) -> Matrix2<f64> {
    a_matrix() - Matrix2::new(ko[0], 0.0, ko[1], 0.0)
}

/// Eigenvalues of a real 2×2 matrix (closed form).
pub fn eigenvalues(m: &Matrix2<f64>) -> Poles {
    let tr = m.trace();
    let det = m.determinant();
    let disc = 0.25 * tr * tr - det;
    if disc >= 0.0 {
        let s = disc.sqrt();
        // Avoid cancellation for the small root.
        let big = 0.5 * tr + if tr >= 0.0 { s } else { -s };
        let small = if big != 0.0 { det / big } else { 0.5 * tr - s };
        [Complex::new(big, 0.0), Complex::new(small, 0.0)]
    } else {
        let s = (-disc).sqrt();
        [Complex::new(0.5 * tr, s), Complex::new(0.5 * tr, -s)]
    }
}

/// Hurwitz: both eigenvalues in the open left half plane (trace < 0 and det > 0 for 2×2).
pub fn is_hurwitz(m: &Matrix2<f64>) -> bool {
    m.trace() < 0.0 && m.determinant() > 0.0
}

fn fmt_poles(p: &Poles) -> String {
    let one = |c: &Complex<f64>| {
        if c.im == 0.0 {
            format!("{:.6}", c.re)
        } else {
            format!("{:.6}{:+.6}j", c.re, c.im)
        }
    };
    format!("[{}, {}]", one(&p[0]), one(&p[1]))
}

/// Formats a 2×2 matrix as `[[a, b], [c, d]]`.
pub fn fmt_matrix(m: &Matrix2<f64>) -> String {
    format!(
        "[[{:.6e}, {:.6e}], [{:.6e}, {:.6e}]]",
        m[(0, 0)],
        m[(0, 1)],
        m[(1, 0)],
        m[(1, 1)]
    )
}

fn is_spd(m: &Matrix2<f64>) -> bool {
    let sym = (m[(0, 1)] - m[(1, 0)]).abs() <= 1e-12 * (m.abs().max() + f64::MIN_POSITIVE);
    sym && m[(0, 0)] > 0.0 && m.determinant() > 0.0 && m.iter().all(|v| v.is_finite())
}

/// Solves AᵀP + PA = −Q for symmetric P (a 2×2 continuous Lyapunov equation) through its
/// 3×3 linear system in (p11, p12, p22). `None` if singular (A has eigenvalues λi + λj = 0).
pub fn solve_lyapunov(a: &Matrix2<f64>, q: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let (a11, a12, a21, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    // (AᵀP + PA)_11 = 2 a11 p11 + 2 a21 p12
    // (AᵀP + PA)_12 = a12 p11 + (a11 + a22) p12 + a21 p22
    // (AᵀP + PA)_22 = 2 a12 p12 + 2 a22 p22
    let m = nalgebra::Matrix3::new(
        2.0 * a11,
        2.0 * a21,
        0.0,
        a12,
        a11 + a22,
        a21,
        0.0,
        2.0 * a12,
        2.0 * a22,
    );
    let rhs = nalgebra::Vector3::new(-q[(0, 0)], -0.5 * (q[(0, 1)] + q[(1, 0)]), -q[(1, 1)]);
    let p = m.lu().solve(&rhs)?;
    Some(Matrix2::new(p[0], p[1], p[1], p[2]))
}

/// min over ω ≥ 0 of the numerator of Re[H(jω)L(jω)] for H(s) = 1/(s² + k_o1 s + k_o2) and
/// L(s) = s + b1: Re = [b1 k_o2 + (k_o1 − b1) ω²] / |den|², so the minimum over w = ω² ≥ 0 of
/// an affine function; returns (value at ω = 0, high-frequency coefficient k_o1 − b1).
fn spr_numerator(ko: [f64; 2], b1: f64) -> (f64, f64) {
    (b1 * ko[1], ko[0] - b1)
}

/// P2(t) of the Kalman-Yakubovich family (P2 B_c = C with B_c = [1, b1]).
fn p2_family(b1: f64, t: f64) -> Matrix2<f64> {
    Matrix2::new(1.0 + b1 * b1 * t, -b1 * t, -b1 * t, t)
}

/// Runs every check. Rejections are errors; soft findings go to [`DesignReport::warnings`].
pub fn check(inputs: &DesignInputs) -> Result<DesignReport, DesignError> {
    check_finite(inputs)?;
    let DesignInputs {
        kc,
        ko,
        q1,
        q2,
        l_b1,
        ts,
    } = *inputs;
    let ac = controller_matrix(kc);
    let ao = observer_matrix(ko);
    let controller_poles = eigenvalues(&ac);
    let observer_poles = eigenvalues(&ao);
    hurwitz(
        &ac,
        "kc",
        "A − B Kcᵀ",
        &controller_poles,
        format!("Kc = {kc:?}"),
    )?;
    hurwitz(
        &ao,
        "ko",
        "A − Ko Cᵀ",
        &observer_poles,
        format!("Ko = {ko:?}"),
    )?;
    let q1m = Matrix2::new(q1[0][0], q1[0][1], q1[1][0], q1[1][1]);
    let q2m = Matrix2::new(q2[0][0], q2[0][1], q2[1][0], q2[1][1]);
    for (field, what, m) in [("q1", "Q1", &q1m), ("q2", "Q2", &q2m)] {
        positive_definite(m, field, what)?;
    }
    // Hurwitz A means the Lyapunov operator is invertible.
    let p1 = lyapunov_spd(&ac, &q1m, "q1", "P1")?;
    let ko_v = Vector2::new(ko[0], ko[1]);
    let ko_p1 = p1.transpose() * ko_v;
    let spr_margin = strictly_positive_real(ko, l_b1)?;
    let b_c = Vector2::new(1.0, l_b1);
    let c = Vector2::new(1.0, 0.0);
    let p2_lyapunov = lyapunov_spd(&ao, &q2m, "q2", "P2")?;
    let kyp_residual = (p2_lyapunov * b_c - c).norm();
    let (p2_kyp, q2_kyp) = kyp_pair(&ao, &q2m, l_b1);
    let mut warnings = Vec::new();
    kyp_warnings(
        &mut warnings,
        &q2m,
        l_b1,
        kyp_residual,
        &p2_lyapunov,
        &p2_kyp,
        &q2_kyp,
    );
    stiffness_warnings(&mut warnings, &controller_poles, &observer_poles, ts);
    Ok(DesignReport {
        controller_poles,
        observer_poles,
        p1,
        ko_p1,
        b_c,
        spr_margin,
        p2_lyapunov,
        kyp_residual,
        p2_kyp,
        q2_kyp,
        warnings,
    })
}

/// Every gain and weight is a finite number.
fn check_finite(inputs: &DesignInputs) -> Result<(), DesignError> {
    let DesignInputs {
        kc,
        ko,
        q1,
        q2,
        l_b1,
        ..
    } = *inputs;
    for (field, v) in [
        ("kc[0]", kc[0]),
        ("kc[1]", kc[1]),
        ("ko[0]", ko[0]),
        ("ko[1]", ko[1]),
        ("l_b1", l_b1),
        ("q1[0][0]", q1[0][0]),
        ("q1[0][1]", q1[0][1]),
        ("q1[1][0]", q1[1][0]),
        ("q1[1][1]", q1[1][1]),
        ("q2[0][0]", q2[0][0]),
        ("q2[0][1]", q2[0][1]),
        ("q2[1][0]", q2[1][0]),
        ("q2[1][1]", q2[1][1]),
    ] {
        sbw_config::finite(field, v)?;
    }
    Ok(())
}

/// `m` (built from the gains `field`) is Hurwitz.
fn hurwitz(
    m: &Matrix2<f64>,
    field: &'static str,
    what: &'static str,
    poles: &Poles,
    gains: String,
) -> Result<(), DesignError> {
    if is_hurwitz(m) {
        Ok(())
    } else {
        Err(DesignError::NotHurwitz {
            field,
            what,
            poles: fmt_poles(poles),
            gains,
        })
    }
}

/// `m` (the weight `field`, or solved from it) is symmetric positive definite.
fn positive_definite(
    m: &Matrix2<f64>,
    field: &'static str,
    what: &'static str,
) -> Result<(), DesignError> {
    if is_spd(m) {
        Ok(())
    } else {
        Err(DesignError::NotPositiveDefinite {
            field,
            what,
            matrix: fmt_matrix(m),
        })
    }
}

/// The solution P of AᵀP + PA = −Q (Eqs. 23, 33), which must be symmetric positive definite.
fn lyapunov_spd(
    a: &Matrix2<f64>,
    q: &Matrix2<f64>,
    field: &'static str,
    what: &'static str,
) -> Result<Matrix2<f64>, DesignError> {
    let p = solve_lyapunov(a, q).ok_or_else(|| DesignError::NotPositiveDefinite {
        field,
        what,
        matrix: "singular Lyapunov equation".into(),
    })?;
    positive_definite(&p, field, what)?;
    Ok(p)
}

/// SPR of H(s)L(s) = (s + b1)/(s² + k_o1 s + k_o2) (relative degree 1, Eqs. 30-31): the
/// denominator is Hurwitz (checked before), the numerator too (b1 > 0), Re > 0 for all ω and
/// lim ω² Re > 0. Returns the margin of [`DesignReport::spr_margin`].
fn strictly_positive_real(ko: [f64; 2], l_b1: f64) -> Result<f64, DesignError> {
    let transfer = format!("(s + {l_b1})/(s² + {} s + {})", ko[0], ko[1]);
    if l_b1 <= 0.0 {
        return Err(DesignError::NotSpr {
            field: "l_b1",
            transfer,
            reason: format!("L(s) = s + {l_b1} has a zero in the closed right half plane"),
        });
    }
    let (re0, re_inf) = spr_numerator(ko, l_b1);
    if re0 <= 0.0 || re_inf <= 0.0 {
        return Err(DesignError::NotSpr {
            field: "l_b1",
            transfer,
            reason: format!(
                "Re[H(jω)L(jω)]·|den|² = {re0} + {re_inf} ω² must be > 0 for all ω (needs k_o1 > b1)"
            ),
        });
    }
    Ok(re0.min(re_inf))
}

/// The pair (P2, Q2) of the family P2 B_c = C that satisfies both lines of Eq. 33, with the
/// configured q22.
fn kyp_pair(ao: &Matrix2<f64>, q2: &Matrix2<f64>, l_b1: f64) -> (Matrix2<f64>, Matrix2<f64>) {
    // In the family P2(t), q22 = −2 p12 = 2 b1 t does not involve Ko: match it to the
    // configured Q2 (this recovers the paper's t = 1e-4 and 1e-3 exactly).
    let t = q2[(1, 1)] / (2.0 * l_b1);
    let p = p2_family(l_b1, t);
    (p, -(ao.transpose() * p + p * ao))
}

/// Warnings about Eq. 33: no exact Kalman-Yakubovich pair for the configured Q2, or a Lyapunov
/// P2 that misses P2 B_c = C.
fn kyp_warnings(
    warnings: &mut Vec<DesignWarning>,
    q2m: &Matrix2<f64>,
    l_b1: f64,
    kyp_residual: f64,
    p2_lyapunov: &Matrix2<f64>,
    p2_kyp: &Matrix2<f64>,
    q2_kyp: &Matrix2<f64>,
) {
    let t_fit = q2m[(1, 1)] / (2.0 * l_b1);
    if !(t_fit > 0.0 && is_spd(q2_kyp)) {
        warn(
            warnings,
            DesignWarningKind::NoKypPair,
            format!(
                "no Kalman-Yakubovich pair for the configured Q2 = {}: the member of the \
                 family P2 B_c = C (t = {t_fit:.3e}) gives Q2 = {} which is not positive \
                 definite, so Eq. 33's stability argument does not cover this design; lower \
                 q22 (t = q22 / 2b1) until that Q2 is positive definite",
                fmt_matrix(q2m),
                fmt_matrix(q2_kyp)
            ),
        );
    }
    if kyp_residual > 1e-6 {
        warn(
            warnings,
            DesignWarningKind::KypResidual,
            format!(
                "configured Q2 = {} gives P2 = {} with ‖P2 B_c − C‖ = {kyp_residual:.3e} (Eq. 33 \
                 asks 0); the exact pair with the same q22 is P2 = {}, Q2 = {}: configure that \
                 Q2 for a design Eq. 33 holds for exactly",
                fmt_matrix(q2m),
                fmt_matrix(p2_lyapunov),
                fmt_matrix(p2_kyp),
                fmt_matrix(q2_kyp)
            ),
        );
    }
}

/// Warnings about the poles: a stiff closed loop, and a period too coarse for them.
fn stiffness_warnings(
    warnings: &mut Vec<DesignWarning>,
    controller: &Poles,
    observer: &Poles,
    ts: f64,
) {
    let fastest = controller
        .iter()
        .chain(observer)
        .map(|p| p.norm())
        .fold(0.0, f64::max);
    let slowest = controller
        .iter()
        .map(|p| p.re.abs())
        .fold(f64::INFINITY, f64::min);
    if fastest / slowest > 1e4 {
        warn(
            warnings,
            DesignWarningKind::Stiff,
            format!(
                "A − B Kcᵀ is badly conditioned: poles {} (ratio {:.1e}); the loop is stiff: the \
                 slow pole alone takes 1/|λ|min = {:.3} s to decay, the fast one needs a short \
                 Ts; a larger position gain k_c1 or a smaller velocity gain k_c2 brings them \
                 together",
                fmt_poles(controller),
                fastest / slowest,
                1.0 / slowest
            ),
        );
    }
    if ts.is_finite() && ts > 0.0 && ts * fastest > 0.5 {
        warn(
            warnings,
            DesignWarningKind::CoarsePeriod,
            format!(
                "Ts·|λ|max = {:.3} (Ts = {ts} s, |λ|max = {fastest:.1} 1/s): a sampled loop this \
                 coarse departs from the continuous design and diverges beyond about 2; shorten \
                 Ts to at most {:.1e} s or slow the fastest pole",
                ts * fastest,
                0.5 / fastest
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn section5() -> DesignInputs {
        DesignInputs {
            kc: [100.0, 3200.0],
            ko: [80.0, 10000.0],
            q1: [[0.01, -0.002], [-0.002, 1.0]],
            q2: [[154.0, -0.02], [-0.02, 0.0006]],
            l_b1: 3.0,
            ts: 1e-4,
        }
    }

    #[test]
    fn section5_reproduces_printed_p1_and_gain() {
        let r = check(&section5()).expect("passes");
        // Printed P1 = [[0.1776, 0.00005], [0.00005, 0.00016]]; paper-notes: 0.177627, 1.5627e-4.
        assert!(
            (r.p1[(0, 0)] - 0.177627).abs() < 5e-6,
            "{}",
            fmt_matrix(&r.p1)
        );
        assert!((r.p1[(0, 1)] - 5e-5).abs() < 1e-9);
        assert!((r.p1[(1, 1)] - 1.5627e-4).abs() < 5e-9);
        assert!((r.ko_p1[0] - 14.71).abs() < 0.01 && (r.ko_p1[1] - 1.567).abs() < 0.001);
        // Poles −0.031 and −3200 (paper-notes), observer −40 ± 91.65j.
        let re: Vec<f64> = r.controller_poles.iter().map(|p| p.re).collect();
        assert!(re.iter().any(|&p| (p + 0.03125).abs() < 1e-4));
        assert!(re.iter().any(|&p| (p + 3200.0).abs() < 0.1));
        assert!((r.observer_poles[0].re + 40.0).abs() < 1e-9);
        assert!((r.observer_poles[0].im.abs() - 91.6515).abs() < 1e-3);
        // P2 of the exact KYP pair is [[1.0009, −3e-4], [−3e-4, 1e-4]] (printed 1.009).
        assert!(
            (r.p2_kyp[(0, 0)] - 1.0009).abs() < 1e-4,
            "{}",
            fmt_matrix(&r.p2_kyp)
        );
        assert!((r.p2_kyp[(1, 1)] - 1e-4).abs() < 1e-6);
        assert!((r.q2_kyp[(0, 0)] - 154.144).abs() < 0.1);
        assert!((r.q2_kyp[(0, 1)] + 0.0249).abs() < 1e-3);
        // The printed (rounded) Q2 is not KYP-consistent: warned, not rejected.
        assert!(r.kyp_residual > 1e-4);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.message.contains("‖P2 B_c − C‖"))
        );
        assert!(
            r.warnings
                .iter()
                .any(|w| w.kind == DesignWarningKind::Stiff)
        );
        assert_eq!((r.b_c[0], r.b_c[1]), (1.0, 3.0));
    }

    #[test]
    fn section6_pair_is_exact() {
        let r = check(&DesignInputs {
            kc: [40.0, 130.0],
            ko: [8.0, 1000.0],
            q1: [[0.01, -0.005], [-0.005, 0.25]],
            q2: [[10.144, -0.033], [-0.033, 0.006]],
            l_b1: 3.0,
            ts: 1e-3,
        })
        .expect("passes");
        // Printed P2 = [[1.009, −0.003], [−0.003, 0.001]] solves Eq. 33 exactly.
        assert!(
            (r.p2_lyapunov[(0, 0)] - 1.009).abs() < 1e-9,
            "{}",
            fmt_matrix(&r.p2_lyapunov)
        );
        assert!((r.p2_lyapunov[(0, 1)] + 0.003).abs() < 1e-9);
        assert!((r.p2_lyapunov[(1, 1)] - 0.001).abs() < 1e-9);
        assert!(r.kyp_residual < 1e-9);
        // Printed P1 = [[0.0597, 0.0001], [0.0001, 0.001]].
        assert!(
            (r.p1[(0, 0)] - 0.0597).abs() < 1e-3,
            "{}",
            fmt_matrix(&r.p1)
        );
        assert!((r.p1[(1, 1)] - 0.001).abs() < 1e-4);
    }

    #[test]
    fn rejections_name_the_numbers() {
        let mut d = section5();
        d.kc = [-1.0, 3200.0];
        let msg = check(&d).unwrap_err().to_string();
        assert!(msg.contains("A − B Kcᵀ") && msg.contains("-1"), "{msg}");
        let mut d = section5();
        d.ko = [80.0, -5.0];
        assert!(matches!(
            check(&d),
            Err(DesignError::NotHurwitz {
                what: "A − Ko Cᵀ",
                ..
            })
        ));
        let mut d = section5();
        d.ko = [2.0, 10000.0]; // k_o1 < b1: Re H L < 0 at high frequency
        let msg = check(&d).unwrap_err().to_string();
        assert!(msg.contains("not strictly positive real"), "{msg}");
        let mut d = section5();
        d.q1 = [[1.0, 2.0], [2.0, 1.0]];
        assert!(matches!(
            check(&d),
            Err(DesignError::NotPositiveDefinite { what: "Q1", .. })
        ));
        let mut d = section5();
        d.kc[1] = f64::NAN;
        assert!(check(&d).unwrap_err().to_string().contains("kc[1]"));
        let mut d = section5();
        d.ts = 1e-3;
        let r = check(&d).expect("only a warning");
        assert!(
            r.warnings
                .iter()
                .any(|w| w.kind == DesignWarningKind::CoarsePeriod
                    && w.message.contains("Ts·|λ|max = 3.2")
                    && w.message.contains("at most 1.6e-4 s")),
            "{:?}",
            r.warnings
        );
    }

    proptest! {
        #[test]
        fn lyapunov_solution_satisfies_equation(k1 in 0.1..1e4f64, k2 in 0.1..1e4f64,
                                                a in 0.01..10.0f64, b in -0.5..0.5f64, c in 0.01..10.0f64) {
            let am = controller_matrix([k1, k2]);
            let q = Matrix2::new(a, b * (a * c).sqrt(), b * (a * c).sqrt(), c);
            let p = solve_lyapunov(&am, &q).expect("Hurwitz");
            let res = am.transpose() * p + p * am + q;
            prop_assert!(res.norm() <= 1e-8 * (1.0 + q.norm() + p.norm() * am.norm()));
            prop_assert!(is_spd(&p));
        }

        #[test]
        fn spr_check_agrees_with_frequency_sweep(k1 in 0.5..200.0f64, k2 in 0.5..2e4f64, b1 in 0.1..50.0f64) {
            let (re0, re_inf) = spr_numerator([k1, k2], b1);
            let ok = re0 > 0.0 && re_inf > 0.0;
            // Sweep Re[(jω + b1) / ((jω)² + k1 jω + k2)].
            let mut all_pos = true;
            for i in 0..400 {
                let w = 10f64.powf(-3.0 + 9.0 * i as f64 / 399.0);
                let num = Complex::new(b1, w);
                let den = Complex::new(k2 - w * w, k1 * w);
                if (num / den).re <= 0.0 { all_pos = false; }
            }
            // A sweep can miss nothing here: Re is affine in ω² with the sign of its slope.
            prop_assert!(ok == all_pos || (re_inf.abs() < 1e-9));
        }
    }
}
