//! Enhanced Karnik-Mendel (Wu & Mendel 2009,
//! [`TypeReducer::EnhancedKarnikMendel`](super::TypeReducer::EnhancedKarnikMendel)): a better
//! initial switch point and sums updated over the rules that change side only.

use super::eiasc::{eiasc_left, eiasc_right};
use super::switch_point::{cap, left_switch, mid_point, right_switch, split_sums};

/// EKM's initial switch point round(M / ratio), as a rule count in [1, M − 1] (or 0/M for
/// degenerate M).
fn ekm_start(m: usize, ratio: f64) -> usize {
    let k = (m as f64 / ratio).round() as usize;
    k.clamp(1.min(m), m.saturating_sub(1).max(1.min(m)))
}

pub(super) fn ekm_left(b: &[f64], lo: &[f64], hi: &[f64], min_l: usize) -> usize {
    let mut k = ekm_start(b.len(), 2.4).max(min_l);
    let (mut num, mut den) = split_sums(b, hi, lo, k);
    if den <= 0.0 {
        // The heuristic start has no weight at all: restart from the KM mid point.
        k = left_switch(b, mid_point(b, lo, hi), min_l);
        (num, den) = split_sums(b, hi, lo, k);
    }
    for _ in 0..cap(b.len()) {
        let k2 = left_switch(b, num / den, min_l);
        if k2 == k {
            return k;
        }
        // Rules k..k2 (or k2..k) change from f̲ to f̄ (or back): exactly the half-open range
        // between the two switch points. Getting this range wrong by one is the classic EKM bug.
        if k2 > k {
            for i in k..k2 {
                let d = hi[i] - lo[i];
                num += b[i] * d;
                den += d;
            }
        } else {
            for i in k2..k {
                let d = hi[i] - lo[i];
                num -= b[i] * d;
                den -= d;
            }
        }
        k = k2;
        if den <= 0.0 {
            // Cancellation in the incremental sums; recompute them.
            (num, den) = split_sums(b, hi, lo, k);
        }
    }
    eiasc_left(b, lo, hi)
}

pub(super) fn ekm_right(b: &[f64], lo: &[f64], hi: &[f64], max_r: usize) -> usize {
    let mut k = ekm_start(b.len(), 1.7).min(max_r);
    let (mut num, mut den) = split_sums(b, lo, hi, k);
    if den <= 0.0 {
        k = right_switch(b, mid_point(b, lo, hi), max_r);
        (num, den) = split_sums(b, lo, hi, k);
    }
    for _ in 0..cap(b.len()) {
        let k2 = right_switch(b, num / den, max_r);
        if k2 == k {
            return k;
        }
        // Rules in the half-open range between the switch points change weighting: moving R
        // up turns f̄ into f̲ for rules k..k2.
        if k2 > k {
            for i in k..k2 {
                let d = hi[i] - lo[i];
                num -= b[i] * d;
                den -= d;
            }
        } else {
            for i in k2..k {
                let d = hi[i] - lo[i];
                num += b[i] * d;
                den += d;
            }
        }
        k = k2;
        if den <= 0.0 {
            (num, den) = split_sums(b, lo, hi, k);
        }
    }
    eiasc_right(b, lo, hi)
}
