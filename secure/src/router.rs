//! `sbw router`: the Zenoh router of the bench network.

use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use sbw_runtime::StopFlag;

/// `sbw router --config FILE`: a Zenoh router from a JSON5 config until `stop` is set.
pub fn run_router(config: &Path, stop: &StopFlag) -> Result<ExitCode> {
    use zenoh::Wait as _;
    let z = zenoh::Config::from_file(config)
        .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let mode = z.get_json("mode").unwrap_or_default();
    if mode.trim_matches('"') != "router" {
        bail!("{}: mode = {mode}: must be \"router\"", config.display());
    }
    let _session = zenoh::open(z)
        .wait()
        .map_err(|e| anyhow::anyhow!("starting the router of {}: {e}", config.display()))?;
    eprintln!(
        "sbw router: running ({}); SIGINT or SIGTERM stops it",
        config.display()
    );
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(100));
    }
    eprintln!("sbw router: stopped");
    Ok(ExitCode::SUCCESS)
}
