//! Type reduction of a zero-order IT2 TSK system: the interval weighted average of Eq. 14,
//! its end points y_l, y_r (Eq. 15) and the regressors ξ_l, ξ_r (Eq. 17).
//!
//! Conventions (0-based, after sorting the consequents ascending, b_1 ≤ … ≤ b_M):
//! - the switch point `l` is the *number* of rules that take their upper firing f̄ in y_l:
//!   y_l = (Σ_{i<l} b_i f̄_i + Σ_{i≥l} b_i f̲_i) / (Σ_{i<l} f̄_i + Σ_{i≥l} f̲_i);
//! - the switch point `r` is the number of rules that take their lower firing f̲ in y_r:
//!   y_r = (Σ_{i<r} b_i f̲_i + Σ_{i≥r} b_i f̄_i) / D_r, D_r = Σ_{i<r} f̲_i + Σ_{i≥r} f̄_i.
//!
//! This is the paper's L and R (1-based "rules 1..L use f̄"). Eqs. 15 and 17 print L where R
//! is meant in the y_r denominator and in ξ_r; we use R, which is the only reading under which
//! ½Θᵀ(ξ_l + ξ_r) = ½(y_l + y_r) (Eq. 16).
//!
//! All three reducers are exact: at their fixed point every rule with b_i < y_l takes f̄_i and
//! every rule with b_i > y_l takes f̲_i, which makes y_l the minimum of Eq. 14 over the whole
//! firing box (and symmetrically for y_r); the tests compare them with a brute-force search
//! over all switch points. A final local check of the switch point with fresh sums guards the
//! one place where rounding can break this (see `polish`). Ties (equal consequents, b_i = y) may give different but equally
//! optimal switch points; y_l and y_r are the same.
//!
//! Zero total firing (Σ f̄ = 0, hence Σ f̲ = 0): Eq. 14 is undefined. We return y_l = y_r = 0,
//! ξ_l = ξ_r = 0, l = r = 0 and `fired = false`: "no rule fires, no output and no adaptation".
//!
//! Nothing here allocates after [`TypeReductionWorkspace::new`].

use serde::{Deserialize, Serialize};

use super::error::FuzzyError;

mod eiasc;
mod enhanced_karnik_mendel;
mod exhaustive;
mod karnik_mendel;
mod switch_point;

use eiasc::{eiasc_left, eiasc_right};
use enhanced_karnik_mendel::{ekm_left, ekm_right};
use exhaustive::{search_left, search_right};
use karnik_mendel::{km_left, km_right};
use switch_point::{SwitchSums, split_sums};

/// Algorithm for the end points of the interval weighted average.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TypeReducer {
    /// Karnik-Mendel iterations, started from the previous reduction's switch points (from the
    /// mid firing (f̲ + f̄)/2 at the first). Where those are certified exact for the new firing
    /// (every consequent strictly on its optimal side) they are taken without an iteration.
    #[default]
    KarnikMendel,
    /// Enhanced KM (Wu & Mendel 2009): start at l = round(M/2.4), r = round(M/1.7) and update
    /// numerator and denominator incrementally over the rules between old and new switch point.
    EnhancedKarnikMendel,
    /// Enhanced iterative algorithm with stop condition (Wu & Nie 2011): a single sweep from
    /// the all-lower weighting, stopping as soon as the next rule would not improve y.
    Eiasc,
    /// Eq. 14 at every switch point from prefix and suffix sums, the extremum kept: O(M), no
    /// iteration; the same end points and switch points as KM.
    Exhaustive,
}

/// End points of the type-reduced set and the switch points that produced them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TypeReduced {
    /// Left end point y_l.
    pub y_l: f64,
    /// Right end point y_r.
    pub y_r: f64,
    /// Switch point L: number of rules (in ascending consequent order) weighted by f̄ in y_l.
    pub l: usize,
    /// Switch point R: number of rules (in ascending consequent order) weighted by f̲ in y_r.
    pub r: usize,
    /// False when no rule fires at all (see the module documentation).
    pub fired: bool,
}

impl TypeReduced {
    /// Defuzzified output y = ½(y_l + y_r) (Eq. 16).
    pub fn y(&self) -> f64 {
        0.5 * (self.y_l + self.y_r)
    }
}

