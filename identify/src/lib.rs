//! Bench identification: the plant of Eq. 5 and its friction from a recorded run.
//!
//! From the measured angle y_k and the command u_k of every control period ([`Record`]), the
//! parameters of `J_e δ̈_f + B δ̇_f + τ_fric(δ̇_f, z) + η tanh(δ_f) = k τ_sm` (Eq. 5, B = B_e + σ2)
//! with a Coulomb, Stribeck or LuGre (Eq. 6) friction and an optional first-order motor lag:
//! 1. [`equation_error`]: a linear least-squares regression on Savitzky-Golay derivatives, v_s
//!    on a grid, which needs no starting point;
//! 2. [`output_error`]: from there, Levenberg-Marquardt on the simulation error of the
//!    sbw-plant model itself, with the parameters' standard errors.
//!
//! The sensor's noise and quantisation come from the angles and the final residual
//! ([`sensor`]). [`Rig::plant`] turns the result into a `[plant]` section for `sbw sim` and
//! `sbw emulator`. What the data cannot tell apart (the torque gain from the inertia, B_e from
//! σ2) is anchored as [`model`] explains.
//!
//! Pure: no I/O; the caller reads the recording and writes the files.

pub mod equation_error;
pub mod error;
pub mod model;
pub mod output_error;
pub mod record;
pub mod sensor;
pub mod smooth;

pub use error::IdentifyError;
pub use model::{FrictionKind, Rig, Structure};
pub use record::Record;
pub use sensor::SensorEstimate;

use sbw_plant::{PlantConfig, SensorConfig};
use serde::Serialize;

/// How to identify.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The model structure.
    pub structure: Structure,
    /// Savitzky-Golay half-width of the regression (samples); default: 40 ms worth.
    pub half_width: Option<usize>,
    /// Levenberg-Marquardt patience (about this many Jacobians at most). Default 40.
    pub patience: usize,
    /// Periods between a sample and the command acting on the rig ([`Record::delayed`]).
    /// Default 0: the command answering sample k acts over [t_k, t_{k+1}), as in lockstep.
    pub delay: usize,
    /// Length of the output-error fit's shooting segments (s). Default 1.
    pub segment_s: f64,
    /// Most samples in the output-error residual (the record is strided down to it).
    /// Default 100 000.
    pub max_residuals: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            structure: Structure::default(),
            half_width: None,
            patience: 40,
            delay: 0,
            segment_s: 1.0,
            max_residuals: 100_000,
        }
    }
}

/// One identified parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Its name (`j_e`, `viscous`, `eta`, `fc`, `fs`, `vs`, `sigma0`, `sigma1`, `lag`).
    pub name: &'static str,
    /// The value.
    pub value: f64,
    /// Its standard error (NaN when the data do not determine it).
    pub std_error: f64,
    /// The regression's value (the output-error fit's start; NaN where it has none).
    pub initial: f64,
}

/// Everything `identify` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// The fitted structure.
    pub structure: Structure,
    /// The fitted parameters.
    pub parameters: Vec<Estimate>,
    /// The identified rig (torque gain 1).
    pub rig: Rig,
    /// Sensor noise and quantisation.
    pub sensor: SensorEstimate,
    /// RMS of the simulated minus the measured angle (rad).
    pub residual_rms: f64,
    /// RMS of the regression's torque residual (N·m).
    pub equation_error_rms: f64,
    /// Samples in the record, and moving samples in the regression.
    pub samples: usize,
    /// Moving samples in the regression.
    pub moving: usize,
    /// Periods between a sample and the command acting on the rig ([`Record::delayed`]).
    pub delay: usize,
    /// Simulations the output-error fit ran.
    pub simulations: usize,
    /// Whether the output-error fit converged, and why it stopped.
    pub converged: bool,
    /// Levenberg-Marquardt's termination reason.
    pub termination: String,
    /// The regression's smoothing half-width (samples) and rest threshold (rad/s), for
    /// [`equation_error::friction_points`].
    pub half_width: usize,
    /// Rate below which a sample counted as at rest (rad/s).
    pub v_min: f64,
}

