//! Ready-made studies for `sbw sweep --preset NAME`.

use std::path::Path;

use anyhow::{Result, bail};

use crate::sweep::SweepSpec;

/// Names of the presets.
pub const PRESETS: [&str; 2] = ["fairness", "sampling-period"];

/// The preset `name` (a built-in name or a file in deploy/sweeps/), optionally on another
/// base scenario.
pub fn preset(name: &str, _scenario: Option<&Path>) -> Result<SweepSpec> {
    bail!("unknown preset `{name}` (known: {})", PRESETS.join(", "))
}
