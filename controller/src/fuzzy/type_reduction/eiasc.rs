//! Enhanced iterative algorithm with stop condition (Wu & Nie 2011,
//! [`TypeReducer::Eiasc`](super::TypeReducer::Eiasc)): one sweep from the all-lower weighting,
//! stopping as soon as the next rule would not improve y. Also the fallback of the iterative
//! reducers when rounding makes them cycle.

/// EIASC for y_l: start with every rule at f̲ and hand f̄ to rules in ascending order while
/// that lowers y; stop at the first L with y(L) ≤ b_{L} (the next rule could only raise y).
pub(super) fn eiasc_left(b: &[f64], lo: &[f64], hi: &[f64]) -> usize {
    let m = b.len();
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..m {
        num += b[i] * lo[i];
        den += lo[i];
    }
    let mut k = 0;
    while k < m {
        let d = hi[k] - lo[k];
        num += b[k] * d;
        den += d;
        k += 1;
        // den == 0: no weight yet, y undefined; keep adding rules.
        if k < m && den > 0.0 && num / den <= b[k] {
            break;
        }
    }
    k
}

/// EIASC for y_r: start with every rule at f̲ and hand f̄ to rules in descending order while
/// that raises y; stop at the first R with y(R) ≥ b_{R−1}.
pub(super) fn eiasc_right(b: &[f64], lo: &[f64], hi: &[f64]) -> usize {
    let m = b.len();
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..m {
        num += b[i] * lo[i];
        den += lo[i];
    }
    let mut k = m;
    while k > 0 {
        k -= 1;
        let d = hi[k] - lo[k];
        num += b[k] * d;
        den += d;
        if k > 0 && den > 0.0 && num / den >= b[k - 1] {
            break;
        }
    }
    k
}
