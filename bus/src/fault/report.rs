//! The counters a node's fault layer leaves behind, as a JSON file (`[bus] faults_report`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::config::FaultPlan;
use super::counters::{FaultCounts, TopicFaultCounts};

/// What a node's fault layer writes to `faults_report` when its bus closes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// The plan that ran.
    pub plan: FaultPlan,
    /// Per topic and side, what the layer did.
    pub counts: Vec<TopicFaultCounts>,
}

impl FaultReport {
    /// Reads a report file.
    pub fn read(path: &Path) -> Result<FaultReport, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("reading {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Writes it (pretty JSON) through a temporary file, so a reader never sees half a file.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(|e| format!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The counts summed over every topic (and side) whose name ends with `/<signal>`
    /// (`"sensor"`), or over all topics for `"*"`.
    pub fn total(&self, signal: &str) -> FaultCounts {
        let mut t = FaultCounts::default();
        for c in &self.counts {
            if signal == "*" || c.topic.rsplit('/').next() == Some(signal) || c.topic == signal {
                t.add(&c.counts);
            }
        }
        t
    }
}
