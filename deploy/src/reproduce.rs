//! `sbw reproduce`: the paper's experiments against its tables.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, bail};

/// `sbw reproduce`.
pub fn command(_out: Option<&Path>, _json: bool, _scenarios: Option<&Path>) -> Result<ExitCode> {
    bail!("not yet")
}
