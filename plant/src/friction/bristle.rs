//! The bristle models' exact state update (LuGre, Dahl): ż = v − a z solved over a step at
//! constant v, with φ(x) = (1 − e^{−x})/x.

/// Exact solution of ż = v − a z over `dt` at constant `v` and `a ≥ 0`:
/// z(dt) = z + (v − a z)·dt·φ(a dt), φ(x) = (1 − e^{−x})/x, φ(0) = 1.
#[inline]
pub(crate) fn bristle_advance(z: f64, v: f64, a: f64, dt: f64) -> f64 {
    z + (v - a * z) * dt * phi1(a * dt)
}

/// φ(x) = (1 − e^{−x})/x for x ≥ 0, φ(0) = 1.
///
/// Below x = 0.2 (the usual case: Section 5 at 1e-4 s has x ≈ 0.01) a Taylor polynomial
/// Σ (−x)^n/(n+1)!, n ≤ 10, is used: truncation error < 4e-17 relative, and about twice as fast as
/// `exp_m1` plus a division on the step's critical path.
#[inline]
pub(crate) fn phi1(x: f64) -> f64 {
    if x < 0.2 {
        // Coefficients (−1)^n/(n+1)!, highest first.
        const C: [f64; 11] = [
            1.0 / 39_916_800.0,
            -1.0 / 3_628_800.0,
            1.0 / 362_880.0,
            -1.0 / 40_320.0,
            1.0 / 5040.0,
            -1.0 / 720.0,
            1.0 / 120.0,
            -1.0 / 24.0,
            1.0 / 6.0,
            -0.5,
            1.0,
        ];
        let mut acc = C[0];
        for &c in &C[1..] {
            acc = acc * x + c;
        }
        acc
    } else {
        -(-x).exp_m1() / x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi1_is_accurate_on_both_branches() {
        for i in 0..=4000 {
            let x = f64::from(i) * 1e-4;
            let exact = if x == 0.0 { 1.0 } else { -(-x).exp_m1() / x };
            assert!((phi1(x) - exact).abs() <= 4e-16 * exact, "x = {x}");
        }
        assert_eq!(phi1(1e300), 1e-300);
    }
}
