//! The plant node: the simulated rig side of the loop, a [`RigSide`] run by the runtime's
//! [`RigLoop`] (lockstep or realtime, as the bridge to a bench is).
//!
//! Every step k it calls, in `sbw sim`'s order, `PlantCore::sample` (published as a SensorSample
//! whose header sequence counter identifies k, after the ReferenceSample δ_d(t_k) it is scored
//! against), takes the command the loop hands it,
//! `Scorer::record` on the true state, and `PlantCore::apply` with the commanded torque held
//! over [t_k, t_k+1). The metrics are computed here, on the true tracking error, as `sbw sim`
//! does; the controller's final state stays in the controller. After the last step the state at
//! t_N is sampled, published (so a recording holds every sample the metrics used) and recorded
//! once more, as `sbw sim` does.
//!
//! Modes SafeStop and Disable of a command apply zero torque. In realtime, a Run command
//! answering a sample more than `plant.max_command_lag` periods back is refused (a backlog a
//! transport delivers after a partition would steer on a stale state; counted `late`).
//!
//! **Command-timeout policy.** Realtime: the command in force is held (ZOH) while it is at most
//! `plant.command_hold_s` old (time since it arrived); after that the plant applies zero torque
//! — a steering motor must not keep pushing on the word of a controller that went silent — and
//! counts each such period in `NodeStatus.timeouts`. The next command that arrives is applied
//! again at once. In lockstep a missing command ends the run (exit status 3) after
//! `plant.command_timeout_s`: going on would break determinism.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use sbw_controller::{ControlOutput, Reference};
use sbw_runtime::{
    Flow, LoopSummary, NodeError, Pacing, RigLoop, RigLoopConfig, RigSide, Runtime, StopFlag,
    sim_ns,
};
use sbw_schemas::{
    ActuatorCommand, CommandMode, NodeRole, NodeStatus, ReferenceSample, SensorSample, SensorStatus,
};
use sbw_sim::{ControllerKind, Divergence, Measurement, PlantCore, Scenario, Scorer, Truth};

use crate::config::{NodeConfig, PlantMode, PlantNodeConfig};
use crate::result::write_result;
use crate::result::{DivergenceRecord, PlantResult, RealtimeStats};
use crate::role::{EXIT_DIVERGED, EXIT_TIMEOUT};

/// The simulated plant as the rig side.
#[derive(Debug)]
pub struct SimulatedPlant {
    core: PlantCore,
    scorer: Scorer,
    scenario: String,
    kind: ControllerKind,
    mode: PlantMode,
    hold: Duration,
    max_command_lag: u32,
    /// The torque in force and when its command arrived.
    held: f64,
    command_at: Option<Instant>,
    timeouts: u64,
    /// Measurement and reference of the period being run.
    current: (Measurement, Reference),
    last: ControlOutput,
    diverged: Option<Divergence>,
}

impl SimulatedPlant {
    /// The plant of `scenario`, scored against its reference.
    pub fn new(scenario: &Scenario, kind: ControllerKind, cfg: &PlantNodeConfig) -> Result<Self> {
        let field = |e: sbw_sim::FieldError| {
            anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message())
        };
        Ok(Self {
            core: PlantCore::new(scenario).map_err(field)?,
            scorer: Scorer::new(scenario, 0, false).map_err(field)?,
            scenario: scenario.name.clone(),
            kind,
            mode: cfg.mode,
            hold: Duration::from_secs_f64(cfg.command_hold_s),
            max_command_lag: cfg.max_command_lag,
            held: 0.0,
            command_at: None,
            timeouts: 0,
            current: Default::default(),
            last: ControlOutput::default(),
            diverged: None,
        })
    }
}

/// The SensorSample of measurement `m`. The simulated plant also sends its true friction
/// torque τ_f (the value `sbw sim` hands to `ControlInput::friction_torque`), so a controller
/// given the friction (NASTSM, `friction = "input"`) sees over the bus what it sees in sim.
#[inline]
fn sample_of(m: &Measurement) -> SensorSample {
    SensorSample {
        steering_angle: m.delta,
        motor_angle: None,
        motor_velocity: None,
        status: SensorStatus::Ok,
        friction_torque: m.friction_torque,
    }
}

#[inline]
fn torque_of(c: &ActuatorCommand) -> f64 {
    match c.mode {
        CommandMode::Run => c.torque,
        CommandMode::SafeStop | CommandMode::Disable => 0.0,
    }
}

impl RigSide for SimulatedPlant {
    type Report = PlantResult;

    #[inline]
    fn read(&mut self, k: u64) -> (SensorSample, u64) {
        self.current = self.core.sample(k);
        let m = &self.current.0;
        (sample_of(m), sim_ns(m.t))
    }

    #[inline]
    fn reference(&self) -> Option<ReferenceSample> {
        Some(crate::reference::to_wire(&self.current.1))
    }

    #[inline]
    fn offer(&mut self, c: &ActuatorCommand, latest: u32) -> bool {
        let stale = latest.wrapping_sub(c.answers) > self.max_command_lag;
        if self.mode == PlantMode::Realtime && c.mode == CommandMode::Run && stale {
            return false;
        }
        self.held = torque_of(c);
        if self.mode == PlantMode::Realtime {
            self.command_at = Some(Instant::now());
        }
        true
    }

