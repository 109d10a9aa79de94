//! Physical parameters of Eq. 5 and the actuator model.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, non_negative, positive};

/// Parameters of the steer-by-wire dynamics, Eq. 5:
/// `J_e δ̈_f + B_e δ̇_f + τ_fric + η tanh(δ_f) = k τ_sm`, with `J_e = J_f + k² J_sm`,
/// `B_e = k² B_sm` (Section 2.1). Defaults are Section 5's nominal values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// Front-wheel inertia J_f (kg·m²). Default 3.8.
    pub j_f: f64,
    /// Transmission ratio k = δ_sm / δ_f (Eq. 4). Default 18.
    pub k: f64,
    /// Steering-motor viscous coefficient B_sm (N·m·s/rad). Default 0.05.
    pub b_sm: f64,
    /// Steering-motor inertia J_sm (kg·m²). Default 0.0045.
    pub j_sm: f64,
    /// Self-aligning torque gain η in τ_e = η tanh(δ_f) (Eq. 3), N·m. Default 950.
    pub eta: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            j_f: 3.8,
            k: 18.0,
            b_sm: 0.05,
            j_sm: 0.0045,
            eta: 950.0,
        }
    }
}

impl PlantParams {
    /// Equivalent inertia J_e = J_f + k² J_sm (5.258 kg·m² for Section 5).
    pub fn j_e(&self) -> f64 {
        self.j_f + self.k * self.k * self.j_sm
    }

    /// Equivalent viscous coefficient B_e = k² B_sm (16.2 N·m·s/rad for Section 5).
    pub fn b_e(&self) -> f64 {
        self.k * self.k * self.b_sm
    }

    /// Input gain g = k / J_e of Eq. 19.
    pub fn g(&self) -> f64 {
        self.k / self.j_e()
    }

    /// Self-aligning torque τ_e = η tanh(δ_f), Eq. 3.
    pub fn self_aligning_torque(&self, angle: f64) -> f64 {
        self.eta * angle.tanh()
    }

    /// Rejects non-positive inertias and ratio, negative coefficients, non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        positive(&format!("{field}.j_f"), self.j_f)?;
        positive(&format!("{field}.k"), self.k)?;
        non_negative(&format!("{field}.b_sm"), self.b_sm)?;
        positive(&format!("{field}.j_sm"), self.j_sm)?;
        non_negative(&format!("{field}.eta"), self.eta)?;
        Ok(())
    }
}

/// The steering motor between the command and τ_sm in Eq. 5.
///
/// The command is first saturated at `torque_limit`, then passed through the first-order lag
/// `T τ̇_sm = sat(τ_cmd) − τ_sm`, solved exactly over each substep (the command is held). The
/// default (no limit, no lag) is the paper's ideal actuator, τ_sm = τ_cmd.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// Saturation |τ_sm| ≤ limit (N·m, motor side). Default: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<f64>,
    /// Time constant T of the motor lag (s). Default: none (instantaneous).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lag_time_constant: Option<f64>,
}

impl ActuatorConfig {
    /// Rejects a non-positive or non-finite limit or time constant.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        if let Some(l) = self.torque_limit {
            positive(&format!("{field}.torque_limit"), l)?;
        }
        if let Some(t) = self.lag_time_constant {
            positive(&format!("{field}.lag_time_constant"), t)?;
        }
        Ok(())
    }

    /// The saturated command.
    #[inline]
    pub fn saturate(&self, tau: f64) -> f64 {
        match self.torque_limit {
            Some(l) => tau.clamp(-l, l),
            None => tau,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_parameters_match_section_5() {
        let p = PlantParams::default();
        assert!((p.j_e() - 5.258).abs() < 1e-12);
        assert!((p.b_e() - 16.2).abs() < 1e-12);
        assert!((p.g() - 18.0 / 5.258).abs() < 1e-12);
        p.validate("params").unwrap();
    }

    #[test]
    fn rejects_bad_values_naming_them() {
        let p = PlantParams {
            j_f: 0.0,
            ..Default::default()
        };
        assert_eq!(
            p.validate("params").unwrap_err().to_string(),
            "params.j_f = 0: must be positive"
        );
        let p = PlantParams {
            b_sm: -1.0,
            ..Default::default()
        };
        assert_eq!(
            p.validate("params").unwrap_err().to_string(),
            "params.b_sm = -1: must not be negative"
        );
        let p = PlantParams {
            eta: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(
            p.validate("params").unwrap_err().to_string(),
            "params.eta = inf: must be a finite number"
        );
        let a = ActuatorConfig {
            torque_limit: Some(-3.0),
            ..Default::default()
        };
        assert!(
            a.validate("actuator")
                .unwrap_err()
                .to_string()
                .contains("actuator.torque_limit = -3")
        );
    }
}
