//! The continuous-time AIT2FLSC / AT1FLSC law as an ODE right-hand side, for reference runs:
//! integrate it jointly with the plant (e.g. RK4 at 1e-5 s) to get the closed loop the paper's
//! equations describe, with no sampling and no hold.

use super::config::{Ait2flsConfig, ConfigError};
use super::law::Law;
use crate::design::{self, DesignReport};
use crate::nussbaum::nussbaum;
use crate::observer::ErrorObserver;

/// Index of ê1 in the state vector; ê2, ζ, ϖ̂, σ follow, then Θ.
pub const E_HAT: usize = 0;
/// Index of ζ.
pub const ZETA: usize = 2;
/// Index of ϖ̂.
pub const VARPI: usize = 3;
/// Index of σ.
pub const SIGMA: usize = 4;
/// Index of Θ_1.
pub const THETA: usize = 5;

/// Outputs of one right-hand-side evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContinuousOutput {
    /// τ_sm = τ_c + τ_r.
    pub tau_sm: f64,
    /// τ_c.
    pub tau_c: f64,
    /// τ_r.
    pub tau_r: f64,
    /// τ̂_Δfric.
    pub tau_hat: f64,
    /// ỹ.
    pub y_tilde: f64,
}

/// Continuous-time AIT2FLSC / AT1FLSC: state x = [ê1, ê2, ζ, ϖ̂, σ, Θ…].
#[derive(Debug, Clone)]
pub struct ContinuousAit2fls {
    config: Ait2flsConfig,
    report: DesignReport,
    law: Law,
}

impl ContinuousAit2fls {
    /// Same validation and design checks as [`super::Ait2fls::new`] (no period).
    pub fn new(config: Ait2flsConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let report = design::check(&config.design_inputs(f64::NAN))?;
        let law = Law::new(&config, &report)?;
        Ok(ContinuousAit2fls {
            config,
            report,
            law,
        })
    }

    /// Design checks.
    pub fn design_report(&self) -> &DesignReport {
        &self.report
    }

    /// Length of the state vector, 5 + M.
    pub fn state_len(&self) -> usize {
        THETA + self.config.theta0.len()
    }

    /// Writes the initial state into `x` (length [`Self::state_len`]).
    pub fn initial_state(&self, x: &mut [f64]) {
        x[E_HAT] = 0.0;
        x[E_HAT + 1] = 0.0;
        x[ZETA] = self.config.zeta0;
        x[VARPI] = self.config.varpi0;
        x[SIGMA] = self.config.sigma0;
        x[THETA..].copy_from_slice(&self.config.theta0);
    }

    /// Torque and state derivative at measured error `e` = δ − δ_d and δ̈_d.
    pub fn rhs(&mut self, e: f64, ddot_d: f64, x: &[f64], dx: &mut [f64]) -> ContinuousOutput {
        let e_hat = [x[E_HAT], x[E_HAT + 1]];
        let (zeta, varpi, sigma) = (x[ZETA], x[VARPI], x[SIGMA]);
        let theta = &x[THETA..];
        let law = &mut self.law;
        let obs = ErrorObserver::derivative(law.kc, law.ko, e_hat, e);
        dx[E_HAT] = obs[0];
        dx[E_HAT + 1] = obs[1];
        let y = e - e_hat[0];
        let gate = law.gate(e);
        law.fuzzy(e_hat, theta);
        let robust = law.robust(y, e_hat, varpi, sigma);
        let mut zeta_rate = if gate {
            y * (robust.adaptive + robust.linear)
        } else {
            0.0
        };
        if zeta.abs() >= law.zeta_max && zeta_rate * zeta > 0.0 {
            zeta_rate = 0.0;
        }
        dx[ZETA] = zeta_rate;
        dx[VARPI] = if gate { law.gamma2 * y.abs() } else { 0.0 };
        dx[SIGMA] = if gate { -law.gamma3 * sigma } else { 0.0 };
        let norm2: f64 = theta.iter().map(|t| t * t).sum();
        let mut radial = 0.0;
        for (i, &t) in theta.iter().enumerate() {
            let r = law.half_gamma1 * y * law.xi_sum[i];
            dx[THETA + i] = r;
            radial += r * t;
        }
        if norm2 >= law.bound * law.bound && radial > 0.0 {
            for (i, &t) in theta.iter().enumerate() {
                dx[THETA + i] -= radial / norm2 * t;
            }
        }
        let tau_hat = law.tau_hat(theta);
        let tau_c = law.tau_c(ddot_d, e_hat, tau_hat);
        let tau_r = (robust.adaptive + robust.linear) * nussbaum(zeta);
        ContinuousOutput {
            tau_sm: tau_c + tau_r,
            tau_c,
            tau_r,
            tau_hat,
            y_tilde: y,
        }
    }
}
