//! The steer-by-wire plant: Eq. 5 dynamics, friction models and schedules, sensor and actuator.
//!
//! Pure core: no I/O, no clock, no allocation per step.

pub mod error;
pub mod friction;
pub mod integrate;

pub use error::PlantConfigError;
pub use friction::{
    Coulomb, Dahl, Friction, FrictionModel, FrictionState, FrictionStiffness, LuGre,
    MAX_FRICTION_STATES, Stribeck, Viscous,
};
pub use integrate::{Integrator, MechState, Mechanics};
pub mod params;
pub mod schedule;
pub mod sensor;

pub use params::{ActuatorConfig, PlantParams};
pub use schedule::{FrictionPreset, FrictionSchedule, FrictionSegment};
pub use sensor::{Sensor, SensorConfig};
pub mod plant;

pub use plant::{InitialState, IntegratorConfig, Plant, PlantConfig, PlantSnapshot};
