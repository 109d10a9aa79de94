//! Karnik-Mendel iterations ([`TypeReducer::KarnikMendel`](super::TypeReducer::KarnikMendel)):
//! start from the mid firing (f̲ + f̄)/2, move the switch point to where the current y falls
//! among the sorted consequents, repeat until it stays.

use super::eiasc::{eiasc_left, eiasc_right};
use super::switch_point::{cap, left_switch, mid_point, right_switch, split_sums};

pub(super) fn km_left(b: &[f64], lo: &[f64], hi: &[f64], min_l: usize) -> usize {
    let mut k = left_switch(b, mid_point(b, lo, hi), min_l);
    for _ in 0..cap(b.len()) {
        let (num, den) = split_sums(b, hi, lo, k);
        let k2 = left_switch(b, num / den, min_l);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_left(b, lo, hi)
}

pub(super) fn km_right(b: &[f64], lo: &[f64], hi: &[f64], max_r: usize) -> usize {
    let mut k = right_switch(b, mid_point(b, lo, hi), max_r);
    for _ in 0..cap(b.len()) {
        let (num, den) = split_sums(b, lo, hi, k);
        let k2 = right_switch(b, num / den, max_r);
        if k2 == k {
            return k;
        }
        k = k2;
    }
    eiasc_right(b, lo, hi)
}
