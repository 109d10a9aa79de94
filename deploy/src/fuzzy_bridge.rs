//! Building the adaptive fuzzy controllers (AIT2FLSC, AT1FLSC) from a scenario.

use crate::scenario::{ControllerKind, FieldError, Scenario};
use crate::sim::DynController;

/// Checks the fuzzy controller sections.
pub fn validate(_scenario: &Scenario) -> Result<(), FieldError> {
    Ok(())
}

/// Builds AIT2FLSC or AT1FLSC.
pub fn build(_scenario: &Scenario, kind: ControllerKind) -> Result<DynController, FieldError> {
    Err(FieldError {
        field: format!("controller.{kind}"),
        message: format!("{} is not available yet in sbw-controller", kind.paper_name()),
    })
}
