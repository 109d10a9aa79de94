//! Karnik-Mendel iterations ([`TypeReducer::KarnikMendel`](super::TypeReducer::KarnikMendel)):
//! start from the mid firing (f̲ + f̄)/2, move the switch point to where the current y falls
//! among the sorted consequents, repeat until it stays.
//!
//! Each iteration evaluates Eq. 14 at one switch point; with the prefix and suffix sums of
//! [`SwitchSums`] (one O(M) pass per reduction) that costs two additions and a division instead
//! of a pass over the rules.

use super::eiasc::{eiasc_left, eiasc_right};
use super::switch_point::{cap, left_switch, right_switch};

/// Σ b f and Σ f over the rules before (prefix) and from (suffix) every switch point k = 0..=M,
/// for the upper and the lower firing. Sums of one sign each: a denominator never cancels.
#[derive(Clone, Debug)]
pub(super) struct SwitchSums {
    pre_hi: Vec<[f64; 2]>,
    pre_lo: Vec<[f64; 2]>,
    suf_hi: Vec<[f64; 2]>,
    suf_lo: Vec<[f64; 2]>,
}

impl SwitchSums {
    pub(super) fn new(rules: usize) -> Self {
        let v = vec![[0.0; 2]; rules + 1];
        Self {
            pre_hi: v.clone(),
            pre_lo: v.clone(),
            suf_hi: v.clone(),
            suf_lo: v,
        }
    }

    /// The sums of the sorted rule base (`b` ascending).
    pub(super) fn fill(&mut self, b: &[f64], lo: &[f64], hi: &[f64]) {
        let m = b.len();
        let (mut h, mut l) = ([0.0; 2], [0.0; 2]);
        for k in 0..m {
            self.pre_hi[k] = h;
            self.pre_lo[k] = l;
            h = [h[0] + b[k] * hi[k], h[1] + hi[k]];
            l = [l[0] + b[k] * lo[k], l[1] + lo[k]];
        }
        self.pre_hi[m] = h;
        self.pre_lo[m] = l;
        let (mut h, mut l) = ([0.0; 2], [0.0; 2]);
        for k in (0..m).rev() {
            self.suf_hi[k + 1] = h;
            self.suf_lo[k + 1] = l;
            h = [h[0] + b[k] * hi[k], h[1] + hi[k]];
            l = [l[0] + b[k] * lo[k], l[1] + lo[k]];
        }
        self.suf_hi[0] = h;
        self.suf_lo[0] = l;
    }

    /// y of the weighting "rules before `k` at f̄, the others at f̲" (y_l's form).
    #[inline]
    pub(super) fn left(&self, k: usize) -> f64 {
        let (p, s) = (self.pre_hi[k], self.suf_lo[k]);
        (p[0] + s[0]) / (p[1] + s[1])
    }

    /// y of the weighting "rules before `k` at f̲, the others at f̄" (y_r's form).
    #[inline]
    pub(super) fn right(&self, k: usize) -> f64 {
        let (p, s) = (self.pre_lo[k], self.suf_hi[k]);
        (p[0] + s[0]) / (p[1] + s[1])
    }

    /// y of the mid firing (f̲ + f̄)/2 (the ½ cancels).
    #[inline]
    fn mid(&self) -> f64 {
        let (h, l) = (self.suf_hi[0], self.suf_lo[0]);
        (h[0] + l[0]) / (h[1] + l[1])
    }
}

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
