//! `sbw report RECORDING.mcap [--out DIR] [--json]`: metrics and plots from a recording.
//!
//! The recording's `sbw` metadata holds the scenario file; the report rebuilds the scenario's
//! reference generator and the sim's [`Scorer`], and feeds it, for every sample k of the
//! sensor channel (k = the extended header sequence counter, t_k = k·Ts), the recorded angle,
//! the command that answered it and the controller telemetry: the same `record` call as
//! `sbw sim`, so the table, JSON object, CSV and figures have the sim's shape.
//!
//! Reading of the recording: the bus carries the *measured* angle, not the plant's true state,
//! so the report's tracking error is e = y_k − δ_d(t_k) with the sensor reading y_k. For the
//! paper scenarios (noise-free, unbiased sensor) that equals the true error and the metrics
//! equal those of the run; with sensor noise they differ by the noise. The true friction torque,
//! bristle state and rate are not on the bus: those CSV columns are NaN.

use std::path::Path;

use anyhow::{Context, Result, bail};
use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlOutput, Diagnostics};
use sbw_schemas::{ActuatorCommand, CommandMode, ControllerTelemetry, SensorSample};

use sbw_runtime::extend_sequence;

use crate::recorder::{Decoder, Envelope, read_metadata};
use sbw_sim::{ControllerKind, Scenario};
use sbw_sim::{RunResult, Scorer, Truth};

/// What a recording holds, per sample index k.
#[derive(Debug, Default)]
struct Samples {
    delta: Vec<Option<f64>>,
    /// The monotonic clock (s) when sample k was published.
    published: Vec<Option<f64>>,
    torque: Vec<Option<f64>>,
    telemetry: Vec<Option<ControllerTelemetry>>,
}

fn put<T>(v: &mut Vec<Option<T>>, k: usize, x: T) {
    if v.len() <= k {
        v.resize_with(k + 1, || None);
    }
    v[k] = Some(x);
}

/// Reads a recording into a sim-shaped result (with trace).
pub fn analyse(path: &Path) -> Result<RunResult> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (scenario, kind, _) = metadata(&bytes, path)?;
    let s = samples(&bytes)?;
    if s.delta.is_empty() {
        bail!("{}: no sensor samples recorded", path.display());
    }
    score(&scenario, kind, &s)
}

/// The control loop of a recording: its scenario and, per sample k, the measured angle y_k and
/// the command u_k that answered it (NaN where lost; a SafeStop or Disable counts as 0 N·m).
#[derive(Debug, Clone)]
pub struct RecordedLoop {
    /// The scenario of the run.
    pub scenario: Scenario,
    /// Its TOML text as the recording holds it.
    pub scenario_toml: String,
    /// y_k (rad).
    pub angle: Vec<f64>,
    /// u_k (N·m, motor side).
    pub torque: Vec<f64>,
    /// The monotonic clock (s) when sample k was published: on a rig on the clock (realtime)
    /// the instant it was taken, on a lockstep plant only how fast the loop ran.
    pub published: Vec<f64>,
}

/// Reads the loop of a recording.
pub fn recorded_loop(path: &Path) -> Result<RecordedLoop> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (scenario, _, scenario_toml) = metadata(&bytes, path)?;
    let s = samples(&bytes)?;
    if s.delta.is_empty() {
        bail!("{}: no sensor samples recorded", path.display());
    }
    let n = s.delta.len();
    let column = |v: &[Option<f64>]| -> Vec<f64> {
        (0..n)
            .map(|k| v.get(k).copied().flatten().unwrap_or(f64::NAN))
            .collect()
    };
    Ok(RecordedLoop {
        scenario,
        scenario_toml,
        angle: column(&s.delta),
        torque: column(&s.torque),
        published: column(&s.published),
    })
}

/// The scenario, controller and scenario TOML text of the recording's `sbw` metadata record.
fn metadata(bytes: &[u8], path: &Path) -> Result<(Scenario, ControllerKind, String)> {
    let meta = read_metadata(bytes).with_context(|| format!("{}", path.display()))?;
    let text = meta
        .get("scenario_toml")
        .context("metadata has no scenario_toml")?;
    let scenario = Scenario::from_toml_str(text, &format!("{} (scenario_toml)", path.display()))?;
    let kind: ControllerKind = match meta.get("controller") {
        Some(c) => ControllerKind::ALL
            .into_iter()
            .find(|k| k.name() == c)
            .with_context(|| format!("metadata controller = {c:?}: unknown"))?,
        None => scenario.controller.default,
    };
    Ok((scenario, kind, text.clone()))
}

