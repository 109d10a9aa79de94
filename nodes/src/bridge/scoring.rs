//! Scoring a bench run against a scenario: the metrics of the measured angle.

use anyhow::{Context, Result, bail};
use sbw_bridge::EnvelopeOutput;
use sbw_bridge::rig::AngleSample;
use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlOutput, Reference};
use sbw_schemas::ReferenceSample;
use sbw_sim::{ControllerKind, Scenario, Scorer, Truth};
use serde::Serialize;

use super::config::BridgeReport;
use crate::config::PlantMode;
use crate::result::{PlantResult, RealtimeStats};

/// One period as the scoring sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodRecord {
    /// Period index k (sample k, sequence counter of its SensorSample before wrapping).
    pub k: u64,
    /// t_k = k·P [s].
    pub t: f64,
    /// The angle read in this period (raw and conditioned).
    pub sample: AngleSample,
    /// What the envelope sent to the drive.
    pub output: EnvelopeOutput,
    /// Whether the command answering sample k arrived in time.
    pub answered: bool,
}

/// What `sbw node bridge` writes to its `result` file when it scored a scenario.
#[derive(Debug, Serialize)]
pub struct BridgeResult {
    /// The same fields as the plant node's result (metrics on the measured angle).
    #[serde(flatten)]
    pub plant: PlantResult,
    /// The bridge's own report.
    pub bridge: BridgeReport,
}

/// Scores bridge periods against a scenario.
#[derive(Debug)]
pub struct Scoring {
    scenario: Scenario,
    kind: ControllerKind,
    reference: ReferenceGenerator,
    rec: Scorer,
    /// Last good raw reading.
    last: Option<f64>,
}

impl Scoring {
    /// For `scenario`, checking that the bridge period is its Ts.
    pub fn new(scenario: Scenario, kind: ControllerKind, period_s: f64) -> Result<Self> {
        if (period_s - scenario.ts).abs() > 1e-12 * scenario.ts.max(1.0) {
            bail!(
                "bench.safety.period_s = {period_s}: must equal the scenario's ts = {} (sample k is at t_k = k·Ts on both sides)",
                scenario.ts
            );
        }
        let reference = ReferenceGenerator::new(&scenario.reference)
            .map_err(|e| anyhow::anyhow!("scenario: field `reference`: {e}"))?;
        let rec = Scorer::new(&scenario, 0, false)
            .map_err(|e| anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message()))?;
        Ok(Self {
            scenario,
            kind,
            reference,
            rec,
            last: None,
        })
    }

    /// The scoring a bridge config asks for: its `scenario` (at `path`) and `controller`.
    pub fn for_config(
        cfg: &super::config::BridgeNodeConfig,
        path: &std::path::Path,
    ) -> Result<Self> {
        let scenario = Scenario::load(path)
            .map_err(anyhow::Error::new)
            .context("scenario")?;
        let kind = match &cfg.controller {
            None => scenario.controller_kind(None),
            Some(name) => name.parse::<ControllerKind>().map_err(|_| {
                anyhow::anyhow!("controller = {name:?}: not one of ait2fls, at1fls, nastsm, pid")
            })?,
        };
        Self::new(scenario, kind, cfg.bench.safety.period_s)
    }

    /// Control steps of the scenario.
    pub fn steps(&self) -> u64 {
        self.scenario.steps()
    }

    /// δ_d(t) of the scenario, as a ReferenceSample.
    pub fn reference_at(&self, t: f64) -> ReferenceSample {
        crate::reference::to_wire(&self.reference.sample(t))
    }

    /// One period: the measured angle against δ_d(t_k). A failed read holds the last good
    /// reading (none yet: the period is not scored): a bench has no other measurement.
    pub fn record(&mut self, p: &PeriodRecord) {
        if let Some(raw) = p.sample.raw {
            self.last = Some(raw);
        }
        let Some(angle) = self.last else {
            return;
        };
        let truth = Truth {
            angle,
            measured: angle,
            actuator_torque: p.output.torque,
            ..Truth::default()
        };
        let r: Reference = self.reference.sample(p.t);
        let out = ControlOutput {
            tau_sm: p.output.torque,
            ..ControlOutput::default()
        };
        self.rec.record(p.k, p.t, &truth, &r, &out, &[]);
    }

    /// The result in the plant node's shape.
    pub fn finish(&self, report: &BridgeReport, interrupted: bool) -> PlantResult {
        PlantResult {
            scenario: self.scenario.name.clone(),
            controller: self.kind,
            mode: PlantMode::Realtime,
            steps: report.steps,
            metrics: self.rec.report(),
            step_results: self.rec.step_results(),
            diverged: None,
            wall_s: report.wall_s,
            rtt: report.command_rtt,
            realtime: Some(RealtimeStats {
                rate_hz: 1.0 / self.scenario.ts,
                deadline_misses: report.deadline_misses + report.late_commands,
                overruns: report.deadline_misses,
                late: report.late_commands,
                jitter: report.jitter,
            }),
            late: report.late_commands,
            interrupted,
        }
    }
}
