//! Karnik-Mendel iterations ([`TypeReducer::KarnikMendel`](super::TypeReducer::KarnikMendel)):
//! start from a switch point (the previous reduction's, or the one the mid firing (f̲ + f̄)/2
//! implies), move it to where the current y falls among the sorted consequents, repeat until
//! it stays. KM reaches the same fixed point from any start (ties aside). A controller's firing
//! changes little per period, so the previous switch point is usually already the answer: the
//! workspace then takes it without iterating, where its certificate holds.
//!
//! Each iteration evaluates Eq. 14 at one switch point; with the prefix and suffix sums of
//! `SwitchSums` (one O(M) pass per reduction) that costs two additions and a division instead
//! of a pass over the rules.

use super::eiasc::{eiasc_left, eiasc_right};
use super::switch_point::{SwitchSums, cap, left_switch, right_switch};

/// Every start in `min_l..=M` keeps the denominators positive (the first firing rule takes f̄).
pub(super) fn km_left(
    b: &[f64],
    lo: &[f64],
    hi: &[f64],
    s: &SwitchSums,
    min_l: usize,
    start: Option<usize>,
) -> usize {
    let mut k = match start {
        Some(k) => k.clamp(min_l, b.len()),
        None => left_switch(b, s.mid(), min_l),
    };
    for _ in 0..cap(b.len()) {
        let k2 = left_switch(b, s.left(k), min_l);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_left(b, lo, hi)
}

/// Every start in `0..=max_r` keeps the denominators positive (the last firing rule takes f̄).
pub(super) fn km_right(
    b: &[f64],
    lo: &[f64],
    hi: &[f64],
    s: &SwitchSums,
    max_r: usize,
    start: Option<usize>,
) -> usize {
    let mut k = match start {
        Some(k) => k.min(max_r),
        None => right_switch(b, s.mid(), max_r),
    };
    for _ in 0..cap(b.len()) {
        let k2 = right_switch(b, s.right(k), max_r);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_right(b, lo, hi)
}
