//! Sample indices and times on the wire: the 32-bit header sequence counter extended to the
//! sample index k, and t_k as the header's `sim_time_ns`.

/// Simulation time t (s) as the header's `sim_time_ns`.
#[inline]
pub fn sim_ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// Extends a wrapping u32 sequence counter to u64 (the sample index k), given the last index.
#[inline]
pub fn extend_sequence(last: Option<u64>, seq: u32) -> u64 {
    match last {
        None => u64::from(seq),
        Some(prev) => {
            let delta = seq.wrapping_sub(prev as u32);
            // Counters only move forward in a run; a "backward" jump is a wrap of a new source.
            prev.wrapping_add(u64::from(delta))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sequence_extension_wraps() {
        assert_eq!(extend_sequence(None, 5), 5);
        assert_eq!(extend_sequence(Some(5), 6), 6);
        assert_eq!(extend_sequence(Some(u64::from(u32::MAX)), 0), 1 << 32);
        assert_eq!(extend_sequence(Some((1 << 32) + 3), 10), (1 << 32) + 10);
    }

    proptest! {
        #[test]
        fn sequence_extension_follows_increments(start in 0u64..(1 << 40), steps in proptest::collection::vec(1u64..1000, 1..50)) {
            let mut k = start;
            let mut last = Some(start);
            for s in steps {
                k += s;
                let got = extend_sequence(last, k as u32);
                prop_assert_eq!(got, k);
                last = Some(got);
            }
        }
    }

    #[test]
    fn sim_time_in_ns() {
        assert_eq!(sim_ns(0.0), 0);
        assert_eq!(sim_ns(1e-4), 100_000);
        assert_eq!(sim_ns(180.0), 180_000_000_000);
    }
}
