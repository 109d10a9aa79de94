//! exp(x) in branch-free steps, so that a loop over many arguments compiles to SIMD lanes (the
//! exponentials of a rule base's membership functions, taken side by side instead of one libm
//! call each). The method is the classic one:
//! - x = n ln2 + r with n = round(x / ln2) and |r| ≤ ln2/2 (ln2 split in two, Cody-Waite);
//! - exp(r) by its Taylor polynomial to r¹³ (truncation below 5e-18), Estrin's scheme;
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
/// 1/k! for k = 2..=13.
const INV_FACTORIAL: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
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

/// (exp(r) − 1 − r) / r² to the r¹³ term, Estrin's scheme.
#[inline(always)]
fn tail(r: f64) -> f64 {
    let c = &INV_FACTORIAL;
    let r2 = r * r;
    let r4 = r2 * r2;
    let p01 = c[0] + c[1] * r;
    let p23 = c[2] + c[3] * r;
    let p45 = c[4] + c[5] * r;
    let p67 = c[6] + c[7] * r;
    let p89 = c[8] + c[9] * r;
    let p1011 = c[10] + c[11] * r;
    let low = p01 + p23 * r2;
    let mid = p45 + p67 * r2;
    let high = p89 + p1011 * r2;
    low + (mid + high * r4) * r4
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