/// Preallocated scratch for type reduction with a fixed number of rules M.
///
/// It keeps the ascending permutation of the consequents between calls: as Θ adapts slowly it
/// stays (nearly) sorted and re-sorting costs O(M).
#[derive(Clone, Debug)]
pub struct TypeReductionWorkspace {
    order: Vec<usize>,
    b: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    xi_l: Vec<f64>,
    xi_r: Vec<f64>,
    sums: SwitchSums,
    /// Switch points (L, R) of the last reduction that fired: KM's next start.
    last: Option<(usize, usize)>,
}

impl TypeReductionWorkspace {
    /// Scratch for `rules` rules.
    pub fn new(rules: usize) -> Self {
        TypeReductionWorkspace {
            order: (0..rules).collect(),
            b: vec![0.0; rules],
            lo: vec![0.0; rules],
            hi: vec![0.0; rules],
            xi_l: vec![0.0; rules],
            xi_r: vec![0.0; rules],
            sums: SwitchSums::new(rules),
            last: None,
        }
    }

    /// Number of rules M.
    pub fn rules(&self) -> usize {
        self.order.len()
    }

    /// ξ_l of the last reduction, in the ORIGINAL rule order (so Θ̇ ∝ ξ updates the right rules).
    pub fn xi_l(&self) -> &[f64] {
        &self.xi_l
    }

    /// ξ_r of the last reduction, in the original rule order.
    pub fn xi_r(&self) -> &[f64] {
        &self.xi_r
    }

    /// Rule indices in ascending order of their consequents at the last reduction.
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// Checks the input in one branch-free pass; only a bad input pays for finding the culprit.
    #[inline]
    fn check(&self, b: &[f64], lower: &[f64], upper: &[f64]) -> Result<(), FuzzyError> {
        let m = self.rules();
        let mut ok = b.len() == m && lower.len() == m && upper.len() == m;
        if ok {
            for i in 0..m {
                let (bi, lo, hi) = (b[i], lower[i], upper[i]);
                // Written so that NaN fails too.
                ok &= bi.is_finite() & (lo >= 0.0) & (lo <= hi) & hi.is_finite();
            }
        }
        if ok {
            Ok(())
        } else {
            self.culprit(b, lower, upper)
        }
    }

    #[cold]
    fn culprit(&self, b: &[f64], lower: &[f64], upper: &[f64]) -> Result<(), FuzzyError> {
        let m = self.rules();
        for (what, len) in [
            ("consequents", b.len()),
            ("lower firing", lower.len()),
            ("upper firing", upper.len()),
        ] {
            if len != m {
                return Err(FuzzyError::LengthMismatch {
                    what,
                    expected: m,
                    got: len,
                });
            }
        }
        for i in 0..m {
            let (bi, lo, hi) = (b[i], lower[i], upper[i]);
            if !bi.is_finite() {
                return Err(FuzzyError::InvalidFiring {
                    rule: i,
                    what: "consequent is not finite",
                    value: bi,
                });
            }
            // Written so that NaN fails too.
            if !(lo >= 0.0 && lo <= hi && hi.is_finite()) {
                return Err(FuzzyError::InvalidFiring {
                    rule: i,
                    what: "firing interval must satisfy 0 <= lower <= upper < inf",
                    value: if lo >= 0.0 && lo <= hi { hi } else { lo },
                });
            }
        }
        Ok(())
    }

    /// Sorts the rule permutation by consequent (ties by rule index) and gathers the sorted
    /// copies. Insertion sort: O(M) when nothing moved, which is the common case.
    fn sort(&mut self, b: &[f64], lower: &[f64], upper: &[f64]) {
        let key = |i: usize| (b[i], i);
        let before = |x: (f64, usize), y: (f64, usize)| x.0 < y.0 || (x.0 == y.0 && x.1 < y.1);
        let order = &mut self.order;
        if order.len() > 64 && !order.windows(2).all(|w| !before(key(w[1]), key(w[0]))) {
            // Large and out of order: an in-place pattern-defeating sort (no allocation).
            order.sort_unstable_by(|&x, &y| b[x].total_cmp(&b[y]).then(x.cmp(&y)));
        } else {
            for i in 1..order.len() {
                let cur = order[i];
                let mut j = i;
                while j > 0 && before(key(cur), key(order[j - 1])) {
                    order[j] = order[j - 1];
                    j -= 1;
                }
                order[j] = cur;
            }
        }
        for (k, &i) in self.order.iter().enumerate() {
            self.b[k] = b[i];
            self.lo[k] = lower[i];
            self.hi[k] = upper[i];
        }
    }

