//! `sbw router`: the bench network's Zenoh router.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_runtime::StopFlag;

/// `sbw router` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw router --config /etc/sbw/zenoh/router.json5\n\n\
The config is deploy/zenoh/router.json5 as rendered by `sbw certs` (mutual TLS, user/password,\n\
access control). Eclipse zenohd 1.10 runs the same file: zenohd -c router.json5"
)]
pub struct Args {
    /// The router's Zenoh JSON5 configuration (its `mode` must be "router").
    #[arg(long)]
    pub config: PathBuf,
}

/// Runs `sbw router`.
pub fn run(a: &Args) -> Result<ExitCode> {
    let stop = StopFlag::install()?;
    sbw_secure::run_router(&a.config, &stop)
}
