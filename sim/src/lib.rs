//! The domain layer of sbw, below every node and command: scenario files, the closed loop of
//! plant, reference and controller as one sequence of per-step functions ([`LoopCore`]), the
//! scoring of a run ([`Scorer`]) and its outputs. No bus, no clock but the wall time of a run.
//!
//! `sbw sim` calls [`run`]; the plant and controller nodes call the same functions of
//! [`LoopCore`] with the same values in the same order, which is why a lockstep run over the
//! bus equals the in-process run bit for bit.

pub mod controllers;
pub mod loop_core;
pub mod output;
pub mod run;
pub mod scenario;
pub mod scorer;
pub mod toml_loc;
pub mod trace;

pub use controllers::{ControllerKind, ControllerSections, DynController};
pub use loop_core::{
    ControlCore, Divergence, LoopCore, Measurement, PlantCore, build_plant, check_divergence,
    control_input,
};
pub use run::{RunOptions, RunResult, run};
pub use sbw_config::FieldError;
pub use scenario::Scenario;
pub use scorer::Scorer;
pub use trace::{Trace, Truth};