    /// Type reduction of the rule base with consequents `b` (any order) and firing intervals
    /// \[`lower`\[j\], `upper`\[j\]\]. Fills ξ_l, ξ_r (original order) and returns y_l, y_r, L, R.
    pub fn reduce(
        &mut self,
        reducer: TypeReducer,
        b: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<TypeReduced, FuzzyError> {
        self.check(b, lower, upper)?;
        self.sort(b, lower, upper);
        let hi = &self.hi[..];
        // The first and last rule that fire at all bound the switch points: y_l ≥ b of the
        // first and y_r ≤ b of the last, so they always take f̄ there. This keeps every
        // candidate denominator positive even when rounding puts y just outside [b_1, b_M].
        let Some(first) = hi.iter().position(|&h| h > 0.0) else {
            self.xi_l.fill(0.0);
            self.xi_r.fill(0.0);
            return Ok(TypeReduced::default());
        };
        let last = hi.iter().rposition(|&h| h > 0.0).unwrap_or(first);
        let (min_l, max_r) = (first + 1, last);
        // KM's shortcut: the previous switch points, if the certificate proves them exact for
        // this firing (every rule on its optimal side), are the answer without an iteration.
        if let (TypeReducer::KarnikMendel, Some((l, r))) = (reducer, self.last)
            && l >= min_l
            && r <= max_r
        {
            let out = self.finish(l, r);
            if self.certified_pair(&out) {
                return Ok(out);
            }
        }
        let (sb, lo, hi) = (&self.b[..], &self.lo[..], &self.hi[..]);
        let (l, r) = match reducer {
            TypeReducer::KarnikMendel => {
                self.sums.fill(sb, lo, hi);
                let s = &self.sums;
                (
                    km_left(sb, lo, hi, s, min_l, self.last.map(|w| w.0)),
                    km_right(sb, lo, hi, s, max_r, self.last.map(|w| w.1)),
                )
            }
            TypeReducer::EnhancedKarnikMendel => {
                (ekm_left(sb, lo, hi, min_l), ekm_right(sb, lo, hi, max_r))
            }
            TypeReducer::Eiasc => (eiasc_left(sb, lo, hi), eiasc_right(sb, lo, hi)),
            TypeReducer::Exhaustive => {
                self.sums.fill(sb, lo, hi);
                let m = sb.len();
                (
                    search_left(&self.sums, m, min_l),
                    search_right(&self.sums, max_r),
                )
            }
        };
        let mut out = self.finish(l, r);
        if !self.certified_pair(&out) {
            let (sb, lo, hi) = (&self.b[..], &self.lo[..], &self.hi[..]);
            let l = polish(sb, hi, lo, l, |a, b| a < b);
            let r = polish(sb, lo, hi, r, |a, b| a > b);
            out = self.finish(l, r);
        }
        self.last = Some((out.l, out.r));
        Ok(out)
    }

    /// Whether both end points of `out` are certified exact for the sorted consequents.
    #[inline]
    fn certified_pair(&self, out: &TypeReduced) -> bool {
        certified(&self.b, out.l, out.y_l) && certified(&self.b, out.r, out.y_r)
    }

    /// Type-1 reduction (weighted average, f̲ = f̄ = `firing`): y_l = y_r = Σ b f / Σ f,
    /// ξ_l = ξ_r = f / Σ f, L = R = M. Same result as [`Self::reduce`] with equal bounds,
    /// without the sort.
    pub fn reduce_type1(&mut self, b: &[f64], firing: &[f64]) -> Result<TypeReduced, FuzzyError> {
        self.check(b, firing, firing)?;
        let den: f64 = firing.iter().sum();
        if den <= 0.0 {
            self.xi_l.fill(0.0);
            self.xi_r.fill(0.0);
            return Ok(TypeReduced::default());
        }
        let mut y = 0.0;
        // Division, not a reciprocal: 1/den overflows for subnormal firing (found by proptest).
        for i in 0..firing.len() {
            let xi = firing[i] / den;
            self.xi_l[i] = xi;
            self.xi_r[i] = xi;
            y += b[i] * xi;
        }
        let m = firing.len();
        Ok(TypeReduced {
            y_l: y,
            y_r: y,
            l: m,
            r: m,
            fired: true,
        })
    }

    /// Regressors and end points from the switch points, with fresh sums (so that
    /// Σ b ξ_l = y_l to rounding whatever path the iteration took).
    fn finish(&mut self, l: usize, r: usize) -> TypeReduced {
        let m = self.rules();
        let (lo, hi) = (&self.lo[..m], &self.hi[..m]);
        let (mut d_l, mut d_r) = (0.0, 0.0);
        for k in 0..m {
            d_l += if k < l { hi[k] } else { lo[k] };
            d_r += if k < r { lo[k] } else { hi[k] };
        }
        // Cannot happen at an exact switch point (see km_left); guard against rounding anyway.
        let (l, d_l) = if d_l > 0.0 {
            (l, d_l)
        } else {
            (m, hi.iter().sum())
        };
        let (r, d_r) = if d_r > 0.0 {
            (r, d_r)
        } else {
            (0, hi.iter().sum())
        };
        // One reciprocal per end point where it is exact to an ulp (d of normal magnitude);
        // divisions where 1/d would overflow (subnormal firing strengths).
        let (y_l, y_r) = if d_l >= 1e-300 && d_r >= 1e-300 {
            let (inv_l, inv_r) = (1.0 / d_l, 1.0 / d_r);
            self.regressors(l, r, |w| w * inv_l, |w| w * inv_r)
        } else {
            self.regressors(l, r, |w| w / d_l, |w| w / d_r)
        };
        TypeReduced {
            y_l,
            y_r,
            l,
            r,
            fired: true,
        }
    }

    /// ξ_l, ξ_r (original order) from the weights of switch points `l`, `r` and the
    /// normalisations `scale_l`, `scale_r`; returns Σ b ξ_l and Σ b ξ_r.
    #[inline(always)]
    fn regressors(
        &mut self,
        l: usize,
        r: usize,
        scale_l: impl Fn(f64) -> f64,
        scale_r: impl Fn(f64) -> f64,
    ) -> (f64, f64) {
        let m = self.rules();
        let (b, lo, hi, order) = (&self.b[..m], &self.lo[..m], &self.hi[..m], &self.order[..m]);
        let (mut y_l, mut y_r) = (0.0, 0.0);
        for k in 0..m {
            let wl = scale_l(if k < l { hi[k] } else { lo[k] });
            let wr = scale_r(if k < r { lo[k] } else { hi[k] });
            self.xi_l[order[k]] = wl;
            self.xi_r[order[k]] = wr;
            y_l += b[k] * wl;
            y_r += b[k] * wr;
        }
        (y_l, y_r)
    }
}

/// Whether `y` (an end point computed with fresh sums at switch point `k`) lies strictly between
/// the consequents around `k`, b_{k−1} < y < b_k, with a margin far above its rounding error
/// (≈ M·ε·max|b|): then every rule is on its optimal side and `k` is exact, no walk needed.
#[inline]
fn certified(b: &[f64], k: usize, y: f64) -> bool {
    let m = b.len();
    let margin = 1e-12 * b[0].abs().max(b[m - 1].abs());
    k > 0 && k < m && b[k - 1] < y - margin && b[k] > y + margin
}

/// Local check of a switch point with fresh sums: walk towards a better neighbour (smaller y
/// for y_l, larger for y_r) and return the best switch point seen.
///
/// In exact arithmetic the fixed point of KM/EKM/EIASC needs no check (y(k) is unimodal in k
/// and the fixed point is its extremum). In floating point, firing strengths spanning many
/// orders of magnitude (a sigmoid tail of 1e-22 next to 0.5, or 1e-203 next to 1e-85) can round
/// y(k) onto a consequent b_k, and the tie then picks the wrong side: y_l = 411 instead of 0 in
/// a case the property tests found. The walk crosses plateaus (rules with f̲ = f̄ change nothing;
/// ties change y only by rounding) and stops at the first strictly worse neighbour. In the
/// common case y(k) lies strictly between its neighbouring consequents, which certifies k, and
/// the check costs one O(M) sum.
#[inline]
fn polish(
    b: &[f64],
    first: &[f64],
    rest: &[f64],
    k: usize,
    better: impl Fn(f64, f64) -> bool,
) -> usize {
    let y_at = |k: usize| {
        let (n, d) = split_sums(b, first, rest, k);
        if d > 0.0 { Some(n / d) } else { None }
    };
    let Some(y0) = y_at(k) else {
        return k;
    };
    let m = b.len();
    // The same inequality certifies y_l's and y_r's switch point; ties and near-ties fall
    // through to the walk.
    if certified(b, k, y0) {
        return k;
    }
    let mut best = (k, y0);
    // Downwards: moving the switch point from j + 1 to j changes rule j.
    let (mut j, mut y) = (k, y0);
    while j > 0 {
        j -= 1;
        if first[j] == rest[j] {
            continue;
        }
        match y_at(j) {
            Some(y2) if !better(y, y2) => {
                if better(y2, best.1) {
                    best = (j, y2);
                }
                y = y2;
            }
            _ => break,
        }
    }
    if best.0 != k {
        return best.0;
    }
    // Upwards: moving from j to j + 1 changes rule j.
    let (mut j, mut y) = (k, y0);
    while j < m {
        let changed = j;
        j += 1;
        if first[changed] == rest[changed] {
            continue;
        }
        match y_at(j) {
            Some(y2) if !better(y, y2) => {
                if better(y2, best.1) {
                    best = (j, y2);
                }
                y = y2;
            }
            _ => break,
        }
    }
    best.0
}

/// Reference end points by exhaustive search over all switch points 0..=M, with fresh sums
/// for each (O(M²), allocates). For tests and benchmarks only.
///
/// Returns `None` when no rule fires.
pub fn brute_force(b: &[f64], lower: &[f64], upper: &[f64]) -> Option<(f64, f64)> {
    if upper.iter().sum::<f64>() <= 0.0 {
        return None;
    }
    let mut idx: Vec<usize> = (0..b.len()).collect();
    idx.sort_by(|&x, &y| b[x].total_cmp(&b[y]));
    let sb: Vec<f64> = idx.iter().map(|&i| b[i]).collect();
    let lo: Vec<f64> = idx.iter().map(|&i| lower[i]).collect();
    let hi: Vec<f64> = idx.iter().map(|&i| upper[i]).collect();
    // The weighted average does not change under a common positive scale of its weights;
    // scaling each weighting by its own largest weight keeps subnormal strengths (a Gaussian
    // far from its mean: 1e-321) from losing their digits in w·b / w.
    let average = |first: &[f64], rest: &[f64], k: usize| {
        let w: Vec<f64> = first[..k].iter().chain(&rest[k..]).copied().collect();
        let top = w.iter().fold(0.0f64, |a, &x| a.max(x));
        let w: Vec<f64> = w.iter().map(|&x| x / top).collect();
        let (n, d) = split_sums(&sb, &w, &w, k);
        (top > 0.0 && d > 0.0).then(|| n / d)
    };
    let (mut y_l, mut y_r) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..=b.len() {
        if let Some(y) = average(&hi, &lo, k) {
            y_l = y_l.min(y);
        }
        if let Some(y) = average(&lo, &hi, k) {
            y_r = y_r.max(y);
        }
    }
    Some((y_l, y_r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ALL: [TypeReducer; 4] = [
        TypeReducer::KarnikMendel,
        TypeReducer::EnhancedKarnikMendel,
        TypeReducer::Eiasc,
        TypeReducer::Exhaustive,
    ];

    fn tol(b: &[f64]) -> f64 {
        1e-10 * (1.0 + b.iter().fold(0.0f64, |a, &x| a.max(x.abs())))
    }

    /// Every claim the reducers make about one rule base.
    fn check_all(b: &[f64], lo: &[f64], hi: &[f64]) -> Result<(), TestCaseError> {
        let want = brute_force(b, lo, hi);
        let mut ws = TypeReductionWorkspace::new(b.len());
        for reducer in ALL {
            let got = ws.reduce(reducer, b, lo, hi).expect("valid input");
            match want {
                None => {
                    prop_assert!(!got.fired);
                    prop_assert_eq!((got.y_l, got.y_r), (0.0, 0.0));
                    prop_assert!(ws.xi_l().iter().chain(ws.xi_r()).all(|&x| x == 0.0));
                }
                Some((yl, yr)) => {
                    let t = tol(b);
                    prop_assert!(got.fired);
                    prop_assert!(
                        (got.y_l - yl).abs() <= t,
                        "{reducer:?} y_l {} vs {yl}",
                        got.y_l
                    );
                    prop_assert!(
                        (got.y_r - yr).abs() <= t,
                        "{reducer:?} y_r {} vs {yr}",
                        got.y_r
                    );
                    prop_assert!(got.y_l <= got.y_r + t);
                    // Regressors in the original order reproduce the end points (Eq. 16).
                    let dot = |xi: &[f64]| xi.iter().zip(b).map(|(x, b)| x * b).sum::<f64>();
                    prop_assert!((dot(ws.xi_l()) - got.y_l).abs() <= t);
                    prop_assert!((dot(ws.xi_r()) - got.y_r).abs() <= t);
                    prop_assert!((ws.xi_l().iter().sum::<f64>() - 1.0).abs() < 1e-12);
                    prop_assert!((ws.xi_r().iter().sum::<f64>() - 1.0).abs() < 1e-12);
                    // ξ uses exactly the firing bounds the switch points say (Eq. 17).
                    let order = ws.order().to_vec();
                    let wl = |k: usize, j: usize| if k < got.l { hi[j] } else { lo[j] };
                    let wr = |k: usize, j: usize| if k < got.r { lo[j] } else { hi[j] };
                    let d_l: f64 = order.iter().enumerate().map(|(k, &j)| wl(k, j)).sum();
                    let d_r: f64 = order.iter().enumerate().map(|(k, &j)| wr(k, j)).sum();
                    for (k, &j) in order.iter().enumerate() {
                        prop_assert!((ws.xi_l()[j] - wl(k, j) / d_l).abs() < 1e-12);
                        prop_assert!((ws.xi_r()[j] - wr(k, j) / d_r).abs() < 1e-12);
                    }
                    prop_assert!(got.l <= b.len() && got.r <= b.len());
                }
            }
        }
        Ok(())
    }

    /// Random rule bases: 2..=50 rules, consequents drawn either continuously or from a small
    /// set (equal consequents), firing intervals with exact zeros and degenerate intervals.
    fn rule_base() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
        (2usize..=50).prop_flat_map(|m| {
            let cons = prop_oneof![
                proptest::collection::vec(-1000.0..1000.0f64, m),
                proptest::collection::vec((-3i32..=3).prop_map(|v| v as f64 * 10.0), m),
            ];
            let firing = proptest::collection::vec(
                prop_oneof![
                    4 => (0.0..1.0f64, 0.0..1.0f64).prop_map(|(a, b)| (a.min(b), a.max(b))),
                    1 => (0.0..1.0f64).prop_map(|a| (0.0, a)),
                    1 => Just((0.0, 0.0)),
                    1 => (0.0..1.0f64).prop_map(|a| (a, a)),
                    // Firing spanning hundreds of orders of magnitude (Gaussian and sigmoid
                    // tails), subnormals included: where rounding bites.
                    1 => (-320.0..0.0f64, 0.0..1.0f64).prop_map(|(e, f)| {
                        let v = 10f64.powf(e);
                        (v * f.round(), v)
                    }),
                ],
                m,
            );
            (cons, firing).prop_map(|(b, f)| {
                let (lo, hi) = f.into_iter().unzip();
                (b, lo, hi)
            })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn reducers_equal_brute_force((b, lo, hi) in rule_base()) {
            check_all(&b, &lo, &hi)?;
        }

        /// KM starts from the previous reduction's switch points (and takes them as they are
        /// where they are certified): from any start the reduction lands on the exact end
        /// points, and a repeated certified firing gives the same result bit for bit.
        #[test]
        fn karnik_mendel_is_exact_from_every_start((b, lo, hi) in rule_base()) {
            let Some((yl, yr)) = brute_force(&b, &lo, &hi) else { return Ok(()) };
            let mut ws = TypeReductionWorkspace::new(b.len());
            // Again with the same firing. Where the first result is certified, the shortcut
            // takes it: the same result bit for bit. Elsewhere (ties, plateaus of rules with
            // f̲ = f̄) KM may switch at another, equally optimal point.
            let cold = ws.reduce(TypeReducer::KarnikMendel, &b, &lo, &hi).expect("valid");
            let shortcut = ws.certified_pair(&cold);
            let xi = (ws.xi_l().to_vec(), ws.xi_r().to_vec());
            let warm = ws.reduce(TypeReducer::KarnikMendel, &b, &lo, &hi).expect("valid");
            prop_assert!((cold.y_l - warm.y_l).abs() <= tol(&b) && (cold.y_r - warm.y_r).abs() <= tol(&b));
            if shortcut {
                prop_assert_eq!(cold, warm);
                prop_assert_eq!(xi, (ws.xi_l().to_vec(), ws.xi_r().to_vec()));
            }
            for start in 0..=b.len() {
                ws.last = Some((start, b.len() - start));
                let got = ws.reduce(TypeReducer::KarnikMendel, &b, &lo, &hi).expect("valid");
                prop_assert!((got.y_l - yl).abs() <= tol(&b), "from {start}: {} vs {yl}", got.y_l);
                prop_assert!((got.y_r - yr).abs() <= tol(&b), "from {start}: {} vs {yr}", got.y_r);
            }
        }
    }

    #[test]
    fn brute_force_keeps_subnormal_strengths_exact() {
        // Found by tests/fuzzy_tsk.rs: one rule fired at [7.67e-321, 1.85e-251] gave
        // y_l = -435.69974 for b = -435.69954 (the subnormal weight lost its digits).
        let b = [-435.6995431766354];
        let y = brute_force(&b, &[7.67e-321], &[1.852_851_048_443_829_4e-251]);
        assert_eq!(y, Some((b[0], b[0])));
    }

    #[test]
    fn brute_force_matches_interval_weighted_average_definition() {
        // Eq. 14 by sampling the corners of the firing box for a small rule base.
        let b = [3.0, -1.0, 2.0, 0.5];
        let lo = [0.1, 0.2, 0.0, 0.3];
        let hi = [0.4, 0.9, 0.5, 0.3];
        let (yl, yr) = brute_force(&b, &lo, &hi).expect("fires");
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for mask in 0..16u32 {
            let f: Vec<f64> = (0..4)
                .map(|i| if mask & (1 << i) != 0 { hi[i] } else { lo[i] })
                .collect();
            let y = f.iter().zip(&b).map(|(f, b)| f * b).sum::<f64>() / f.iter().sum::<f64>();
            mn = mn.min(y);
            mx = mx.max(y);
        }
        assert!((mn - yl).abs() < 1e-14 && (mx - yr).abs() < 1e-14);
    }

    #[test]
    fn zero_firing_is_documented_zero_never_nan() {
        let mut ws = TypeReductionWorkspace::new(3);
        for reducer in ALL {
            let out = ws
                .reduce(reducer, &[1.0, 2.0, 3.0], &[0.0; 3], &[0.0; 3])
                .expect("valid");
            assert_eq!(out, TypeReduced::default());
            assert!(!out.y().is_nan());
        }
        let t1 = ws.reduce_type1(&[1.0, 2.0, 3.0], &[0.0; 3]).expect("valid");
        assert!(!t1.fired && t1.y() == 0.0);
    }

    #[test]
    fn only_lower_zero_still_works() {
        // Σ f̲ = 0 but Σ f̄ > 0: EIASC's first denominators are zero.
        let b = [-2.0, 1.0, 5.0];
        let lo = [0.0; 3];
        let hi = [0.0, 0.5, 0.0];
        let mut ws = TypeReductionWorkspace::new(3);
        for reducer in ALL {
            let out = ws.reduce(reducer, &b, &lo, &hi).expect("valid");
            assert_eq!((out.y_l, out.y_r), (1.0, 1.0), "{reducer:?}");
        }
    }

    #[test]
    fn unsorted_consequents_regressors_follow_original_rules() {
        // Rule 0 has the largest consequent: y_r must weight it by f̄ and ξ_r[0] must say so.
        let b = [10.0, -10.0, 0.0];
        let lo = [0.2, 0.2, 0.2];
        let hi = [0.8, 0.8, 0.8];
        let mut ws = TypeReductionWorkspace::new(3);
        for reducer in ALL {
            let out = ws.reduce(reducer, &b, &lo, &hi).expect("valid");
            let d_r = 0.2 + 0.2 + 0.8; // -10 and 0 lower, 10 upper
            assert!((ws.xi_r()[0] - 0.8 / d_r).abs() < 1e-15, "{reducer:?}");
            assert!((ws.xi_l()[1] - 0.8 / (0.8 + 0.2 + 0.2)).abs() < 1e-15);
            assert_eq!(ws.order(), &[1, 2, 0]);
            assert!((out.y_r - (-10.0 * 0.2 + 10.0 * 0.8) / d_r).abs() < 1e-12);
        }
    }

    #[test]
    fn resorts_when_consequents_change_order() {
        let mut ws = TypeReductionWorkspace::new(4);
        let lo = [0.1, 0.2, 0.3, 0.4];
        let hi = [0.5, 0.6, 0.7, 0.8];
        let mut b = [1.0, 2.0, 3.0, 4.0];
        for _ in 0..2 {
            for reducer in ALL {
                let out = ws.reduce(reducer, &b, &lo, &hi).expect("valid");
                let (yl, yr) = brute_force(&b, &lo, &hi).expect("fires");
                assert!((out.y_l - yl).abs() < 1e-12 && (out.y_r - yr).abs() < 1e-12);
            }
            assert_eq!(ws.order()[0], if b[0] < b[1] { 0 } else { 3 });
            b.reverse();
        }
    }

    #[test]
    fn equal_consequents_give_that_value() {
        let mut ws = TypeReductionWorkspace::new(5);
        for reducer in ALL {
            let out = ws
                .reduce(reducer, &[7.0; 5], &[0.1; 5], &[0.9; 5])
                .expect("valid");
            assert!((out.y_l - 7.0).abs() < 1e-14 && (out.y_r - 7.0).abs() < 1e-14);
        }
    }

    #[test]
    fn type1_matches_it2_with_equal_bounds() {
        let b = [3.0, -1.0, 2.0, 0.5];
        let f = [0.1, 0.7, 0.3, 0.0];
        let mut ws = TypeReductionWorkspace::new(4);
        let t1 = ws.reduce_type1(&b, &f).expect("valid");
        let xi1 = ws.xi_l().to_vec();
        let it2 = ws
            .reduce(TypeReducer::KarnikMendel, &b, &f, &f)
            .expect("valid");
        assert!((t1.y_l - it2.y_l).abs() < 1e-14 && (t1.y_r - it2.y_r).abs() < 1e-14);
        for (a, b) in xi1.iter().zip(ws.xi_l()) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut ws = TypeReductionWorkspace::new(2);
        let r = TypeReducer::KarnikMendel;
        assert!(ws.reduce(r, &[1.0], &[0.1, 0.1], &[0.2, 0.2]).is_err());
        assert!(ws.reduce(r, &[1.0, 2.0], &[0.3, 0.1], &[0.2, 0.2]).is_err());
        assert!(
            ws.reduce(r, &[1.0, f64::NAN], &[0.1, 0.1], &[0.2, 0.2])
                .is_err()
        );
        assert!(
            ws.reduce(r, &[1.0, 2.0], &[f64::NAN, 0.1], &[0.2, 0.2])
                .is_err()
        );
        assert!(
            ws.reduce(r, &[1.0, 2.0], &[-0.1, 0.1], &[0.2, 0.2])
                .is_err()
        );
        assert!(
            ws.reduce(r, &[1.0, 2.0], &[0.1, 0.1], &[0.2, f64::INFINITY])
                .is_err()
        );
    }

    #[test]
    fn ekm_incremental_range_regression() {
        // A case where a one-off incremental range gives a wrong y_l: the switch point moves by
        // several rules at once from EKM's start round(M/2.4).
        let b: Vec<f64> = (0..12).map(|i| i as f64).collect();
        let lo = vec![0.05; 12];
        let mut hi = vec![0.1; 12];
        hi[0] = 1.0;
        hi[11] = 1.0;
        let (yl, yr) = brute_force(&b, &lo, &hi).expect("fires");
        let mut ws = TypeReductionWorkspace::new(12);
        let out = ws
            .reduce(TypeReducer::EnhancedKarnikMendel, &b, &lo, &hi)
            .expect("valid");
        assert!((out.y_l - yl).abs() < 1e-12 && (out.y_r - yr).abs() < 1e-12);
    }
}
