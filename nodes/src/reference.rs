//! The reference δ_d, δ̇_d, δ̈_d as the laws take it ([`Reference`]) and as it crosses the bus
//! ([`ReferenceSample`]).

use sbw_controller::Reference;
use sbw_schemas::ReferenceSample;

/// `r` as the ReferenceSample the rig side publishes.
#[inline]
pub fn to_wire(r: &Reference) -> ReferenceSample {
    ReferenceSample {
        delta_d: r.delta_d,
        delta_d_dot: r.delta_d_dot,
        delta_d_ddot: r.delta_d_ddot,
    }
}

/// A received ReferenceSample as the law's input.
#[inline]
pub fn from_wire(r: &ReferenceSample) -> Reference {
    Reference {
        delta_d: r.delta_d,
        delta_d_dot: r.delta_d_dot,
        delta_d_ddot: r.delta_d_ddot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reference_crosses_the_bus_unchanged() {
        let r = Reference {
            delta_d: 0.3,
            delta_d_dot: -0.12,
            delta_d_ddot: f64::MIN_POSITIVE,
        };
        assert_eq!(from_wire(&to_wire(&r)), r);
    }
}
