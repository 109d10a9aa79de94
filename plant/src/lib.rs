//! The steer-by-wire plant: Eq. 5 dynamics, friction models and schedules, sensor and actuator.
//!
//! Pure core: no I/O, no clock, no allocation per step.
//!
//! - [`Plant`] integrates `J_e δ̈_f + B_e δ̇_f + τ_fric + η tanh(δ_f) = k τ_sm` (Eq. 5) over one
//!   control period per [`Plant::step`], holding the command, with the [`PlantConfig`]'s actuator,
//!   sensor, friction schedule and integrator.
//! - [`friction`]: [`Coulomb`], [`Viscous`], [`Stribeck`], [`LuGre`] (Eq. 6), [`Dahl`] behind
//!   [`FrictionModel`], and the [`Friction`] enum over them.
//! - [`schedule`]: piecewise-in-time friction, presets for Tables 1 and 4.
//! - [`integrate`]: the fixed-step integrators, generic over any one-degree-of-freedom
//!   [`Mechanics`] (the tests use them on the Canudas de Wit stick-slip benchmark).
//!
//! Every `validate` (and [`Plant::new`]) refuses a configuration with an
//! [`sbw_config::FieldError`] naming the field by its TOML path, its value and the reason.
//!
//! The readings of the paper behind these choices are listed in the crate's README.

pub mod friction;
pub mod integrate;

pub use friction::{
    Coulomb, Dahl, Friction, FrictionModel, FrictionState, FrictionStiffness, LuGre,
    MAX_FRICTION_STATES, Stribeck, Viscous,
};
pub use integrate::{HYBRID_THRESHOLD, Integrator, MechState, Mechanics};
pub mod params;
pub mod schedule;
pub mod sensor;

pub use params::{ActuatorConfig, PlantParams};
pub use schedule::{FrictionPreset, FrictionSchedule, FrictionSegment};
pub use sensor::{Sensor, SensorConfig};
pub mod plant;

pub use plant::{InitialState, IntegratorConfig, Plant, PlantConfig, PlantSnapshot};
