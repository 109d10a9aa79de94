//! The membership functions of a rule base laid out for evaluation side by side.
//!
//! A Gaussian exp(−k(x − m)²) and a sigmoid 1/(1 + exp(−s(x − c))) are both exp(q d² + l d)
//! with d = x − centre (q = −k, l = 0, or q = 0, l = −s), the sigmoid finished by 1/(1 + ·).
//! So every such function of a step is one slot in groups of [`LANES`]: one pass forms each
//! group's arguments and takes their exponentials in SIMD lanes (the widest the CPU has, AVX2
//! chosen at run time, else SSE2; see [`lane_exp`](super::lane_exp)), a second finishes the
//! sigmoids. Other shapes (triangles, trapezoids, Gaussians over an uncertain mean) are
//! evaluated on their own afterwards. The arithmetic of each slot is that of
//! [`MembershipFunction::eval`] with k = 1/(2σ²) precomputed, so values agree to rounding.

use multiversion::multiversion;

use super::lane_exp::exp;
use super::membership::MembershipFunction;

/// Slots per group: one AVX2 register of f64.
pub(crate) const LANES: usize = 4;

/// The exponents q d² + l d, d = x[input] − centre, of one group of slots.
#[derive(Clone, Copy, Debug, Default)]
struct Group {
    input: [usize; LANES],
    centre: [f64; LANES],
    quadratic: [f64; LANES],
    linear: [f64; LANES],
}

/// Slots of membership functions over the inputs of a rule base, and their values at the last
/// evaluation. Slots past the given ones (the padding to whole groups) evaluate to 1.
#[derive(Clone, Debug)]
pub(crate) struct MembershipLanes {
    groups: Vec<Group>,
    /// Slots holding a sigmoid, finished by 1/(1 + ·).
    sigmoids: Vec<usize>,
    /// Slots evaluated by [`MembershipFunction::eval`] instead, with their input.
    others: Vec<(usize, usize, MembershipFunction)>,
    values: Vec<f64>,
}

impl MembershipLanes {
    /// Slots for `functions` (input index, function), in order, padded to whole groups. The
    /// padding reads the first function's input.
    pub(crate) fn new(functions: &[(usize, MembershipFunction)]) -> Self {
        let pad_input = functions.first().map_or(0, |f| f.0);
        let len = functions.len().next_multiple_of(LANES);
        let mut groups = vec![
            Group {
                input: [pad_input; LANES],
                ..Group::default()
            };
            len / LANES
        ];
        let (mut sigmoids, mut others) = (Vec::new(), Vec::new());
        for (slot, &(input, mf)) in functions.iter().enumerate() {
            let (g, lane) = (&mut groups[slot / LANES], slot % LANES);
            g.input[lane] = input;
            match mf {
                MembershipFunction::Gaussian { mean, sigma } => {
                    g.centre[lane] = mean;
                    g.quadratic[lane] = -(0.5 / (sigma * sigma));
                }
                MembershipFunction::Sigmoid { center, slope } => {
                    g.centre[lane] = center;
                    g.linear[lane] = -slope;
                    sigmoids.push(slot);
                }
                other => others.push((slot, input, other)),
            }
        }
        MembershipLanes {
            groups,
            sigmoids,
            others,
            values: vec![0.0; len],
        }
    }

    /// Evaluates the first `count` slots (rounded up to whole groups) at the inputs `x` and
    /// returns all values; slots past those keep their last values. `x` holds one value per
    /// input the slots read (the rule base checks its length).
    pub(crate) fn eval(&mut self, x: &[f64], count: usize) -> &[f64] {
        let groups = count.div_ceil(LANES).min(self.groups.len());
        let len = groups * LANES;
        let (values, _) = self.values[..len].as_chunks_mut::<LANES>();
        exponentials(x, &self.groups[..groups], values);
        let values = &mut self.values[..len];
        for &slot in self.sigmoids.iter().filter(|&&slot| slot < len) {
            values[slot] = 1.0 / (1.0 + values[slot]);
        }
        for &(slot, input, mf) in self.others.iter().filter(|(slot, ..)| *slot < len) {
            values[slot] = mf.eval(x[input]);
        }
        &self.values
    }
}

/// exp(q d² + l d) of every slot, one group per SIMD register. The arguments stay in registers
/// between the two steps (a store of lanes read back as a vector would stall the forwarding).
#[multiversion(targets("x86_64+avx2"))]
fn exponentials(x: &[f64], groups: &[Group], out: &mut [[f64; LANES]]) {
    for (g, out) in groups.iter().zip(out) {
        let arg = |lane: usize| {
            let d = x[g.input[lane]] - g.centre[lane];
            (g.quadratic[lane] * d + g.linear[lane]) * d
        };
        let a = [arg(0), arg(1), arg(2), arg(3)];
        *out = [exp(a[0]), exp(a[1]), exp(a[2]), exp(a[3])];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slots() -> Vec<(usize, MembershipFunction)> {
        let triangle = MembershipFunction::Triangular {
            left: -0.1,
            peak: 0.0,
            right: 0.1,
        };
        vec![
            (0, MembershipFunction::sigmoid_paper(72.0, -0.02)),
            (1, MembershipFunction::gaussian_coefficient(0.02, 1100.0)),
            (0, triangle),
            (1, MembershipFunction::sigmoid_paper(-70.0, 0.05)),
            (0, MembershipFunction::gaussian_coefficient(0.0, 500.0)),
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
        for x in POINTS {
            let values = lanes.eval(&x, slots.len()).to_vec();
            assert_eq!(values.len(), 8);
            for (slot, (input, mf)) in slots.iter().enumerate() {
                let want = mf.eval(x[*input]);
                // The argument's own rounding, relative to it, grows with |ln μ|.
                let tolerance = 1e-12 * want;
                assert!(
                    (values[slot] - want).abs() <= tolerance,
                    "slot {slot} at {x:?}"
                );
            }
            assert_eq!(values[5..], [1.0; 3], "padding");
        }
    }

    #[test]
    fn simd_lanes_give_the_bits_of_the_scalar_formula() {
        // On a CPU with AVX2 `exponentials` runs its AVX2 version; `exp` here is baseline code.
        let slots = slots();
        let mut lanes = MembershipLanes::new(&slots);
        for x in POINTS {
            let got = lanes.eval(&x, slots.len()).to_vec();
            for (slot, (input, mf)) in slots.iter().enumerate() {
                let x = x[*input];
                let want = match *mf {
                    MembershipFunction::Gaussian { mean, sigma } => {
                        let d = x - mean;
                        exp((-(0.5 / (sigma * sigma)) * d + 0.0) * d)
                    }
                    MembershipFunction::Sigmoid { center, slope } => {
                        let d = x - center;
                        1.0 / (1.0 + exp((0.0 * d - slope) * d))
                    }
                    other => other.eval(x),
                };
                assert_eq!(got[slot].to_bits(), want.to_bits(), "slot {slot} at {x}");
            }
        }
    }

    #[test]
    fn a_prefix_leaves_the_rest_alone() {
        let g = MembershipFunction::gaussian_coefficient(0.0, 1.0);
        let mut lanes = MembershipLanes::new(&[(0, g); 6]);
        lanes.eval(&[1.0], 6);
        let values = lanes.eval(&[0.0], 4).to_vec();
        assert!(values[..4].iter().all(|&v| v == 1.0));
        assert_eq!(values[4..6], [g.eval(1.0); 2]);
        assert_eq!(values[6..], [1.0; 2], "padding");
    }
}
