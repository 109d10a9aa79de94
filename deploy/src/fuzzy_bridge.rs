//! Building the adaptive fuzzy controllers (AIT2FLSC, AT1FLSC) from a scenario.
//!
//! `[controller.at1fls]`, when absent, is `[controller.ait2fls]` (or the Section 5 default) with
//! type-1 sets equal to the upper membership functions: the paper's AT1FLSC "with the same
//! parameters as the proposed AIT2FLSC" (Section 5, Step 4). Whatever a section says, the
//! AIT2FLSC runs interval type-2 sets and the AT1FLSC type-1 sets (`fuzzy_type` follows the
//! controller chosen).

use sbw_controller::ait2fls::{Ait2fls, Ait2flsConfig};
use sbw_controller::fuzzy::FuzzyType;

use crate::scenario::{ControllerKind, FieldError, Scenario, field_error_from_library};
use crate::sim::DynController;

/// The configuration the scenario gives for `kind` (AIT2FLSC or AT1FLSC) and the TOML section
/// it comes from.
pub fn config(scenario: &Scenario, kind: ControllerKind) -> (Ait2flsConfig, &'static str) {
    let sections = &scenario.controller;
    match kind {
        ControllerKind::At1fls => match &sections.at1fls {
            Some(c) => (
                Ait2flsConfig {
                    fuzzy_type: FuzzyType::Type1Upper,
                    ..c.clone()
                },
                "controller.at1fls",
            ),
            None => (
                Ait2flsConfig {
                    fuzzy_type: FuzzyType::Type1Upper,
                    ..sections.ait2fls.clone().unwrap_or_default()
                },
                "controller.ait2fls",
            ),
        },
        _ => (
            Ait2flsConfig {
                fuzzy_type: FuzzyType::It2,
                ..sections.ait2fls.clone().unwrap_or_default()
            },
            "controller.ait2fls",
        ),
    }
}

/// Checks the fuzzy controller sections that the file gives (design conditions included).
pub fn validate(scenario: &Scenario) -> Result<(), FieldError> {
    let sections = &scenario.controller;
    // The design checks log their warnings when the controller is built for the run; keep
    // this trial build quiet so each warning appears once.
    tracing::subscriber::with_default(tracing::subscriber::NoSubscriber::default(), || {
        if sections.ait2fls.is_some() {
            build(scenario, ControllerKind::Ait2fls)?;
        }
        if sections.at1fls.is_some() {
            build(scenario, ControllerKind::At1fls)?;
        }
        Ok(())
    })
}

/// Builds AIT2FLSC or AT1FLSC at the scenario's period.
pub fn build(scenario: &Scenario, kind: ControllerKind) -> Result<DynController, FieldError> {
    let (config, section) = config(scenario, kind);
    let c = Ait2fls::new(config, scenario.ts)
        .map_err(|e| field_error_from_library(section, e.to_string()))?;
    Ok(Box::new(c))
}
