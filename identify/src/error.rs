//! What can stop an identification.

use thiserror::Error;

use sbw_config::FieldError;

/// Why a record could not be identified.
#[derive(Debug, Error, PartialEq)]
pub enum IdentifyError {
    /// The record is too short or holds too few usable samples.
    #[error("{0}")]
    Record(String),
    /// The base plant (the rig the record came from) or an option is invalid.
    #[error(transparent)]
    Config(#[from] FieldError),
    /// The equation-error fit found no motion to fit (the rig never moved fast enough).
    #[error(
        "too few moving samples ({moving} of {samples} have |δ̇| above {v_min:.3e} rad/s): the run does not excite the friction; use an excitation scenario (deploy/scenarios/identify-*.toml)"
    )]
    NoMotion {
        /// Samples with a usable velocity.
        moving: usize,
        /// Samples in the record.
        samples: usize,
        /// The velocity threshold (rad/s).
        v_min: f64,
    },
    /// The least-squares problem is singular: some parameter has no effect on the data.
    #[error("the least-squares problem is singular: {0}")]
    Singular(String),
}
