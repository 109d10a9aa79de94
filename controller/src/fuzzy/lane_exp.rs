//! exp(x) in branch-free steps, so that a loop over many arguments compiles to SIMD lanes (the
//! exponentials of a rule base's membership functions, taken side by side instead of one libm
//! call each). The method is the classic one:
//! - x = n ln2 + r with n = round(x / ln2) and |r| ≤ ln2/2 (ln2 split in two, Cody-Waite);
//! - exp(r) = 1 + r + r²P₉(r), P₉ fitted at Chebyshev nodes (error below 2e-17), Estrin's scheme;
//! - exp(x) = exp(r) 2^(n − n/2) 2^(n/2), two scalings so that subnormal results stay exact.
//!
//! Accuracy: within 1 ulp of a correctly rounded exp wherever the result is normal (checked
//! against libm below). Every operation is a plain IEEE add or multiply, never fused, so code
//! compiled for AVX2 and for SSE2 gives the same bits: a run is reproducible on any x86-64 CPU.

/// Above this exp(x) overflows to +∞.
const MAX_ARG: f64 = 709.782_712_893_384;
/// Below this exp(x) underflows to 0.
const MIN_ARG: f64 = -745.133_219_101_941_1;
/// 1.5·2⁵²: adding it rounds an f64 of magnitude below 2⁵¹ to an integer.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
/// 2⁵² + 1023: adding it puts the biased exponent of 2ⁿ in the low mantissa bits.
const EXP_BIAS: f64 = 4_503_599_627_371_519.0;
/// ln 2 with 20 significant bits, so that n·LN2_HI is exact for |n| < 2¹¹.
const LN2_HI: f64 = 0.693_145_751_953_125;
/// ln 2 − LN2_HI.
const LN2_LO: f64 = 1.428_606_820_309_417_3e-6;
/// P₉ ≈ (eʳ − 1 − r)/r² on |r| ≤ ln2/2: interpolated at the 10 Chebyshev nodes of that
/// interval (in 60-digit arithmetic, then rounded; `controller/tools/lane_exp_tail.py` computes
/// them). The error of 1 + r + r²P₉(r), coefficient rounding included, is below 2e-17 relative
/// (a tenth of an ulp); Taylor needs degree 13 for the same.
const TAIL: [f64; 10] = [
    0.500_000_000_000_000_1,
    0.166_666_666_666_666_69,
    0.041_666_666_666_624_13,
    0.008_333_333_333_330_062,
    0.001_388_888_891_721_371_7,
    0.000_198_412_698_630_536_18,
    2.480_152_129_595_437_6e-5,
    2.755_726_845_999_706_4e-6,
    2.762_008_844_540_974_6e-7,
    2.510_038_549_551_032e-8,
];

/// exp(x) in branch-free steps, so that a loop over it compiles to SIMD.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    let xc = x.clamp(MIN_ARG, MAX_ARG);
    let n = (xc * core::f64::consts::LOG2_E + SHIFTER) - SHIFTER;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let half = (n * 0.5 + SHIFTER) - SHIFTER;
    let scaled = (1.0 + (r + r * r * tail(r))) * pow2(half) * pow2(n - half);
    let y = if x > MAX_ARG { f64::INFINITY } else { scaled };
    if x < MIN_ARG { 0.0 } else { y }
}

/// P₉(r) ≈ (exp(r) − 1 − r) / r², Estrin's scheme.
#[inline(always)]
fn tail(r: f64) -> f64 {
    let c = &TAIL;
    let r2 = r * r;
    let r4 = r2 * r2;
    let p01 = c[0] + c[1] * r;
    let p23 = c[2] + c[3] * r;
    let p45 = c[4] + c[5] * r;
    let p67 = c[6] + c[7] * r;
    let p89 = c[8] + c[9] * r;
    let low = p01 + p23 * r2;
    let mid = p45 + p67 * r2;
    low + (mid + p89 * r4) * r4
}

/// 2ⁿ for an integer-valued n in [−1022, 1023], by building its bits.
#[inline(always)]
fn pow2(n: f64) -> f64 {
    f64::from_bits((n + EXP_BIAS).to_bits() << 52)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn within_one_ulp_of_libm_on_a_dense_sweep() {
        let mut x = -745.0f64;
        let mut worst = (0, 0.0);
        while x < 709.7 {
            let want = x.exp();
            if want >= f64::MIN_POSITIVE {
                let got = exp(x);
                let u = ulps(got, want);
                if u > worst.0 {
                    worst = (u, x);
                }
            }
            x += 0.001_37;
        }
        assert!(worst.0 <= 1, "{} ulp at {}", worst.0, worst.1);
    }

    #[test]
    fn edges() {
        assert_eq!(exp(0.0), 1.0);
        assert!(ulps(exp(1.0), core::f64::consts::E) <= 1);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        // Near the ends of the range: the largest finite result and a subnormal one.
        assert!(ulps(exp(709.7), 709.7f64.exp()) <= 1);
        assert!((exp(-740.0) - (-740.0f64).exp()).abs() <= 5e-324);
    }

    proptest! {
        #[test]
        fn matches_libm(x in -700.0..700.0f64) {
            prop_assert!(ulps(exp(x), x.exp()) <= 1);
        }
    }
}
