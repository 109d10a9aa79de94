//! The angle sensor's noise and quantisation, read from the recorded angles.

use serde::{Deserialize, Serialize};

use crate::smooth::SavitzkyGolay;

/// What the record says of its sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorEstimate {
    /// Standard deviation of the white noise on the angle (rad).
    pub noise_std: f64,
    /// Quantisation step (rad); 0 when the readings lie on no grid.
    pub quantization: f64,
}

/// The noise seen through a short smoother: y − ŷ of a local quadratic over 11 samples, scaled
/// by the fraction of white-noise variance such a residual keeps. Motion left in the window
/// (curvature beyond quadratic) inflates it a little; quantisation shows as q/√12.
pub fn quick_noise(y: &[f64]) -> f64 {
    let sg = SavitzkyGolay::new(5);
    let keep = 1.0 - sg.centre_weight();
    let (mut sum, mut n) = (0.0, 0usize);
    for k in 0..y.len() {
        if let Some(s) = sg.at(y, k, 1.0) {
            sum += (y[k] - s.value).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    (sum / n as f64 / keep).sqrt()
}

/// The step q of the grid the readings lie on: the smallest gap between distinct readings, if
/// (nearly) every reading is on the grid of that step through the lowest one and some readings
/// repeat (a quantised signal revisits its levels; continuous noise never does). 0 otherwise.
pub fn quantization(y: &[f64]) -> f64 {
    let mut v: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    v.dedup();
    if v.len() < 2 || v.len() == n {
        return 0.0;
    }
    let q = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !q.is_finite() {
        return 0.0;
    }
    let lowest = v[0];
    let on_grid = v
        .iter()
        .filter(|x| {
            let r = (*x - lowest) / q;
            (r - r.round()).abs() < 1e-3
        })
        .count();
    if on_grid * 100 >= v.len() * 99 {
        q
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rounded_signal_shows_its_step() {
        let q = 1.83e-5;
        let y: Vec<f64> = (0..5000)
            .map(|k| ((k as f64 * 1e-3).sin() * 0.01 / q).round() * q)
            .collect();
        let got = quantization(&y);
        assert!((got - q).abs() < 1e-12, "{got}");
        let smooth: Vec<f64> = (0..5000).map(|k| (k as f64 * 1e-3).sin() * 0.01).collect();
        assert_eq!(quantization(&smooth), 0.0);
    }

    #[test]
    fn white_noise_is_measured_through_the_motion() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let n = Normal::new(0.0, 2e-3).unwrap();
        let y: Vec<f64> = (0..20_000)
            .map(|k| 0.3 * (0.4 * k as f64 * 1e-3).sin() + n.sample(&mut rng))
            .collect();
        let s = quick_noise(&y);
        assert!((s / 2e-3 - 1.0).abs() < 0.05, "{s}");
    }
}
