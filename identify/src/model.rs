//! The model structure being identified and the identified rig.
//!
//! Eq. 5 with the friction of the chosen model and an optional first-order motor lag:
//! `J_e δ̈_f + B_e δ̇_f + τ_fric + η tanh(δ_f) = k τ_sm`, `T τ̇_sm = u − τ_sm`.
//!
//! Two facts of the data fix what can be identified:
//! - The equation is homogeneous in (J_e, B_e, η, F_c, F_s, σ0, σ1, σ2, torque gain): scaling
//!   all of them by c leaves the motion unchanged. One must be anchored. The torque gain is
//!   anchored at 1 (the drive delivers the commanded torque) with the transmission ratio k of
//!   the base rig; [`Rig::with_inertia`] re-anchors on a known inertia and returns the gain.
//! - B_e δ̇ and σ2 δ̇ are the same regressor: the data give their sum, the total viscous
//!   coefficient B. The split keeps the base rig's B_e (the motor's specification) and puts the
//!   rest in σ2.

use serde::{Deserialize, Serialize};

use sbw_plant::{
    ActuatorConfig, Coulomb, Friction, FrictionSchedule, InitialState, LuGre, PlantConfig,
    PlantParams, SensorConfig, Stribeck,
};

/// Which friction model is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FrictionKind {
    /// F_c sgn(v) (smoothed sign) plus viscous.
    Coulomb,
    /// The static Stribeck curve (F_c, F_s, v_s) plus viscous.
    #[default]
    Stribeck,
    /// LuGre, Eq. 6: the Stribeck curve plus the bristle dynamics (σ0, σ1).
    #[serde(rename = "lugre")]
    LuGre,
}

impl FrictionKind {
    /// The model's name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Coulomb => "coulomb",
            Self::Stribeck => "stribeck",
            Self::LuGre => "lugre",
        }
    }

    /// Whether the model has a Stribeck curve (F_s, v_s).
    pub fn has_stribeck(self) -> bool {
        !matches!(self, Self::Coulomb)
    }
}

/// The structure fitted: friction model and whether the motor lag T is identified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Structure {
    /// Friction model.
    pub friction: FrictionKind,
    /// Identify the lag T (else the actuator is taken as ideal).
    pub lag: bool,
}

impl Structure {
    /// Names of the fitted parameters, in the order of [`Rig::to_vec`].
    pub fn names(self) -> Vec<&'static str> {
        let mut n = vec!["j_e", "viscous", "eta", "fc"];
        if self.friction.has_stribeck() {
            n.extend(["fs", "vs"]);
        }
        if self.friction == FrictionKind::LuGre {
            n.extend(["sigma0", "sigma1"]);
        }
        if self.lag {
            n.push("lag");
        }
        n
    }
}

/// The identified rig, with the torque gain anchored at 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// J_e (kg·m²).
    pub j_e: f64,
    /// B = B_e + σ2, the total viscous coefficient (N·m·s/rad).
    pub viscous: f64,
    /// η of τ_e = η tanh(δ_f) (N·m).
    pub eta: f64,
    /// F_c (N·m).
    pub fc: f64,
    /// F_s (N·m); F_c for the Coulomb model.
    pub fs: f64,
    /// v_s (rad/s); NaN for the Coulomb model.
    pub vs: f64,
    /// σ0 (N·m/rad); NaN unless LuGre.
    pub sigma0: f64,
    /// σ1 (N·m·s/rad); NaN unless LuGre.
    pub sigma1: f64,
    /// Motor lag T (s); `None` for an ideal actuator.
    pub lag: Option<f64>,
}

impl Rig {
    /// The fitted parameters as a vector, in the order of [`Structure::names`].
    pub fn to_vec(&self, s: Structure) -> Vec<f64> {
        let mut v = vec![self.j_e, self.viscous, self.eta, self.fc];
        if s.friction.has_stribeck() {
            v.extend([self.fs, self.vs]);
        }
        if s.friction == FrictionKind::LuGre {
            v.extend([self.sigma0, self.sigma1]);
        }
        if s.lag {
            v.push(self.lag.unwrap_or(0.0));
        }
        v
    }

    /// The rig of a parameter vector in the order of [`Structure::names`].
    pub fn from_slice(s: Structure, p: &[f64]) -> Self {
        let mut it = p.iter().copied();
        let mut next = || it.next().unwrap_or(f64::NAN);
        let (j_e, viscous, eta, fc) = (next(), next(), next(), next());
        let (fs, vs) = if s.friction.has_stribeck() {
            (next(), next())
        } else {
            (fc, f64::NAN)
        };
        let (sigma0, sigma1) = if s.friction == FrictionKind::LuGre {
            (next(), next())
        } else {
            (f64::NAN, f64::NAN)
        };
        let lag = s.lag.then(&mut next);
        Self {
            j_e,
            viscous,
            eta,
            fc,
            fs,
            vs,
            sigma0,
            sigma1,
            lag,
        }
    }

    /// The steady-state friction plus viscous torque at rate `v`:
    /// sgn(v) (F_c + (F_s − F_c) e^{−(v/v_s)²}) + B v (LuGre's and Stribeck's static curve).
    pub fn static_friction(&self, v: f64) -> f64 {
        let stribeck = if self.vs.is_finite() && self.vs > 0.0 {
            (self.fs - self.fc) * (-(v / self.vs).powi(2)).exp()
        } else {
            0.0
        };
        v.signum() * (self.fc + stribeck) + self.viscous * v
    }

