//! What the Karnik-Mendel iterations (KM and EKM) share: the sums of Eq. 14 at a switch point,
//! KM's start from the mid firing, the switch point a current estimate of y implies, and the
//! iteration cap. Switch points follow the type-reduction module's convention: the first `k`
//! rules (ascending consequents) take one firing bound, the others the other.

/// Σ over the weighting "first `k` rules use `first`, the rest `rest`".
#[inline]
pub(super) fn split_sums(b: &[f64], first: &[f64], rest: &[f64], k: usize) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    // Two branch-free loops (same summation order as one loop with a branch).
    for i in 0..k {
        num += b[i] * first[i];
        den += first[i];
    }
    for i in k..b.len() {
        num += b[i] * rest[i];
        den += rest[i];
    }
    (num, den)
}

/// y from the mid firing (f̲ + f̄)/2; its denominator is positive when Σ f̄ > 0.
#[inline]
pub(super) fn mid_point(b: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..b.len() {
        let w = 0.5 * (lo[i] + hi[i]);
        num += b[i] * w;
        den += w;
    }
    num / den
}

/// Switch point for y_l given a current estimate y: every rule with b_i ≤ y takes f̄.
///
/// Counting ties as "upper" guarantees a positive denominator: y is a weighted average with
/// positive weights only on rules with f̄ > 0, so some such rule has b_i ≤ y.
#[inline]
pub(super) fn left_switch(b: &[f64], y: f64, min_l: usize) -> usize {
    b.partition_point(|&v| v <= y).max(min_l)
}

/// Switch point for y_r: every rule with b_i < y takes f̲ (ties take f̄, same argument).
#[inline]
pub(super) fn right_switch(b: &[f64], y: f64, max_r: usize) -> usize {
    b.partition_point(|&v| v < y).min(max_r)
}

/// Iteration cap: KM converges in at most M iterations; the cap only guards rounding cycles.
pub(super) fn cap(m: usize) -> usize {
    m + 2
}
