//! The config hook: `[bus] faults = "plan.toml"` wraps a node's transport in the fault layer.
//!
//! [`crate::build_transport`] (and so [`crate::Bus::new`], which every node uses) calls
//! [`apply_config`] on the backend it built, so any node (plant, controller, recorder, bridge)
//! runs with a fault plan from its config file, and `sbw faults` gives each node of a matrix case
//! its own plan through the launch manifest. `faults_report` names a JSON file that receives the
//! layer's counters ([`FaultReport`](super::report::FaultReport)) when the bus is closed.

use std::path::Path;
use std::sync::Arc;

use super::config::FaultPlan;
use super::layer::FaultTransport;
use crate::config::BusConfig;
use crate::error::BusError;
use crate::transport::Transport;

/// Loads the plan that `faults` names (errors name the field and the file).
pub fn load_plan(path: &Path) -> Result<FaultPlan, BusError> {
    let text = std::fs::read_to_string(path).map_err(|e| BusError::Config {
        field: "faults",
        value: path.display().to_string(),
        reason: format!("cannot read the fault plan: {e}"),
    })?;
    FaultPlan::from_toml(&text).map_err(|e| BusError::Config {
        field: "faults",
        value: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Wraps `inner` in a [`FaultTransport`] when `config.faults` names a plan (schedule origin:
/// now, i.e. when the node opens its bus); otherwise returns `inner` unchanged.
pub fn apply_config(
    inner: Arc<dyn Transport>,
    config: &BusConfig,
) -> Result<Arc<dyn Transport>, BusError> {
    let Some(path) = &config.faults else {
        return Ok(inner);
    };
    let plan = load_plan(path)?;
    let mut layer = FaultTransport::new(inner, plan).map_err(|e| BusError::Config {
        field: "faults",
        value: path.display().to_string(),
        reason: e.to_string(),
    })?;
    if let Some(report) = &config.faults_report {
        layer = layer.report_to(report.clone());
    }
    tracing::info!(plan = %path.display(), "fault layer installed");
    Ok(Arc::new(layer))
}

/// Resolves relative `faults` / `faults_report` paths against `base` (a config file's folder).
pub fn resolve_paths(config: &mut BusConfig, base: &Path) {
    for p in [&mut config.faults, &mut config.faults_report]
        .into_iter()
        .flatten()
    {
        if p.is_relative() {
            *p = base.join(&*p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::FaultReport;
    use crate::{Bus, InprocTransport};
    use sbw_schemas::{SensorSample, Signal, Topic};
    use std::path::PathBuf;

    #[test]
    fn config_without_faults_is_untouched() {
        let inner: Arc<dyn Transport> = Arc::new(InprocTransport::isolated());
        let t = apply_config(inner, &BusConfig::default()).unwrap();
        assert_eq!(t.name(), "inproc");
    }

    #[test]
    fn config_with_a_plan_wraps_and_reports_on_close() {
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("plan.toml");
        std::fs::write(
            &plan,
            "seed = 1\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"drop\", probability = 1.0 }]\n",
        )
        .unwrap();
        let report = dir.path().join("counts.json");
        let config = BusConfig {
            faults: Some(plan),
            faults_report: Some(report.clone()),
            ..BusConfig::default()
        };
        {
            let inner: Arc<dyn Transport> = Arc::new(InprocTransport::isolated());
            let t = apply_config(inner, &config).unwrap();
            assert_eq!(t.name(), "fault");
            let bus = Bus::with_transport(t, &config, 1).unwrap();
            let topic = Topic::new("hook", Signal::Sensor).unwrap();
            let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
            let mut publ = bus.publisher::<SensorSample>(&topic).unwrap();
            for _ in 0..5 {
                publ.publish(&SensorSample::default(), 0).unwrap();
            }
            assert!(sub.try_recv().unwrap().is_none());
        }
        let r = FaultReport::read(&report).unwrap();
        let sensor = r.total("sensor");
        assert_eq!(sensor.frames_in, 5);
        assert_eq!(sensor.dropped, 5);
        assert_eq!(r.total("command"), crate::FaultCounts::default());
    }

    #[test]
    fn bad_plan_paths_and_plans_name_the_field() {
        let config = BusConfig {
            faults: Some(PathBuf::from("/nonexistent/plan.toml")),
            ..BusConfig::default()
        };
        let inner: Arc<dyn Transport> = Arc::new(InprocTransport::isolated());
        let e = apply_config(inner, &config).unwrap_err().to_string();
        assert!(e.contains("faults = /nonexistent/plan.toml"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("bad.toml");
        std::fs::write(
            &plan,
            "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"drop\", probability = 2.0 }]\n",
        )
        .unwrap();
        let config = BusConfig {
            faults: Some(plan),
            ..BusConfig::default()
        };
        let inner: Arc<dyn Transport> = Arc::new(InprocTransport::isolated());
        let e = apply_config(inner, &config).unwrap_err().to_string();
        assert!(e.contains("probability = 2"), "{e}");
    }

    #[test]
    fn relative_paths_follow_the_base() {
        let mut c = BusConfig {
            faults: Some(PathBuf::from("p.toml")),
            faults_report: Some(PathBuf::from("/abs/r.json")),
            ..BusConfig::default()
        };
        resolve_paths(&mut c, Path::new("/etc/sbw"));
        assert_eq!(c.faults, Some(PathBuf::from("/etc/sbw/p.toml")));
        assert_eq!(c.faults_report, Some(PathBuf::from("/abs/r.json")));
    }
}
