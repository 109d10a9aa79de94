//! The running process graph of a launch: start, the Ready handshake, the Start, supervision,
//! and the end.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, Publisher, Subscriber, TransportKind};
use sbw_nodes::recorder::RecordingSummary;
use sbw_nodes::result::PlantResult;
use sbw_nodes::{EXIT_DIVERGED, Role};
use sbw_runtime::StopFlag;
use sbw_schemas::{Control, ControlCommand, NodeState, NodeStatus, Signal, Topic};
use sbw_studies::progress::Progress;

use crate::manifest::{Manifest, RestartPolicy};
use crate::options::{LAUNCHER_NODE_ID, LaunchOptions, Outcome};
use crate::plan::Plan;
use crate::supervisor::Children;

const START: Control = Control {
    command: ControlCommand::Start,
    target: None,
};
const STOP: Control = Control {
    command: ControlCommand::Stop,
    target: None,
};

/// The launcher's ports and processes.
pub(crate) struct Graph<'a> {
    m: &'a Manifest,
    plan: Plan,
    exe: PathBuf,
    statuses: Vec<Subscriber<NodeStatus>>,
    control: Publisher<Control>,
    children: Children,
    emulators: Children,
    rig_side: usize,
    /// When the rig side's process last started: statuses of an earlier one do not count.
    rig_started: Instant,
    // Kept open: the ports above live on it.
    _bus: Bus,
}

/// Where the rig side's progress stands.
struct Watch {
    progress: Progress,
    plain: bool,
    shown: u64,
    last_line: Instant,
    ts: f64,
}

impl<'a> Graph<'a> {
    /// The launcher's bus, a status subscriber per node and the control publisher.
    pub(crate) fn open(m: &'a Manifest, plan: Plan) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the sbw executable")?;
        if plan.launcher_bus.transport == TransportKind::Iceoryx2 {
            clean_iceoryx2();
        }
        let bus =
            Bus::new(&plan.launcher_bus, LAUNCHER_NODE_ID).context("opening the launcher's bus")?;
        let mut statuses = Vec::new();
        for (n, _, _) in &plan.nodes {
            statuses.push(bus.subscriber::<NodeStatus>(&Topic::status(&plan.rig, n.name())?)?);
        }
        let control = bus.publisher::<Control>(&Topic::new(&plan.rig, Signal::Control)?)?;
        let rig_side = plan
            .nodes
            .iter()
            .position(|(n, _, _)| matches!(n.role, Role::Plant | Role::Bridge))
            .context("no rig-side node (plant or bridge)")?;
        Ok(Self {
            m,
            plan,
            exe,
            statuses,
            control,
            children: Children::default(),
            emulators: Children::default(),
            rig_side,
            rig_started: Instant::now(),
            _bus: bus,
        })
    }

