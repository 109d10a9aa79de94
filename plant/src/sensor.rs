//! The angle sensor: bias, seeded Gaussian noise, quantisation, and sample-and-hold at its rate.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, finite, non_negative, positive};

/// Sensor model. The reading is `Q(δ_f + bias + n)`, n ~ N(0, noise_std²) drawn from a ChaCha8
/// stream seeded with `seed` (reproducible across runs and platforms), Q rounding to the nearest
/// multiple of `quantization`. The default is the ideal sensor of Section 5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Standard deviation of the additive Gaussian noise (rad). Default 0.
    pub noise_std: f64,
    /// Quantisation step (rad); 0 means none. Default 0.
    pub quantization: f64,
    /// Constant offset added to the angle (rad). Default 0.
    pub bias: f64,
    /// Sampling rate (Hz). The sensor samples at t = m / rate and holds the value in between; a
    /// sample instant is served at the first control-period boundary at or after it. Default:
    /// none, a new sample at every plant step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub update_rate: Option<f64>,
    /// Seed of the noise stream. Default 0.
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            noise_std: 0.0,
            quantization: 0.0,
            bias: 0.0,
            update_rate: None,
            seed: 0,
        }
    }
}

impl SensorConfig {
    /// Rejects negative noise or quantisation, a non-positive rate and non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        non_negative(&format!("{field}.noise_std"), self.noise_std)?;
        non_negative(&format!("{field}.quantization"), self.quantization)?;
        finite(&format!("{field}.bias"), self.bias)?;
        if let Some(r) = self.update_rate {
            positive(&format!("{field}.update_rate"), r)?;
        }
        Ok(())
    }

    /// True for the default: no noise, bias, quantisation or rate limit.
    pub fn is_ideal(&self) -> bool {
        self.noise_std == 0.0
            && self.quantization == 0.0
            && self.bias == 0.0
            && self.update_rate.is_none()
    }
}

/// A running sensor (state: noise stream, held reading, next sample instant).
#[derive(Debug, Clone)]
pub struct Sensor {
    config: SensorConfig,
    period: Option<f64>,
    rng: ChaCha8Rng,
    next_index: u64,
    reading: f64,
}

impl Sensor {
    /// A sensor that has taken its first sample of `angle` at t = 0. `config` must be valid.
    pub fn new(config: SensorConfig, angle: f64) -> Self {
        let mut s = Self {
            config,
            period: config.update_rate.map(|r| 1.0 / r),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            next_index: 0,
            reading: 0.0,
        };
        s.reset(angle);
        s
    }

    /// Restarts the noise stream and samples `angle` as at t = 0.
    pub fn reset(&mut self, angle: f64) {
        self.rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        self.sample(angle);
        self.next_index = 1;
    }

    /// The held reading.
    #[inline]
    pub fn reading(&self) -> f64 {
        self.reading
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// Called at the end of each plant step at time `t` with the true angle.
    #[inline]
    pub fn update(&mut self, t: f64, angle: f64) {
        match self.period {
            None => self.sample(angle),
            Some(p) => {
                // Relative slack so a sample instant on the step grid is not missed by rounding.
                let t_eff = t + 1e-9 * p;
                if t_eff >= self.next_index as f64 * p {
                    self.sample(angle);
                    self.next_index = (t_eff / p).floor() as u64 + 1;
                }
            }
        }
    }

    #[inline]
    fn sample(&mut self, angle: f64) {
        let c = &self.config;
        let noise = if c.noise_std > 0.0 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            c.noise_std * n
        } else {
            0.0
        };
        let raw = angle + c.bias + noise;
        self.reading = if c.quantization > 0.0 {
            (raw / c.quantization).round() * c.quantization
        } else {
            raw
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_sensor_reads_the_angle() {
        let mut s = Sensor::new(SensorConfig::default(), 0.25);
        assert_eq!(s.reading(), 0.25);
        s.update(1e-4, -0.125);
        assert_eq!(s.reading(), -0.125);
    }

    #[test]
    fn quantisation_and_bias() {
        let c = SensorConfig {
            quantization: 0.01,
            bias: 0.002,
            ..Default::default()
        };
        let s = Sensor::new(c, 0.1234);
        assert!((s.reading() - 0.13).abs() < 1e-12, "{}", s.reading());
    }

    #[test]
    fn noise_is_reproducible_and_has_the_stated_spread() {
        let c = SensorConfig {
            noise_std: 0.01,
            seed: 7,
            ..Default::default()
        };
        let run = |c: SensorConfig| {
            let mut s = Sensor::new(c, 0.0);
            (0..20_000)
                .map(|i| {
                    s.update(i as f64 * 1e-4, 0.0);
                    s.reading()
                })
                .collect::<Vec<_>>()
        };
        let a = run(c);
        assert_eq!(a, run(c));
        assert_ne!(a, run(SensorConfig { seed: 8, ..c }));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let sd = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        assert!(mean.abs() < 3e-4, "mean {mean}");
        assert!((sd - 0.01).abs() < 3e-4, "sd {sd}");
    }

    #[test]
    fn sample_and_hold_at_the_update_rate() {
        // 1 kHz sensor, 0.1 ms steps: a new value every 10 steps, held in between.
        let c = SensorConfig {
            update_rate: Some(1000.0),
            ..Default::default()
        };
        let mut s = Sensor::new(c, 0.0);
        let mut changes = Vec::new();
        let mut last = s.reading();
        for k in 1..=100u32 {
            let t = f64::from(k) * 1e-4;
            s.update(t, t);
            if s.reading() != last {
                changes.push(k);
                last = s.reading();
            }
        }
        assert_eq!(changes, (1..=10).map(|m| 10 * m).collect::<Vec<_>>());
        assert!((s.reading() - 0.01).abs() < 1e-15);
    }

    #[test]
    fn validation() {
        let c = SensorConfig {
            noise_std: -1.0,
            ..Default::default()
        };
        assert_eq!(
            c.validate("sensor").unwrap_err().to_string(),
            "sensor.noise_std = -1: must not be negative"
        );
        let c = SensorConfig {
            update_rate: Some(0.0),
            ..Default::default()
        };
        assert!(c.validate("sensor").is_err());
        assert!(SensorConfig::default().is_ideal());
    }
}
