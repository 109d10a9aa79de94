//! Files a benchmark reads and writes: the repository's scenarios and manifests, the short
//! scenario it runs, and names of its own.

use std::path::{Path, PathBuf};

use anyhow::Result;
use sbw_sim::Scenario;

/// A file of the repository: relative to the working directory, else to the source tree.
pub fn repo_file(rel: &str) -> PathBuf {
    let p = PathBuf::from(rel);
    if p.exists() {
        return p;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

/// `prefix` with this process and the clock: a rig or directory name no other run uses.
pub(crate) fn unique(prefix: &str) -> String {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("{prefix}{}x{n:x}", std::process::id())
}

/// paper-env1 with period `ts` cut to `steps` steps, written into `dir`.
pub fn short_scenario(dir: &Path, ts: f64, steps: u64) -> Result<PathBuf> {
    let mut s = Scenario::load(&repo_file("deploy/scenarios/paper-env1.toml"))?;
    s.ts = ts;
    s.duration = steps as f64 * ts;
    s.metrics.end_s = s.duration;
    s.metrics.window_s = s.duration;
    s.validate()
        .map_err(|e| anyhow::anyhow!("bench scenario: field `{}`: {}", e.field, e.message()))?;
    let path = dir.join(format!("bench-{}-{steps}.toml", (1.0 / ts).round()));
    std::fs::write(&path, toml::to_string(&s)?)?;
    Ok(path)
}

/// A fresh directory under the system's temporary one.
pub(crate) fn tempdir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(unique("sbw-bench-"));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
