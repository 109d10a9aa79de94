//! The membership functions of a rule base laid out for evaluation side by side.
//!
//! A Gaussian exp(−k(x − m)²) and a sigmoid 1/(1 + exp(−s(x − c))) are both exp(q d² + l d)
//! with d = x − centre (q = −k, l = 0, or q = 0, l = −s), the sigmoid finished by 1/(1 + ·).
//! So every such function of a step is one slot in groups of [`LANES`]: one pass forms each
//! group's arguments, takes their exponentials in SIMD lanes (the widest the CPU has, AVX2
//! chosen at run time, else SSE2; see [`lane_exp`](super::lane_exp)) and finishes the
//! sigmoids in the same registers. Other shapes (triangles, trapezoids, Gaussians over an
//! uncertain mean) are evaluated on their own afterwards.
//!
//! Mirrored sigmoids share one exponential. A sigmoid with slope −s on the same input as one
//! with slope s (the paper's outermost sets, sets 1 and 5) has exponent l(c' − c) − a where the
//! first has a = l(x − c): its exp is K/E with E = eᵃ and K = e^{l(c' − c)}, so its value is
//! 1/(1 + K/E) = E/(E + K), a division and no exponential. Where E is above 1e290 (or +∞) it is
//! taken as 1e290, which gives the value 1 that the exact formula rounds to.
//!
//! Slots, in order: the first sigmoid of each mirrored pair, the other sigmoids, the
//! Gaussians, each by input (so that most groups read one input), padded to whole groups with
//! slots that evaluate to 1. The arithmetic of a slot is that of [`MembershipFunction::eval`]
//! with k = 1/(2σ²) precomputed, so values agree to rounding (a mirrored value to a few ulp;
//! below 1e-290, where E is subnormal, to fewer digits).

use multiversion::multiversion;

use super::lane_exp::exp;
use super::membership::MembershipFunction;

/// Slots per group: one AVX2 register of f64.
pub(crate) const LANES: usize = 4;

/// Largest |l(c' − c)| for which two mirrored sigmoids share their exponential, so that
/// K = e^{l(c' − c)} stays far from overflow and E/(E + K) from subnormal E.
const MIRROR_EXPONENT: f64 = 30.0;

/// E at or above this gives a mirrored value of 1 (and E + K stays finite).
const MIRROR_CAP: f64 = 1e290;

/// The exponents q d² + l d, d = x[input] − centre, of one group of slots; its first
/// `sigmoids` lanes are finished by 1/(1 + ·), its first `mirrored` have a mirror.
#[derive(Clone, Copy, Debug, Default)]
struct Group {
    input: [usize; LANES],
    centre: [f64; LANES],
    quadratic: [f64; LANES],
    linear: [f64; LANES],
    sigmoids: usize,
    mirrored: usize,
    /// K of each mirrored lane (1 in the others).
    ratio: [f64; LANES],
    /// The input of every lane, where they all read the same.
    shared_input: Option<usize>,
}

/// Membership functions over the inputs of a rule base, and their values at the last
/// evaluation: the laned ones first (one value per slot), the mirrors (one block of
/// [`LANES`] per group with a mirrored lane; the groups with mirrors come first), the others.
#[derive(Clone, Debug)]
pub(crate) struct MembershipLanes {
    groups: Vec<Group>,
    /// Functions evaluated by [`MembershipFunction::eval`] instead, with their input, in the
    /// order of their values.
    others: Vec<(usize, MembershipFunction)>,
    /// Where the value of each given function is.
    index: Vec<usize>,
    /// How many values the slots and mirror blocks take (the others' come after).
    laned: usize,
    values: Vec<f64>,
}

