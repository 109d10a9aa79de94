//! Savitzky-Golay smoothing: a local quadratic fitted over 2m + 1 samples gives the angle, its
//! rate and its acceleration at the window's centre without differencing the noise.

/// The quadratic Savitzky-Golay filter of half-width m.
#[derive(Debug, Clone, PartialEq)]
pub struct SavitzkyGolay {
    m: usize,
    value: Vec<f64>,
    slope: Vec<f64>,
    curvature: Vec<f64>,
}

/// One smoothed sample: value, first and second derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothed {
    /// The fitted value at the centre.
    pub value: f64,
    /// Its first derivative (per second).
    pub rate: f64,
    /// Its second derivative (per second²).
    pub acceleration: f64,
}

impl SavitzkyGolay {
    /// The filter of half-width `m` ≥ 2 (window 2m + 1).
    pub fn new(m: usize) -> Self {
        let m = m.max(2);
        let offsets: Vec<f64> = (0..=2 * m).map(|i| i as f64 - m as f64).collect();
        let s2: f64 = offsets.iter().map(|i| i * i).sum();
        let n = offsets.len() as f64;
        let mean2 = s2 / n;
        let s4c: f64 = offsets.iter().map(|i| (i * i - mean2).powi(2)).sum();
        // Quadratic fit y ≈ c0 + c1 i + c2 i²: c1 = Σ i y / Σ i², c2 = Σ (i² − ī²) y / Σ (i² − ī²)²,
        // and the centre value c0 = ȳ − c2 ī².
        let curvature: Vec<f64> = offsets.iter().map(|i| (i * i - mean2) / s4c).collect();
        let value = curvature.iter().map(|c| 1.0 / n - mean2 * c).collect();
        let slope = offsets.iter().map(|i| i / s2).collect();
        Self {
            m,
            value,
            slope,
            curvature,
        }
    }

    /// The half-width m.
    pub fn half_width(&self) -> usize {
        self.m
    }

    /// The smoothed sample at index `k` of `y` (sampled every `ts`), `None` where the window leaves
    /// the data or holds a non-finite sample.
    pub fn at(&self, y: &[f64], k: usize, ts: f64) -> Option<Smoothed> {
        let w = y.get(k.checked_sub(self.m)?..=k + self.m)?;
        let (mut c0, mut c1, mut c2) = (0.0, 0.0, 0.0);
        for (i, &v) in w.iter().enumerate() {
            if !v.is_finite() {
                return None;
            }
            c0 += self.value[i] * v;
            c1 += self.slope[i] * v;
            c2 += self.curvature[i] * v;
        }
        Some(Smoothed {
            value: c0,
            rate: c1 / ts,
            acceleration: 2.0 * c2 / (ts * ts),
        })
    }

    /// The weight of the centre sample in the smoothed value.
    pub fn centre_weight(&self) -> f64 {
        self.value[self.m]
    }

    /// Standard deviation of the rate estimate for white noise of std `sigma` sampled every `ts`.
    pub fn rate_noise(&self, sigma: f64, ts: f64) -> f64 {
        sigma * self.slope.iter().map(|w| w * w).sum::<f64>().sqrt() / ts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// A quadratic is reproduced exactly, with its derivatives.
        #[test]
        fn quadratics_are_exact(a in -5.0..5.0f64, b in -5.0..5.0f64, c in -5.0..5.0f64, m in 2usize..30) {
            let ts = 1e-3;
            let y: Vec<f64> = (0..200).map(|k| { let t = k as f64 * ts; a + b * t + c * t * t }).collect();
            let sg = SavitzkyGolay::new(m);
            let k = 100;
            let t = k as f64 * ts;
            let s = sg.at(&y, k, ts).unwrap();
            prop_assert!((s.value - (a + b * t + c * t * t)).abs() < 1e-9);
            prop_assert!((s.rate - (b + 2.0 * c * t)).abs() < 1e-6);
            prop_assert!((s.acceleration - 2.0 * c).abs() < 1e-3);
        }
    }

    #[test]
    fn no_estimate_off_the_edges_or_over_a_gap() {
        let sg = SavitzkyGolay::new(3);
        let mut y = vec![0.0; 20];
        assert!(sg.at(&y, 2, 1e-3).is_none());
        assert!(sg.at(&y, 17, 1e-3).is_none());
        assert!(sg.at(&y, 10, 1e-3).is_some());
        y[12] = f64::NAN;
        assert!(sg.at(&y, 10, 1e-3).is_none());
    }
}
