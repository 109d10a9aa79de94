//! The parts of the control law that the sampled controller and the continuous-time reference
//! share: the fuzzy estimate ½Θᵀ(ξ_l + ξ_r) (Eq. 24), τ_c (Eq. 26), the robust term's pieces
//! (Eq. 35), the dead-zone gate (Remark 3) and the gains of the adaptive laws.

use sbw_config::FieldError;

use super::config::{Ait2flsConfig, ConfigError};
use crate::design::DesignReport;
use crate::fuzzy::TskFls;

/// The parts of the law shared by the sampled controller and the continuous-time reference.
#[derive(Debug, Clone)]
pub(crate) struct Law {
    pub(crate) kc: [f64; 2],
    pub(crate) ko: [f64; 2],
    pub(crate) ko_p1: [f64; 2],
    pub(crate) inv_g: f64,
    pub(crate) half_gamma1: f64,
    pub(crate) gamma2: f64,
    pub(crate) gamma3: f64,
    pub(crate) epsilon: f64,
    pub(crate) bound: f64,
    pub(crate) zeta_max: f64,
    pub(crate) fls: TskFls,
    /// ξ_l + ξ_r of the last fuzzy evaluation (original rule order).
    pub(crate) xi_sum: Vec<f64>,
}

/// Robust-term pieces at one instant.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Robust {
    /// ỹϖ̂²/(ϖ̂|ỹ| + σ²).
    pub(crate) adaptive: f64,
    /// KoᵀP1ê.
    pub(crate) linear: f64,
}

impl Law {
    pub(crate) fn new(config: &Ait2flsConfig, report: &DesignReport) -> Result<Self, ConfigError> {
        let fls = TskFls::new(&config.rule_base, config.type_reducer, config.fuzzy_type)?;
        if config.theta0.len() != fls.rules() {
            return Err(FieldError::without_value(
                "theta0",
                format!(
                    "has {} entries but the rule base has {} rules",
                    config.theta0.len(),
                    fls.rules()
                ),
            )
            .into());
        }
        let m = fls.rules();
        Ok(Law {
            kc: config.kc,
            ko: config.ko,
            ko_p1: [report.ko_p1[0], report.ko_p1[1]],
            inv_g: 1.0 / config.g,
            half_gamma1: 0.5 * config.gamma1,
            gamma2: config.gamma2,
            gamma3: config.gamma3,
            epsilon: config.epsilon,
            bound: config.projection_bound,
            zeta_max: config.zeta_max,
            fls,
            xi_sum: vec![0.0; m],
        })
    }

    /// Evaluates the fuzzy system at ê, fills `xi_sum`; returns false if it could not (only
    /// on non-finite ê, which the callers prevent), leaving ξ = 0.
    #[inline]
    pub(crate) fn fuzzy(&mut self, e_hat: [f64; 2], theta: &[f64]) -> bool {
        match self.fls.eval(&e_hat, theta) {
            Ok(_) => {
                let (l, r) = (self.fls.xi_l(), self.fls.xi_r());
                for i in 0..self.xi_sum.len() {
                    self.xi_sum[i] = l[i] + r[i];
                }
                true
            }
            Err(_) => {
                self.xi_sum.fill(0.0);
                false
            }
        }
    }

    /// ½Θᵀ(ξ_l + ξ_r) with the last ξ.
    #[inline]
    pub(crate) fn tau_hat(&self, theta: &[f64]) -> f64 {
        0.5 * theta
            .iter()
            .zip(&self.xi_sum)
            .map(|(t, x)| t * x)
            .sum::<f64>()
    }

    #[inline]
    pub(crate) fn robust(&self, y: f64, e_hat: [f64; 2], varpi: f64, sigma: f64) -> Robust {
        let den = varpi * y.abs() + sigma * sigma;
        // ϖ̂ = 0 and σ = 0 together: the term's limit is 0 (ϖ̂ → 0 first).
        let adaptive = if den > 0.0 {
            y * varpi * varpi / den
        } else {
            0.0
        };
        Robust {
            adaptive,
            linear: self.ko_p1[0] * e_hat[0] + self.ko_p1[1] * e_hat[1],
        }
    }

    #[inline]
    pub(crate) fn gate(&self, e: f64) -> bool {
        e.abs() >= self.epsilon
    }

    /// τ_c of Eq. 26.
    #[inline]
    pub(crate) fn tau_c(&self, ddot_d: f64, e_hat: [f64; 2], tau_hat: f64) -> f64 {
        (ddot_d - self.kc[0] * e_hat[0] - self.kc[1] * e_hat[1] - tau_hat) * self.inv_g
    }
}