impl MembershipLanes {
    /// Lanes for `functions` (input index, function).
    pub(crate) fn new(functions: &[(usize, MembershipFunction)]) -> Self {
        let kind = |i: &usize| match functions[*i].1 {
            MembershipFunction::Sigmoid { .. } => 0,
            MembershipFunction::Gaussian { .. } => 1,
            _ => 2,
        };
        let mut order: Vec<usize> = (0..functions.len()).collect();
        order.sort_by_key(|i| (kind(i), functions[*i].0));
        let (sigmoids, rest) = order.split_at(order.iter().filter(|i| kind(i) == 0).count());
        let (gaussians, others) = rest.split_at(rest.iter().filter(|i| kind(i) == 1).count());
        let (pairs, single) = mirror_pairs(functions, sigmoids);
        let firsts = pairs.iter().map(|&(i, _, _)| i);
        let slots: Vec<usize> = firsts
            .chain(single)
            .chain(gaussians.iter().copied())
            .collect();
        let len = slots.len().next_multiple_of(LANES);
        let mirrors = pairs.len().div_ceil(LANES) * LANES;
        // The padding reads the last slot's input, so that its group may still share one.
        let pad_input = slots.last().map_or(0, |&i| functions[i].0);
        let mut groups = vec![
            Group {
                input: [pad_input; LANES],
                ratio: [1.0; LANES],
                ..Group::default()
            };
            len / LANES
        ];
        let mut index = vec![0; functions.len()];
        for (slot, &i) in slots.iter().enumerate() {
            index[i] = slot;
            let (g, lane) = (&mut groups[slot / LANES], slot % LANES);
            let (input, mf) = functions[i];
            g.input[lane] = input;
            if let MembershipFunction::Gaussian { mean, sigma } = mf {
                g.centre[lane] = mean;
                g.quadratic[lane] = -(0.5 / (sigma * sigma));
            } else if let MembershipFunction::Sigmoid { center, slope } = mf {
                g.centre[lane] = center;
                g.linear[lane] = -slope;
                g.sigmoids = lane + 1;
            }
        }
        for (slot, &(_, mirror, ratio)) in pairs.iter().enumerate() {
            index[mirror] = len + slot;
            let g = &mut groups[slot / LANES];
            g.ratio[slot % LANES] = ratio;
            g.mirrored = slot % LANES + 1;
        }
        for g in &mut groups {
            g.shared_input = g
                .input
                .iter()
                .all(|&i| i == g.input[0])
                .then_some(g.input[0]);
        }
        let laned = len + mirrors;
        for (k, &i) in others.iter().enumerate() {
            index[i] = laned + k;
        }
        MembershipLanes {
            groups,
            others: others.iter().map(|&i| functions[i]).collect(),
            index,
            laned,
            values: vec![1.0; laned + others.len()],
        }
    }

    /// Where the value of function `i` (in the order given to [`Self::new`]) is in
    /// [`Self::eval`]'s values.
    pub(crate) fn index(&self, i: usize) -> usize {
        self.index[i]
    }

    /// Evaluates every function at the inputs `x` and returns the values (see
    /// [`Self::index`]). `x` holds one value per input the functions read (the rule base checks
    /// its length).
    pub(crate) fn eval(&mut self, x: &[f64]) -> &[f64] {
        let (laned, rest) = self.values.split_at_mut(self.laned);
        let (direct, mirrors) = laned.split_at_mut(self.groups.len() * LANES);
        let (direct, mirrors) = (direct.as_chunks_mut().0, mirrors.as_chunks_mut().0);
        exponentials(x, &self.groups, direct, mirrors);
        for (&(input, mf), value) in self.others.iter().zip(rest) {
            *value = mf.eval(x[input]);
        }
        &self.values
    }
}

/// The sigmoids (given by input) that share an exponential: (first, mirror, K) with the
/// mirror's slope the negative of the first's, on the same input, |ln K| ≤ 30; and the rest.
fn mirror_pairs(
    functions: &[(usize, MembershipFunction)],
    sigmoids: &[usize],
) -> (Vec<(usize, usize, f64)>, Vec<usize>) {
    let exponent = |i: usize, j: usize| match (functions[i], functions[j]) {
        (
            (a, MembershipFunction::Sigmoid { center, slope }),
            (
                b,
                MembershipFunction::Sigmoid {
                    center: c2,
                    slope: s2,
                },
            ),
        ) if a == b && s2 == -slope => Some(-slope * (c2 - center)),
        _ => None,
    };
    let (mut pairs, mut single) = (Vec::new(), Vec::new());
    let mut taken = vec![false; functions.len()];
    for (k, &i) in sigmoids.iter().enumerate() {
        if taken[i] {
            continue;
        }
        let mirror = sigmoids[k + 1..].iter().find_map(|&j| {
            let e = exponent(i, j).filter(|e| !taken[j] && e.abs() <= MIRROR_EXPONENT)?;
            Some((j, e))
        });
        match mirror {
            Some((j, e)) => {
                taken[j] = true;
                pairs.push((i, j, exp(e)));
            }
            None => single.push(i),
        }
    }
    (pairs, single)
}