/// The recorded angles, torques and telemetry by sample index.
fn samples(bytes: &[u8]) -> Result<Samples> {
    let mut s = Samples::default();
    let (mut last_sensor, mut last_cmd, mut last_tel) = (None, None, None);
    let mut bad = 0u64;
    let mut decoder = Decoder::new();
    for msg in mcap::MessageStream::new(bytes)? {
        let msg = msg?;
        let topic = msg.channel.topic.as_str();
        let ok = if topic.ends_with("/sensor") {
            decoder.rows::<Envelope<SensorSample>>(&msg).map(|rows| {
                for e in rows {
                    let k = extend_sequence(last_sensor, e.header.sequence);
                    last_sensor = Some(k);
                    put(&mut s.delta, k as usize, e.message.steering_angle);
                    put(
                        &mut s.published,
                        k as usize,
                        e.header.mono_time_ns as f64 * 1e-9,
                    );
                }
            })
        } else if topic.ends_with("/command") {
            decoder.rows::<Envelope<ActuatorCommand>>(&msg).map(|rows| {
                for e in rows {
                    let k = extend_sequence(last_cmd, e.message.answers);
                    last_cmd = Some(k);
                    let tau = match e.message.mode {
                        CommandMode::Run => e.message.torque,
                        CommandMode::SafeStop | CommandMode::Disable => 0.0,
                    };
                    put(&mut s.torque, k as usize, tau);
                }
            })
        } else if topic.ends_with("/telemetry") {
            decoder
                .rows::<Envelope<ControllerTelemetry>>(&msg)
                .map(|rows| {
                    for e in rows {
                        let k = extend_sequence(last_tel, e.message.answers);
                        last_tel = Some(k);
                        put(&mut s.telemetry, k as usize, e.message);
                    }
                })
        } else {
            Ok(())
        };
        if let Err(e) = &ok {
            tracing::debug!(topic, error = %e, "undecodable message");
        }
        bad += u64::from(ok.is_err());
    }
    if bad > 0 {
        tracing::warn!(bad, "messages that did not decode were skipped");
    }
    Ok(s)
}

/// The metrics of the recorded samples, as `sbw sim` scores a run.
fn score(scenario: &Scenario, kind: ControllerKind, s: &Samples) -> Result<RunResult> {
    let theta_len = s
        .telemetry
        .iter()
        .flatten()
        .map(|t| t.theta.len())
        .max()
        .unwrap_or(0);
    let reference = ReferenceGenerator::new(&scenario.reference)
        .map_err(|e| anyhow::anyhow!("reference: {e}"))?;
    let mut rec = Scorer::new(scenario, theta_len, true)
        .map_err(|e| anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message()))?;
    let last_k = s.delta.len() - 1;
    let mut held = ControlOutput::default();
    let mut theta: Vec<f64> = Vec::new();
    let mut missing = 0u64;
    for (k, delta) in s.delta.iter().enumerate() {
        let Some(delta) = *delta else {
            missing += 1;
            continue;
        };
        let t = k as f64 * scenario.ts;
        let r = reference.sample(t);
        // The final sample (t_N) is recorded with the last command, as sim does.
        if k < last_k
            && let Some(tau) = s.torque.get(k).copied().flatten()
        {
            let tel = s.telemetry.get(k).copied().flatten();
            held = output_of(tau, tel.as_ref());
            if let Some(tel) = tel {
                theta.clear();
                theta.extend_from_slice(tel.theta.as_slice());
            }
        }
        let truth = Truth {
            angle: delta,
            rate: f64::NAN,
            measured: delta,
            friction_torque: f64::NAN,
            self_aligning_torque: f64::NAN,
            actuator_torque: held.tau_sm,
            bristle: f64::NAN,
            segment: 0,
        };
        rec.record(k as u64, t, &truth, &r, &held, &theta);
    }
    if missing > 0 {
        tracing::warn!(missing, "sensor samples missing from the recording");
    }
    Ok(RunResult {
        scenario: scenario.name.clone(),
        controller: kind,
        steps: last_k as u64,
        metrics: rec.report(),
        step_results: rec.step_results(),
        diverged: None,
        theta,
        trace: rec.into_trace(),
        wall_s: 0.0,
    })
}

fn output_of(tau: f64, tel: Option<&ControllerTelemetry>) -> ControlOutput {
    let Some(t) = tel else {
        return ControlOutput {
            tau_sm: tau,
            ..ControlOutput::default()
        };
    };
    let norm = t.theta.as_slice().iter().map(|v| v * v).sum::<f64>().sqrt();
    ControlOutput {
        tau_sm: tau,
        diagnostics: Diagnostics {
            e: t.e,
            e_hat: t.e_hat,
            y_tilde: t.y_tilde,
            tau_c: t.tau_c,
            tau_r: t.tau_r,
            tau_fric_hat: f64::NAN,
            zeta: t.zeta,
            nussbaum: f64::NAN,
            varpi_hat: t.varpi_hat,
            sigma: t.sigma,
            theta_norm: norm,
            projection_active: false,
            saturated: false,
            diverged: false,
        },
    }
}