    #[inline]
    fn apply(&mut self, k: u64, _answered: bool) -> Result<Flow, NodeError> {
        if self.command_at.is_some_and(|at| at.elapsed() > self.hold) {
            // The command-timeout policy: the held command expired.
            self.held = 0.0;
            self.timeouts += 1;
        }
        let out = ControlOutput {
            tau_sm: self.held,
            ..ControlOutput::default()
        };
        let (m, r) = &self.current;
        self.scorer
            .record(k, m.t, &Truth::of(&self.core.plant), r, &out, &[]);
        self.last = out;
        match self.core.apply(k, out.tau_sm) {
            Ok(()) => Ok(Flow::Continue),
            Err(d) => {
                self.diverged = Some(d);
                Ok(Flow::Finish)
            }
        }
    }

    fn status(&self, _summary: &LoopSummary, status: &mut NodeStatus) {
        status.timeouts = self.timeouts;
    }

    fn last_sample(&mut self, n: u64) -> Option<(SensorSample, u64)> {
        self.current = self.core.sample(n);
        let (m, r) = &self.current;
        let truth = Truth::of(&self.core.plant);
        self.scorer.record(n, m.t, &truth, r, &self.last, &[]);
        Some((sample_of(m), sim_ns(m.t)))
    }

    fn safe_state(&mut self) {
        self.held = 0.0;
    }

    fn report(&mut self, s: &LoopSummary) -> PlantResult {
        let realtime = (self.mode == PlantMode::Realtime).then(|| RealtimeStats {
            rate_hz: 1.0 / self.core.ts(),
            deadline_misses: s.unanswered + s.overruns,
            overruns: s.overruns,
            late: s.late,
            jitter: s.jitter,
        });
        PlantResult {
            scenario: self.scenario.clone(),
            controller: self.kind,
            mode: self.mode,
            steps: s.steps,
            metrics: self.scorer.report(),
            step_results: self.scorer.step_results(),
            diverged: self.diverged.clone().map(DivergenceRecord::from),
            wall_s: s.wall_s,
            rtt: s.rtt,
            realtime,
            late: s.late,
            interrupted: s.interrupted,
        }
    }
}

/// The loop settings of a plant node running `steps` steps of period `ts` (a validated config
/// and a period of at most 1 s: no `Duration` arithmetic here can overflow).
pub fn loop_config(p: &PlantNodeConfig, ts: f64, steps: u64) -> RigLoopConfig {
    let period = Duration::from_secs_f64(ts);
    let spin = Duration::from_micros(p.spin_us);
    let (pacing, steps) = match p.mode {
        PlantMode::Lockstep => (
            Pacing::Lockstep {
                command_timeout: Duration::from_secs_f64(p.command_timeout_s),
            },
            steps,
        ),
        PlantMode::Realtime => (
            Pacing::Realtime {
                period,
                answer_window: period.saturating_sub(spin),
                spin,
            },
            p.max_steps.map_or(steps, |m| m.min(steps)),
        ),
    };
    RigLoopConfig {
        pacing,
        steps: Some(steps),
        wait_for_subscriber: true,
        start_timeout: Duration::from_secs_f64(p.start_timeout_s),
        settle: Duration::from_millis(p.settle_ms),
        stop_rig_at_end: p.stop_rig_at_end,
    }
}

/// Runs the plant node until the scenario ends or it is stopped.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let scenario = cfg.load_scenario()?;
    let kind = cfg.kind(&scenario);
    let mut header = cfg.header();
    // On the clock, the control path never waits for a slow subscriber.
    header.bus.realtime |= cfg.plant.mode == PlantMode::Realtime;
    let mut runtime = Runtime::open(&header, NodeRole::Plant, stop.clone())?;
    let plant = SimulatedPlant::new(&scenario, kind, &cfg.plant)?;
    let config = loop_config(&cfg.plant, scenario.ts, scenario.steps());
    let mut node = RigLoop::open(plant, config, runtime.bus(), runtime.header())?;
    tracing::info!(steps = scenario.steps(), mode = ?cfg.plant.mode, "plant ready");
    let result = match runtime.run(&mut node, &cfg.start()) {
        Ok((result, _)) => result,
        Err(e @ NodeError::CommandTimeout { .. }) => {
            tracing::error!("plant loop failed: {e}");
            eprintln!("error: plant: {e}");
            return Ok(ExitCode::from(EXIT_TIMEOUT));
        }
        Err(e) => return Err(e.into()),
    };
    if let Some(path) = &cfg.plant.result {
        write_result(path, &result)?;
    }
    tracing::info!(steps = result.steps, wall_s = result.wall_s, "plant done");
    Ok(if result.diverged.is_some() {
        ExitCode::from(EXIT_DIVERGED)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_modes_apply_zero_torque() {
        let c = |mode| ActuatorCommand {
            torque: 5.0,
            mode,
            answers: 0,
        };
        assert_eq!(torque_of(&c(CommandMode::Run)), 5.0);
        assert_eq!(torque_of(&c(CommandMode::SafeStop)), 0.0);
        assert_eq!(torque_of(&c(CommandMode::Disable)), 0.0);
    }
}
