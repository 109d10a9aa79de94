//! The Nussbaum-type gain of Eq. 35: N(ζ) = exp(ζ²) cos(πζ/2) (Definition 2, Eqs. 41-42).
//!
//! exp(ζ²) overflows f64 for |ζ| > √709.78 ≈ 26.64, and exp(ζ²)·cos(πζ/2) would then be
//! inf·0 = NaN near odd integers. Two documented limits keep everything finite:
//! - the controller clamps its state ζ to [−ζ_max, ζ_max] (configuration `zeta_max`, default 10,
//!   where exp(100) ≈ 2.7e43); a bounded ζ is what any implementation has to accept, the
//!   unbounded sweep of Lemma 2 is a proof device;
//! - [`nussbaum`] itself evaluates at most at |ζ| = [`ZETA_LIMIT`] (= 26, exp(676) ≈ 1e293), so it
//!   is finite for every input, including ±inf (NaN maps to 0 rather than propagating).

/// Largest |ζ| at which [`nussbaum`] is evaluated; larger arguments are clamped to it.
pub const ZETA_LIMIT: f64 = 26.0;

/// N(ζ) = exp(ζ²) cos(πζ/2), with ζ clamped to ±[`ZETA_LIMIT`]. Finite for every input.
#[inline]
pub fn nussbaum(zeta: f64) -> f64 {
    if zeta.is_nan() {
        return 0.0;
    }
    let z = zeta.clamp(-ZETA_LIMIT, ZETA_LIMIT);
    (z * z).exp() * (core::f64::consts::FRAC_PI_2 * z).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn known_values() {
        assert_eq!(nussbaum(0.0), 1.0);
        // cos(π/2 · 1) = 0 (to rounding), cos(π) = −1.
        assert!(nussbaum(1.0).abs() < 1e-15);
        assert!((nussbaum(2.0) + 4f64.exp()).abs() < 1e-12 * 4f64.exp());
        assert!(
            (nussbaum(0.5) - 0.25f64.exp() * (std::f64::consts::FRAC_PI_4).cos()).abs() < 1e-15
        );
    }

    #[test]
    fn huge_arguments_do_not_overflow() {
        for z in [26.5, 27.0, 100.0, 1e6, f64::MAX, f64::INFINITY] {
            assert!(nussbaum(z).is_finite(), "{z}");
            assert!(nussbaum(-z).is_finite(), "{z}");
        }
        assert_eq!(nussbaum(f64::NAN), 0.0);
        // 26 is even: cos(13π) = −1, so N saturates at −exp(676).
        assert!(nussbaum(1e9) < -1e290);
    }

    #[test]
    fn sign_changes_make_it_a_nussbaum_function() {
        // The running mean (1/s)∫₀ˢ N swings to ever larger positive and negative values
        // (Eqs. 41-42), checked on the sampled integral up to s = 8.
        let h = 1e-4;
        let (mut integral, mut max_mean, mut min_mean) = (0.0, f64::MIN, f64::MAX);
        let mut s = 0.0;
        while s < 8.0 {
            integral += h * nussbaum(s + 0.5 * h);
            s += h;
            if s > 1.0 {
                max_mean = max_mean.max(integral / s);
                min_mean = min_mean.min(integral / s);
            }
        }
        assert!(max_mean > 1e20 && min_mean < -1e15, "{max_mean} {min_mean}");
    }

    proptest! {
        #[test]
        fn even_and_finite(z in -1e3..1e3f64) {
            let (a, b) = (nussbaum(z), nussbaum(-z));
            prop_assert!(a.is_finite());
            prop_assert_eq!(a, b);
        }
    }
}