    fn stop_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.m.stop_timeout_s)
    }

    /// Emulators first (no bus: a bridge connects to its drive when it starts), then the nodes.
    pub(crate) fn start_processes(&mut self) -> Result<()> {
        let up_by = Instant::now() + Duration::from_secs_f64(self.m.start_timeout_s);
        for e in &self.plan.emulators {
            self.emulators
                .start(&self.exe, &e.name, Role::Emulator, &e.path)?;
            let emulators = &mut self.emulators;
            crate::hil::wait_emulator(e, up_by, || !emulators.poll().is_empty())?;
        }
        for (n, _, path) in &self.plan.nodes {
            self.children
                .start_in(&self.exe, n.name(), n.role, path, n.netns.as_deref())?;
        }
        Ok(())
    }

    /// Waits until every node announced Ready (or Running).
    pub(crate) fn wait_ready(&mut self, stop: &StopFlag) -> Result<()> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.m.start_timeout_s);
        let mut ready = vec![false; self.plan.nodes.len()];
        while !ready.iter().all(|r| *r) {
            if stop.is_set() {
                self.children.signal_all(rustix::process::Signal::TERM);
                self.children.shut_down(self.stop_timeout());
                bail!("interrupted before the start");
            }
            for (i, sub) in self.statuses.iter_mut().enumerate() {
                while let Some(s) = sub.try_recv()? {
                    ready[i] |= matches!(s.message.state, NodeState::Ready | NodeState::Running);
                }
            }
            if let Some(&i) = self.children.poll().first() {
                let p = &self.children.procs[i];
                bail!(
                    "node {} exited before it was ready ({:?}); its log is above",
                    p.name,
                    p.status
                );
            }
            if Instant::now() >= deadline {
                let missing: Vec<&str> = self
                    .plan
                    .nodes
                    .iter()
                    .zip(&ready)
                    .filter(|(_, r)| !**r)
                    .map(|((n, _, _), _)| n.name())
                    .collect();
                bail!(
                    "nodes {missing:?} not ready within start_timeout_s = {} s",
                    self.m.start_timeout_s
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        tracing::info!("all nodes ready: start");
        Ok(())
    }

    /// Start (repeated until the rig side runs), then supervision until the rig side exits;
    /// its exit status.
    pub(crate) fn supervise(&mut self, o: &LaunchOptions, stop: &StopFlag) -> Result<ExitStatus> {
        let mut watch = Watch {
            progress: Progress::new(self.plan.steps, &format!("run {}", self.m.name), o.progress),
            plain: o.progress && !std::io::stderr().is_terminal(),
            shown: 0,
            last_line: Instant::now(),
            ts: match self.plan.steps {
                0 => 1.0,
                n => self.plan.duration / n as f64,
            },
        };
        let mut running = false;
        let mut last_start = Instant::now() - Duration::from_secs(1);
        let mut interrupted = false;
        loop {
            let now = Instant::now();
            if !running && now.duration_since(last_start) >= Duration::from_millis(100) {
                self.control.publish(&START, 0)?;
                last_start = now;
            }
            running |= self.read_statuses(&mut watch)?;
            let rig_started = self.rig_started;
            if let Some(status) = self.check_processes()? {
                watch.progress.finish();
                return Ok(status);
            }
            // A restarted rig side waits for Start again.
            running &= self.rig_started == rig_started;
            if stop.is_set() && !interrupted {
                interrupted = true;
                tracing::warn!("interrupted: stopping the graph");
                self.control.publish(&STOP, 0)?;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Reads every status; true when the rig side reports Running. Shows its progress.
    fn read_statuses(&mut self, w: &mut Watch) -> Result<bool> {
        let mut running = false;
        for (i, sub) in self.statuses.iter_mut().enumerate() {
            while let Some(s) = sub.try_recv()? {
                if i != self.rig_side {
                    continue;
                }
                let uptime = Duration::from_millis(s.message.uptime_ms);
                running |=
                    s.message.state == NodeState::Running && uptime <= self.rig_started.elapsed();
                let k = ((s.header.sim_time_ns as f64 * 1e-9) / w.ts).round() as u64;
                if k > w.shown {
                    w.progress.inc(k - w.shown);
                    w.shown = k;
                }
            }
        }
        if w.plain && w.last_line.elapsed() >= Duration::from_secs(10) {
            eprintln!(
                "sbw run: t = {:.1} s of {:.1} s",
                w.shown as f64 * w.ts,
                self.plan.duration
            );
            w.last_line = Instant::now();
        }
        Ok(running)
    }

    /// Reaps exited processes: restarts a failed node per its policy, or stops the graph;
    /// the rig side's exit status once it exited.
    fn check_processes(&mut self) -> Result<Option<ExitStatus>> {
        let mut rig_exit = None;
        for i in self.children.poll() {
            let p = &self.children.procs[i];
            let failed = !p.status.is_some_and(|s| s.success());
            let (n, _, _) = &self.plan.nodes[i];
            let may_restart = n.restart == RestartPolicy::OnFailure && p.restarts < n.max_restarts;
            if i == self.rig_side {
                // A realtime rig side that failed starts again (validated: never in lockstep)
                // and is sent Start again; the others keep running and answer its new samples.
                if failed && may_restart {
                    self.restart(i)?;
                    self.rig_started = Instant::now();
                } else {
                    rig_exit = p.status;
                }
                continue;
            }
            if rig_exit.is_some() || !failed {
                continue;
            }
            if may_restart {
                self.restart(i)?;
            } else {
                let msg = format!("node {} failed ({:?})", p.name, p.status);
                let restart = n.restart;
                self.control.publish(&STOP, 0)?;
                self.children.shut_down(self.stop_timeout());
                bail!("{msg}; the graph was stopped (restart = {restart:?})");
            }
        }
        if let Some(&i) = self.emulators.poll().first() {
            let p = &self.emulators.procs[i];
            let msg = format!("emulator {} exited ({:?})", p.name, p.status);
            self.control.publish(&STOP, 0)?;
            self.children.shut_down(self.stop_timeout());
            bail!("{msg}; the graph was stopped");
        }
        Ok(rig_exit)
    }

    /// Starts failed node `i` again.
    fn restart(&mut self, i: usize) -> Result<()> {
        let p = &self.children.procs[i];
        tracing::warn!(node = %p.name, status = ?p.status, "node failed: restarting it");
        // A killed node leaves its iceoryx2 ports behind (a full subscriber buffer, publisher
        // slots): remove them so that the new process can open its services and publishers
        // stop delivering to the dead one.
        if self.plan.launcher_bus.transport == TransportKind::Iceoryx2 {
            clean_iceoryx2();
        }
        self.children.restart(&self.exe, i)
    }

    /// After the rig side exited: Stop again (for nodes that joined late), reap everything,
    /// clean, and read the results.
    pub(crate) fn finish(mut self, rig_exit: ExitStatus, run_dir: PathBuf) -> Result<Outcome> {
        self.control.publish(&STOP, 0)?;
        self.children.shut_down(self.stop_timeout());
        // Emulators serve until told to stop.
        self.emulators.signal_all(rustix::process::Signal::TERM);
        self.emulators.shut_down(self.stop_timeout());
        let exits: Vec<(String, Option<ExitStatus>)> = self
            .children
            .procs
            .iter()
            .map(|p| (p.name.clone(), p.status))
            .collect();
        self.children.kill_all();
        if self.plan.launcher_bus.transport == TransportKind::Iceoryx2 {
            clean_iceoryx2();
        }
        let text = std::fs::read_to_string(&self.plan.result).with_context(|| {
            format!(
                "the rig side ({rig_exit}) wrote no result to {}; its log is above",
                self.plan.result.display()
            )
        })?;
        let plant: PlantResult =
            serde_json::from_str(&text).context("reading the rig side's result")?;
        for (name, st) in &exits {
            if !st.is_some_and(|s| s.success() || s.code() == Some(i32::from(EXIT_DIVERGED))) {
                tracing::warn!(node = %name, status = ?st, "node did not exit cleanly");
            }
        }
        Ok(Outcome {
            plant,
            recordings: read_recordings(&self.plan),
            recording: self.plan.recording.clone(),
            run_dir,
            exits,
        })
    }
}

/// The recorders' summaries (a recorder that failed wrote none: warned).
fn read_recordings(plan: &Plan) -> Vec<RecordingSummary> {
    let mut v = Vec::new();
    for (n, cfg, _) in &plan.nodes {
        let report = cfg.as_ref().and_then(|c| c.recorder.report.as_ref());
        let (Role::Recorder, Some(path)) = (n.role, report) else {
            continue;
        };
        let read = std::fs::read_to_string(path)
            .map_err(anyhow::Error::new)
            .and_then(|t| Ok(serde_json::from_str::<RecordingSummary>(&t)?));
        match read {
            Ok(s) => v.push(s),
            Err(e) => {
                tracing::warn!(node = %n.name(), "no recording summary ({e:#}): the recorder failed");
            }
        }
    }
    v
}

/// Removes the iceoryx2 resources of dead processes.
pub(crate) fn clean_iceoryx2() {
    match sbw_bus::cleanup_dead_nodes() {
        Ok(c) if c.cleaned > 0 || c.failed > 0 => {
            tracing::info!(
                cleaned = c.cleaned,
                failed = c.failed,
                "iceoryx2: stale resources of dead nodes"
            );
        }
        Ok(_) => {}
        Err(e) => tracing::warn!("iceoryx2 cleanup: {e}"),
    }
}
