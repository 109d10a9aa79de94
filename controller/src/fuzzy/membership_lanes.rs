//! The membership functions of a rule base laid out for evaluation side by side.
//!
//! A Gaussian exp(−k(x − m)²) and a sigmoid 1/(1 + exp(−s(x − c))) are both exp(q d² + l d)
//! with d = x − centre (q = −k, l = 0, or q = 0, l = −s), the sigmoid finished by 1/(1 + ·).
//! So every such function of a step is one slot of a few flat arrays: the arguments are formed
//! in one loop, the exponentials taken in one batch ([`exp_in_place`]), the sigmoids finished
//! in a third loop. Other shapes (triangles, trapezoids, Gaussians over an uncertain mean) are
//! evaluated on their own afterwards. The arithmetic of each slot is that of
//! [`MembershipFunction::eval`] with k = 1/(2σ²) precomputed, so values agree to rounding.

use super::batch_exp::{LANES, exp_in_place};
use super::membership::MembershipFunction;

/// Slots of membership functions over the inputs of a rule base, and their values at the last
/// evaluation. Empty slots and those past the given ones (the padding to whole lanes) evaluate
/// to 1.
#[derive(Clone, Debug)]
pub(crate) struct MembershipLanes {
    /// Input whose value slot i reads.
    input: Vec<usize>,
    centre: Vec<f64>,
    quadratic: Vec<f64>,
    linear: Vec<f64>,
    /// Slots holding a sigmoid, finished by 1/(1 + ·).
    sigmoids: Vec<usize>,
    /// Slots evaluated by [`MembershipFunction::eval`] instead.
    others: Vec<(usize, MembershipFunction)>,
    values: Vec<f64>,
}

impl MembershipLanes {
    /// Slots for `functions` (input index, function, or `None` for an empty slot), in order,
    /// padded to whole lanes.
    pub(crate) fn new(functions: &[Option<(usize, MembershipFunction)>]) -> Self {
        let len = functions.len().next_multiple_of(LANES);
        let pad_input = functions.iter().flatten().next().map_or(0, |f| f.0);
        let mut lanes = MembershipLanes {
            input: vec![pad_input; len],
            centre: vec![0.0; len],
            quadratic: vec![0.0; len],
            linear: vec![0.0; len],
            sigmoids: Vec::new(),
            others: Vec::new(),
            values: vec![0.0; len],
        };
        for (slot, &(input, mf)) in functions
            .iter()
            .enumerate()
            .filter_map(|(slot, f)| Some((slot, f.as_ref()?)))
        {
            lanes.input[slot] = input;
            match mf {
                MembershipFunction::Gaussian { mean, sigma } => {
                    lanes.centre[slot] = mean;
                    lanes.quadratic[slot] = -(0.5 / (sigma * sigma));
                }
                MembershipFunction::Sigmoid { center, slope } => {
                    lanes.centre[slot] = center;
                    lanes.linear[slot] = -slope;
                    lanes.sigmoids.push(slot);
                }
                other => lanes.others.push((slot, other)),
            }
        }
        lanes
    }

    /// Evaluates the first `count` slots (rounded up to whole lanes) at the inputs `x` and
    /// returns all values; slots past those keep their last values. `x` holds one value per
    /// input the slots read (the rule base checks its length).
    pub(crate) fn eval(&mut self, x: &[f64], count: usize) -> &[f64] {
        let len = count.next_multiple_of(LANES).min(self.values.len());
        let values = &mut self.values[..len];
        for (v, &i) in values.iter_mut().zip(&self.input) {
            *v = x[i];
        }
        for (((v, &c), &q), &l) in values
            .iter_mut()
            .zip(&self.centre)
            .zip(&self.quadratic)
            .zip(&self.linear)
        {
            let d = *v - c;
            *v = (q * d + l) * d;
        }
        exp_in_place(values);
        for &slot in self.sigmoids.iter().filter(|&&slot| slot < len) {
            values[slot] = 1.0 / (1.0 + values[slot]);
        }
        for &(slot, mf) in self.others.iter().filter(|(slot, _)| *slot < len) {
            values[slot] = mf.eval(x[self.input[slot]]);
        }
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shape_matches_its_own_eval() {
        let functions = [
            (0, MembershipFunction::sigmoid_paper(72.0, -0.02)),
            (1, MembershipFunction::gaussian_coefficient(0.02, 1100.0)),
            (
                0,
                MembershipFunction::Triangular {
                    left: -0.1,
                    peak: 0.0,
                    right: 0.1,
                },
            ),
            (1, MembershipFunction::sigmoid_paper(-70.0, 0.05)),
            (0, MembershipFunction::gaussian_coefficient(0.0, 500.0)),
        ];
        let slots = functions.map(Some);
        let mut lanes = MembershipLanes::new(&slots);
        for x in [
            [-0.3, 0.2],
            [-0.02, 0.0],
            [0.013, -0.05],
            [1.5, -20.0],
            [0.0, 0.0],
        ] {
            let values = lanes.eval(&x, functions.len()).to_vec();
            assert_eq!(values.len(), 8);
            for (slot, (input, mf)) in functions.iter().enumerate() {
                let want = mf.eval(x[*input]);
                // The argument's own rounding, relative to it, grows with |ln μ|.
                let tolerance = 1e-12 * want;
                assert!(
                    (values[slot] - want).abs() <= tolerance,
                    "slot {slot} at {x:?}"
                );
            }
            assert!(values[5..].iter().all(|&v| v == 1.0), "padding");
        }
    }

    #[test]
    fn a_prefix_leaves_the_rest_alone() {
        let g = MembershipFunction::gaussian_coefficient(0.0, 1.0);
        let mut lanes = MembershipLanes::new(&[
            Some((0, g)),
            None,
            Some((0, g)),
            None,
            Some((0, g)),
            Some((0, g)),
        ]);
        lanes.eval(&[1.0], 6);
        let values = lanes.eval(&[0.0], 4).to_vec();
        assert!(values[..4].iter().all(|&v| v == 1.0));
        assert_eq!(values[4..6], [g.eval(1.0); 2]);
        assert_eq!(values[6..], [1.0; 2], "padding");
    }
}
