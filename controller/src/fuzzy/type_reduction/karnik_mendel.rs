//! Karnik-Mendel iterations ([`TypeReducer::KarnikMendel`](super::TypeReducer::KarnikMendel)):
//! start from the mid firing (f̲ + f̄)/2, move the switch point to where the current y falls
//! among the sorted consequents, repeat until it stays.
//!
//! Each iteration evaluates Eq. 14 at one switch point; with the prefix and suffix sums of
//! `SwitchSums` (one O(M) pass per reduction) that costs two additions and a division instead
//! of a pass over the rules.

use super::eiasc::{eiasc_left, eiasc_right};
use super::switch_point::{SwitchSums, cap, left_switch, right_switch};

pub(super) fn km_left(b: &[f64], lo: &[f64], hi: &[f64], s: &SwitchSums, min_l: usize) -> usize {
    let mut k = left_switch(b, s.mid(), min_l);
    for _ in 0..cap(b.len()) {
        let k2 = left_switch(b, s.left(k), min_l);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_left(b, lo, hi)
}

pub(super) fn km_right(b: &[f64], lo: &[f64], hi: &[f64], s: &SwitchSums, max_r: usize) -> usize {
    let mut k = right_switch(b, s.mid(), max_r);
    for _ in 0..cap(b.len()) {
        let k2 = right_switch(b, s.right(k), max_r);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_right(b, lo, hi)
}
