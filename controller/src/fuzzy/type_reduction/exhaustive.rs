//! Exact search over every switch point ([`TypeReducer::Exhaustive`](super::TypeReducer::Exhaustive)):
//! Eq. 14 at each of the M + 1 switch points from the prefix and suffix sums, the smallest (y_l)
//! or largest (y_r) kept. The evaluations are independent, so they overlap in the pipeline
//! where an iteration waits for its previous division; for the few rules of a steering
//! controller this is the fastest exact reducer.

use super::switch_point::SwitchSums;

/// The switch point of y_l: the smallest y over k = `min_l`..=M (ties: the larger k, as KM's
/// "b_i ≤ y takes f̄").
pub(super) fn search_left(s: &SwitchSums, m: usize, min_l: usize) -> usize {
    let mut best = (min_l, s.left(min_l));
    for k in min_l + 1..=m {
        let y = s.left(k);
        if y <= best.1 {
            best = (k, y);
        }
    }
    best.0
}

/// The switch point of y_r: the largest y over k = 0..=`max_r` (ties: the smaller k, as KM's
/// "b_i < y takes f̲").
pub(super) fn search_right(s: &SwitchSums, max_r: usize) -> usize {
    let mut best = (0, s.right(0));
    for k in 1..=max_r {
        let y = s.right(k);
        if y > best.1 {
            best = (k, y);
        }
    }
    best.0
}
