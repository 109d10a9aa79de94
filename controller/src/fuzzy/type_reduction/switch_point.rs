//! What the reducers share: the sums of Eq. 14 at a switch point (fresh, or from the prefix and
//! suffix sums of every switch point that KM and the exhaustive search evaluate in O(1)),
//! KM's start from the mid firing, the switch point a current estimate of y implies, and the
//! iteration cap. Switch points follow the type-reduction module's convention: the first `k`
//! rules (ascending consequents) take one firing bound, the others the other.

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
    pub(super) fn mid(&self) -> f64 {
        let (h, l) = (self.suf_hi[0], self.suf_lo[0]);
        (h[0] + l[0]) / (h[1] + l[1])
    }
}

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
    // A branch-free count equals the binary search's partition point on sorted `b`, and for
    // the few rules of a controller it avoids the search's mispredicted branches.
    b.iter()
        .map(|&v| usize::from(v <= y))
        .sum::<usize>()
        .max(min_l)
}

/// Switch point for y_r: every rule with b_i < y takes f̲ (ties take f̄, same argument).
#[inline]
pub(super) fn right_switch(b: &[f64], y: f64, max_r: usize) -> usize {
    b.iter()
        .map(|&v| usize::from(v < y))
        .sum::<usize>()
        .min(max_r)
}

/// Iteration cap: KM converges in at most M iterations; the cap only guards rounding cycles.
pub(super) fn cap(m: usize) -> usize {
    m + 2
}