/// The values of every group's slots, one group per SIMD register: exp(q d² + l d), the first
/// `sigmoids` lanes finished by 1/(1 + ·); and of the mirrors of the groups that have them,
/// E/(E + K). Groups go two at a time, so that the two exponentials' chains of dependent
/// steps run side by side instead of one after the other. The arguments stay in registers
/// between the steps (a store of lanes read back as a vector would stall the forwarding).
#[multiversion(targets("x86_64+avx2"))]
fn exponentials(
    x: &[f64],
    groups: &[Group],
    out: &mut [[f64; LANES]],
    mirrors: &mut [[f64; LANES]],
) {
    let mut k = 0;
    while k + 1 < groups.len().min(out.len()) {
        let (a, b) = (arguments(&groups[k], x), arguments(&groups[k + 1], x));
        let e = [
            exp(a[0]),
            exp(a[1]),
            exp(a[2]),
            exp(a[3]),
            exp(b[0]),
            exp(b[1]),
            exp(b[2]),
            exp(b[3]),
        ];
        finish(&groups[k], k, [e[0], e[1], e[2], e[3]], out, mirrors);
        finish(
            &groups[k + 1],
            k + 1,
            [e[4], e[5], e[6], e[7]],
            out,
            mirrors,
        );
        k += 2;
    }
    if let Some(g) = groups.get(k) {
        let a = arguments(g, x);
        finish(
            g,
            k,
            [exp(a[0]), exp(a[1]), exp(a[2]), exp(a[3])],
            out,
            mirrors,
        );
    }
}

/// The exponents q d² + l d of one group's lanes.
#[inline(always)]
fn arguments(g: &Group, x: &[f64]) -> [f64; LANES] {
    let xs = match g.shared_input {
        Some(i) => [x[i]; LANES],
        None => g.input.map(|i| x[i]),
    };
    let arg = |lane: usize| {
        let d = xs[lane] - g.centre[lane];
        (g.quadratic[lane] * d + g.linear[lane]) * d
    };
    [arg(0), arg(1), arg(2), arg(3)]
}