    /// The same motion with J_e anchored at `j_e` instead of the torque gain: returns the rig
    /// scaled by c = j_e / Ĵ_e (every torque coefficient) and the torque gain c.
    pub fn with_inertia(&self, j_e: f64) -> (Self, f64) {
        let c = j_e / self.j_e;
        let scaled = Self {
            j_e,
            viscous: self.viscous * c,
            eta: self.eta * c,
            fc: self.fc * c,
            fs: self.fs * c,
            sigma0: self.sigma0 * c,
            sigma1: self.sigma1 * c,
            ..*self
        };
        (scaled, c)
    }

    /// The friction of this rig with the given model; B_e takes `b_e` of the total viscous
    /// coefficient (at most all of it) and σ2 the rest (Coulomb has no σ2: all goes to B_e).
    fn friction(&self, kind: FrictionKind, b_e: f64, width: f64) -> (Friction, f64) {
        let b_e = b_e.clamp(0.0, self.viscous.max(0.0));
        let sigma2 = (self.viscous - b_e).max(0.0);
        let fs = self.fs.max(self.fc);
        match kind {
            FrictionKind::Coulomb => (
                Friction::Coulomb(Coulomb { fc: self.fc, width }),
                self.viscous.max(0.0),
            ),
            FrictionKind::Stribeck => (
                Friction::Stribeck(Stribeck {
                    fc: self.fc,
                    fs,
                    vs: self.vs,
                    sigma2,
                    width,
                }),
                b_e,
            ),
            FrictionKind::LuGre => (
                Friction::LuGre(LuGre {
                    sigma0: self.sigma0,
                    sigma1: self.sigma1,
                    sigma2,
                    fc: self.fc,
                    fs,
                    vs: self.vs,
                }),
                b_e,
            ),
        }
    }

    /// The plant of this rig: the base rig's transmission ratio k, motor inertia J_sm (when
    /// J_e leaves room for it), torque limit, integrator and initial state; B_e as the base
    /// rig's where the total allows; the given sensor.
    pub fn plant(
        &self,
        kind: FrictionKind,
        base: &PlantConfig,
        sensor: SensorConfig,
    ) -> PlantConfig {
        let bp = base.params;
        let k2 = bp.k * bp.k;
        let j_sm = if self.j_e > k2 * bp.j_sm {
            bp.j_sm
        } else {
            self.j_e / (2.0 * k2)
        };
        let width = smoothing_width(base);
        let (friction, b_e) = self.friction(kind, bp.b_e(), width);
        PlantConfig {
            params: PlantParams {
                j_f: self.j_e - k2 * j_sm,
                k: bp.k,
                b_sm: b_e / k2,
                j_sm,
                eta: self.eta,
            },
            actuator: ActuatorConfig {
                torque_limit: base.actuator.torque_limit,
                lag_time_constant: self.lag.filter(|t| *t > 0.0),
            },
            sensor,
            friction: FrictionSchedule::constant(friction),
            integrator: base.integrator,
            initial: InitialState {
                actuator_torque: 0.0,
                ..base.initial
            },
        }
    }
}

/// The sign-smoothing width of the base rig's first friction segment (1e-3 rad/s by default).
fn smoothing_width(base: &PlantConfig) -> f64 {
    match base.friction.segments.first().map(|s| s.friction) {
        Some(Friction::Coulomb(c)) => c.width,
        Some(Friction::Stribeck(s)) => s.width,
        _ => Coulomb::default().width,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        Rig {
            j_e: 5.258,
            viscous: 46.2,
            eta: 950.0,
            fc: 25.0,
            fs: 30.0,
            vs: 0.03,
            sigma0: 39_000.0,
            sigma1: 780.0,
            lag: Some(0.01),
        }
    }

    #[test]
    fn vector_round_trip_for_every_structure() {
        for friction in [
            FrictionKind::Coulomb,
            FrictionKind::Stribeck,
            FrictionKind::LuGre,
        ] {
            for lag in [false, true] {
                let s = Structure { friction, lag };
                let v = rig().to_vec(s);
                assert_eq!(v.len(), s.names().len());
                assert_eq!(Rig::from_slice(s, &v).to_vec(s), v);
            }
        }
    }

    #[test]
    fn the_plant_keeps_the_base_b_e_and_puts_the_rest_in_sigma2() {
        let base = PlantConfig::default();
        let p = rig().plant(FrictionKind::LuGre, &base, SensorConfig::default());
        p.validate().unwrap();
        assert!((p.params.j_e() - 5.258).abs() < 1e-12);
        assert!((p.params.b_e() - 16.2).abs() < 1e-9);
        let Friction::LuGre(l) = p.friction.segments[0].friction else {
            panic!("not LuGre")
        };
        assert!((l.sigma2 - 30.0).abs() < 1e-9);
        assert_eq!(p.actuator.lag_time_constant, Some(0.01));
    }

    #[test]
    fn anchoring_the_inertia_scales_every_torque() {
        let (r, gain) = rig().with_inertia(2.0 * 5.258);
        assert!((gain - 2.0).abs() < 1e-12);
        assert!((r.eta - 1900.0).abs() < 1e-9 && (r.fc - 50.0).abs() < 1e-12);
        assert_eq!(r.vs, 0.03);
    }
}
