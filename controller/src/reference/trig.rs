//! sin and cos of one phase together, for the periodic references. The method is fdlibm's
//! (as in musl and the `libm` crate): x = n·π/2 + y with y in [−π/4, π/4] (Cody-Waite, π/2 in
//! up to three parts, a round more only where the subtraction cancels), then odd and even
//! polynomials of degree 13 and 14 in y, and n mod 4 picks the signs.
//!
//! Why not `f64::sin_cos`: glibc's sincos saves and restores the rounding mode in every call,
//! about 19 ns here, a twentieth of a closed-loop step of `sbw sim`. This one takes both
//! values from one reduction in plain adds and multiplies, no fused ones, so its bits are the
//! same on every x86-64 CPU and in every process of a distributed run.
//!
//! Accuracy: within 1 ulp of a correctly rounded result for |x| < 2²⁰·π/2 (checked against
//! libm below); beyond that, and for non-finite x, it is `f64::sin_cos`.

/// 2/π, 53 bits.
const INV_PIO2: f64 = f64::from_bits(0x3fe4_5f30_6dc9_c883);
/// The first 33 bits of π/2: n·PIO2_1 is exact for |n| < 2²⁰.
const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
/// π/2 − PIO2_1.
const PIO2_1T: f64 = f64::from_bits(0x3dd0_b461_1a62_6331);
/// The next 33 bits of π/2.
const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
/// π/2 − PIO2_1 − PIO2_2.
const PIO2_2T: f64 = f64::from_bits(0x3ba3_198a_2e03_7073);
/// The next 33 bits of π/2.
const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e00_0000);
/// π/2 − PIO2_1 − PIO2_2 − PIO2_3.
const PIO2_3T: f64 = f64::from_bits(0x397b_839a_2520_49c1);
/// 1.5·2⁵²: adding it rounds an f64 of magnitude below 2⁵¹ to an integer.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
/// About 2²⁰·π/2: below it the reduction above is exact enough.
const MEDIUM: f64 = f64::from_bits(0x4139_21fb_0000_0000);

/// fdlibm's sine kernel on [−π/4, π/4] (its S1..S6, as bits): sin(x + y) for a tail
/// |y| ≤ ulp(x)/2, −0.16666666666666632, 0.00833333333332249, …
const S: [f64; 6] = [
    f64::from_bits(0xbfc5_5555_5555_5549),
    f64::from_bits(0x3f81_1111_1110_f8a6),
    f64::from_bits(0xbf2a_01a0_19c1_61d5),
    f64::from_bits(0x3ec7_1de3_57b1_fe7d),
    f64::from_bits(0xbe5a_e5e6_8a2b_9ceb),
    f64::from_bits(0x3de5_d93a_5acf_d57c),
];
/// fdlibm's cosine kernel on [−π/4, π/4] (its C1..C6): 0.0416666666666666, …
const C: [f64; 6] = [
    f64::from_bits(0x3fa5_5555_5555_554c),
    f64::from_bits(0xbf56_c16c_16c1_5177),
    f64::from_bits(0x3efa_01a0_19cb_1590),
    f64::from_bits(0xbe92_7e4f_809c_52ad),
    f64::from_bits(0x3e21_ee9e_bdb4_b1c4),
    f64::from_bits(0xbda8_fae9_be88_38d4),
];

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= MEDIUM {
        return x.sin_cos();
    }
    let (n, y0, y1) = rem_pio2(x);
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// x = n·π/2 + y0 + y1, |y0 + y1| ≤ π/4 (about), for |x| < MEDIUM.
#[inline(always)]
fn rem_pio2(x: f64) -> (i64, f64, f64) {
    let f = (x * INV_PIO2 + SHIFTER) - SHIFTER;
    let mut r = x - f * PIO2_1;
    let mut w = f * PIO2_1T;
    let mut y0 = r - w;
    let ex = exponent(x);
    // Cancellation: x is close to a multiple of π/2; take the next 33 bits of π/2.
    if ex - exponent(y0) > 16 {
        (r, w) = next_round(r, f, PIO2_2, PIO2_2T);
        y0 = r - w;
        if ex - exponent(y0) > 49 {
            (r, w) = next_round(r, f, PIO2_3, PIO2_3T);
            y0 = r - w;
        }
    }
    (f as i64, y0, (r - y0) - w)
}

/// One more Cody-Waite round: r − f·(part + tail) as a new (r, w) pair.
#[inline(always)]
fn next_round(t: f64, f: f64, part: f64, tail: f64) -> (f64, f64) {
    let w = f * part;
    let r = t - w;
    (r, f * tail - ((t - r) - w))
}

/// The biased exponent field of x.
#[inline(always)]
fn exponent(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64
}

/// sin(x + y) on [−π/4, π/4].
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S[1] + z * (S[2] + z * S[3]) + z * w * (S[4] + z * S[5]);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S[0])
}

/// cos(x + y) on [−π/4, π/4]; 1 − z/2 is split so that its rounding is carried.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C[0] + z * (C[1] + z * C[2])) + w * w * (C[3] + z * (C[4] + z * C[5]));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    fn close(x: f64) -> Result<(), String> {
        let (s, c) = sin_cos(x);
        let (ws, wc) = x.sin_cos();
        if ulps(s, ws) <= 1 && ulps(c, wc) <= 1 {
            Ok(())
        } else {
            Err(format!(
                "x = {x:e}: ({s:e}, {c:e}) against ({ws:e}, {wc:e})"
            ))
        }
    }

    #[test]
    fn within_one_ulp_of_libm_on_a_dense_sweep() {
        let mut x = -200.0f64;
        while x < 200.0 {
            close(x).unwrap();
            x += 0.000_731;
        }
    }

    #[test]
    fn near_the_multiples_of_half_pi_where_the_reduction_cancels() {
        for k in 1..5000i64 {
            let m = k as f64 * core::f64::consts::FRAC_PI_2;
            let mut x = m;
            for _ in 0..4 {
                close(x).unwrap();
                close(-x).unwrap();
                x = f64::from_bits(x.to_bits() + 1);
            }
            let below = f64::from_bits(m.to_bits() - 1);
            close(below).unwrap();
        }
    }

    #[test]
    fn edges_and_the_fallback() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(1e-300), (1e-300, 1.0));
        assert_eq!(sin_cos(5e-324), (5e-324, 1.0));
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        for x in [MEDIUM, -MEDIUM, 1e7, 1e300] {
            assert_eq!(sin_cos(x), x.sin_cos(), "{x}");
        }
        close(f64::from_bits(MEDIUM.to_bits() - 1)).unwrap();
    }

    proptest! {
        #[test]
        fn matches_libm_in_the_reduced_range(x in -1.6e6..1.6e6f64) {
            prop_assert!(close(x).is_ok(), "{}", close(x).unwrap_err());
        }

        #[test]
        fn matches_libm_on_small_arguments(x in -1.0..1.0f64, e in -40i32..0) {
            let x = x * 2f64.powi(e);
            prop_assert!(close(x).is_ok(), "{}", close(x).unwrap_err());
        }
    }
}