impl Identification {
    /// The `[plant]` of the identified rig on `base` (k, J_sm, B_e, torque limit, integrator and
    /// initial state of the base rig), with the identified sensor (seed of the base).
    pub fn plant(&self, base: &PlantConfig) -> PlantConfig {
        let sensor = SensorConfig {
            noise_std: self.sensor.noise_std,
            quantization: self.sensor.quantization,
            ..base.sensor
        };
        self.rig.plant(self.structure.friction, base, sensor)
    }
}

/// The starting point where the regression has nothing: LuGre's σ0, σ1 (a bristle that
/// deflects 1 mrad at F_s, damped at ζ = 1/2: the output-error fit searches around it), the lag
/// (five periods), and any parameter the regression left non-physical (the base rig's).
fn starting_point(initial: &Rig, structure: Structure, base: &PlantConfig, ts: f64) -> Rig {
    let b = base.params;
    let mut r = *initial;
    let positive = |v: f64, fallback: f64| {
        if v.is_finite() && v > 0.0 {
            v
        } else {
            fallback
        }
    };
    r.j_e = positive(r.j_e, b.j_e());
    r.viscous = positive(r.viscous, b.b_e().max(1.0));
    r.eta = positive(r.eta, b.eta.max(1.0));
    r.fc = positive(r.fc, 1.0);
    r.fs = r.fs.max(r.fc * 1.001);
    r.vs = positive(r.vs, 0.03);
    r.sigma0 = 1e3 * r.fs;
    r.sigma1 = (r.sigma0 * r.j_e).sqrt();
    r.lag = structure.lag.then_some(5.0 * ts);
    r
}

/// Identifies `record` (a run of a rig built like `base`: its transmission ratio k anchors the
/// torque scale); `progress(simulations, rms)` follows the output-error fit.
pub fn identify(
    record: &Record,
    base: &PlantConfig,
    options: &Options,
    progress: &dyn Fn(usize, f64),
) -> Result<Identification, IdentifyError> {
    base.validate()?;
    let ts = record.ts();
    let structure = options.structure;
    let half_width = options
        .half_width
        .unwrap_or_else(|| (0.04 / ts).round() as usize)
        .clamp(2, 500);
    let noise = sensor::quick_noise(record.angle());
    let rate_noise = smooth::SavitzkyGolay::new(half_width).rate_noise(noise, ts);
    let v_min = (4.0 * rate_noise).max(1e-3);
    let stride = record.len().div_ceil(options.max_residuals.max(1));
    let oe = output_error::Options {
        patience: options.patience,
        stride,
        segment: ((options.segment_s / ts).round() as usize).max(10),
        half_width,
    };
    let delay = options.delay;
    let delayed = record.delayed(delay);
    let regression =
        equation_error::estimate(&delayed, structure, base.params.k, half_width, v_min)?;
    let start = starting_point(&regression.rig, structure, base, ts);
    let fit = output_error::fit(&delayed, base, structure, &start, oe, 1.1 * noise, progress);
    let q = sensor::quantization(record.angle());
    let noise_std = (fit.residual_rms.powi(2) - q * q / 12.0).max(0.0).sqrt();
    let initial = regression.rig.to_vec(structure);
    let parameters = structure
        .names()
        .into_iter()
        .zip(fit.rig.to_vec(structure))
        .zip(&fit.std_errors)
        .zip(initial)
        .map(|(((name, value), &std_error), initial)| Estimate {
            name,
            value,
            std_error,
            initial,
        })
        .collect();
    Ok(Identification {
        structure,
        parameters,
        rig: fit.rig,
        sensor: SensorEstimate {
            noise_std,
            quantization: q,
        },
        residual_rms: fit.residual_rms,
        equation_error_rms: regression.residual_rms,
        samples: record.len(),
        moving: regression.moving,
        delay,
        simulations: fit.simulations,
        converged: fit.converged,
        termination: fit.termination,
        half_width,
        v_min,
    })
}