/// Group `k`'s values from the exponentials `e` of its lanes, and its mirrors' if it has any.
#[inline(always)]
fn finish(
    g: &Group,
    k: usize,
    e: [f64; LANES],
    out: &mut [[f64; LANES]],
    mirrors: &mut [[f64; LANES]],
) {
    if g.mirrored > 0
        && let Some(mirror) = mirrors.get_mut(k)
    {
        *mirror = std::array::from_fn(|lane| {
            let e = e[lane].min(MIRROR_CAP);
            e / (e + g.ratio[lane])
        });
    }
    let Some(out) = out.get_mut(k) else { return };
    *out = match g.sigmoids {
        0 => e,
        LANES => e.map(|e| 1.0 / (1.0 + e)),
        n => std::array::from_fn(|lane| {
            if lane < n {
                1.0 / (1.0 + e[lane])
            } else {
                e[lane]
            }
        }),
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shape, mixed inputs; six sigmoids, one mirrored pair among them, so that one
    /// group is all sigmoids (one with a mirror) and one holds a sigmoid beside Gaussians.
    fn slots() -> Vec<(usize, MembershipFunction)> {
        let triangle = MembershipFunction::Triangular {
            left: -0.1,
            peak: 0.0,
            right: 0.1,
        };
        let sig = MembershipFunction::sigmoid_paper;
        let gauss = MembershipFunction::gaussian_coefficient;
        vec![
            (0, sig(72.0, -0.02)),
            (1, gauss(0.02, 1100.0)),
            (0, triangle),
            (1, sig(-70.0, 0.05)),
            (0, gauss(0.0, 500.0)),
            (1, sig(3.0, 0.4)),
            (0, sig(-3.0, -0.2)),
            (1, sig(70.0, -0.05)),
            (0, sig(10.0, 0.1)),
        ]
    }

    const POINTS: [[f64; 2]; 6] = [
        [-0.3, 0.2],
        [-0.02, 0.0],
        [0.013, -0.05],
        [1.5, -20.0],
        [0.0, 0.0],
        [-40.0, 40.0],
    ];

    #[test]
    fn every_shape_matches_its_own_eval_and_padding_is_one() {
        let slots = slots();
        let mut lanes = MembershipLanes::new(&slots);
        let indices: Vec<usize> = (0..slots.len()).map(|i| lanes.index(i)).collect();
        // Function 3's mirror is 7 (slopes 70 and −70 on input 1). Slots: 3, then the other
        // sigmoids and the Gaussians by input, padding; 7 in the mirror block; the triangle.
        // Group 1 is a sigmoid (5) beside two Gaussians and the padding.
        assert_eq!(indices, [1, 6, 12, 0, 5, 4, 2, 8, 3]);
        for x in POINTS {
            let values = lanes.eval(&x).to_vec();
            assert_eq!(values.len(), 13);
            for (i, (input, mf)) in slots.iter().enumerate() {
                let want = mf.eval(x[*input]);
                // The argument's own rounding, relative to it, grows with |ln μ|.
                let tolerance = 1e-12 * want;
                let got = values[lanes.index(i)];
                assert!((got - want).abs() <= tolerance, "function {i} at {x:?}");
            }
            assert_eq!(values[7], 1.0, "padding");
        }
    }

    /// The lane formula of function `i`, with baseline scalar code.
    fn scalar(slots: &[(usize, MembershipFunction)], i: usize, x: &[f64]) -> f64 {
        let (input, mf) = slots[i];
        let x = x[input];
        match mf {
            MembershipFunction::Gaussian { mean, sigma } => {
                let d = x - mean;
                exp((-(0.5 / (sigma * sigma)) * d + 0.0) * d)
            }
            MembershipFunction::Sigmoid { center, slope } => {
                let d = x - center;
                1.0 / (1.0 + exp((0.0 * d - slope) * d))
            }
            other => other.eval(x),
        }
    }

    #[test]
    fn simd_lanes_give_the_bits_of_the_scalar_formula() {
        // On a CPU with AVX2 `exponentials` runs its AVX2 version; `exp` here is baseline code.
        let slots = slots();
        let mut lanes = MembershipLanes::new(&slots);
        let (first, mirror) = (3, 7);
        for x in POINTS {
            let got = lanes.eval(&x).to_vec();
            for i in (0..slots.len()).filter(|&i| i != mirror) {
                let (got, want) = (got[lanes.index(i)], scalar(&slots, i, &x));
                assert_eq!(got.to_bits(), want.to_bits(), "function {i} at {x:?}");
            }
            let (
                MembershipFunction::Sigmoid { center, slope },
                MembershipFunction::Sigmoid { center: c2, .. },
            ) = (slots[first].1, slots[mirror].1)
            else {
                unreachable!("functions 3 and 7 are sigmoids")
            };
            let d = x[1] - center;
            let e = exp((0.0 * d - slope) * d).min(MIRROR_CAP);
            let want = e / (e + exp(-slope * (c2 - center)));
            assert_eq!(
                got[lanes.index(mirror)].to_bits(),
                want.to_bits(),
                "at {x:?}"
            );
        }
    }

    #[test]
    fn mirrors_need_one_input_the_negated_slope_and_a_moderate_ratio() {
        let sig = MembershipFunction::sigmoid_paper;
        let functions = [
            (0, sig(70.0, -0.05)),
            (1, sig(-70.0, 0.05)),
            (0, sig(-70.0, 0.05)),
            (0, sig(-70.0, 0.06)),
            (0, sig(5.0, -4.0)),
            (0, sig(-5.0, 4.0)),
        ];
        let sigmoids: Vec<usize> = (0..functions.len()).collect();
        let (pairs, single) = mirror_pairs(&functions, &sigmoids);
        // 0 pairs with 2 (not 1: another input; not 3: taken after 2). 4 and 5 would have
        // K = e^40.
        assert_eq!(pairs.len(), 1);
        assert_eq!((pairs[0].0, pairs[0].1), (0, 2));
        assert!((pairs[0].2 - 7f64.exp()).abs() <= 1e-14 * 7f64.exp());
        assert_eq!(single, [1, 3, 4, 5]);
    }

    #[test]
    fn functions_of_one_kind_only() {
        let g = MembershipFunction::gaussian_coefficient(0.0, 1.0);
        let t = MembershipFunction::Triangular {
            left: -1.0,
            peak: 0.0,
            right: 1.0,
        };
        // Six Gaussians: two groups, two slots of padding; six triangles: no group.
        for (mf, len) in [(g, 8), (t, 6)] {
            let mut lanes = MembershipLanes::new(&[(0, mf); 6]);
            let values = lanes.eval(&[0.5]).to_vec();
            assert_eq!(values.len(), len);
            for i in 0..6 {
                assert_eq!(values[lanes.index(i)], mf.eval(0.5));
            }
        }
        assert!(MembershipLanes::new(&[]).eval(&[]).is_empty());
    }
}
