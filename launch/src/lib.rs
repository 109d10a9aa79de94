//! `sbw run [MANIFEST]`: the process graph of a manifest as separate OS processes.
//!
//! 1. Every node's config file is loaded and completed with the manifest's rig, scenario,
//!    controller, plant mode and bus (transport; for Zenoh, node i listens on
//!    `tcp/127.0.0.1:(zenoh_port + i)` and connects to every node started before it, so the
//!    graph is a full mesh with multicast scouting off); the completed files go to a run
//!    directory and each node is started as `<current exe> node ROLE --config FILE`.
//! 2. The launcher (itself a bus node) waits until every node announced Ready on its status
//!    topic, then sends `Control::Start` (repeated until the plant reports Running) — so the
//!    controller and the recorder are subscribed before the first sample.
//! 3. It supervises: exit statuses (a failed node is restarted per its policy or stops the
//!    graph), SIGINT / SIGTERM become a `Control::Stop` to the rig and, after
//!    `stop_timeout_s`, SIGTERM and then SIGKILL to the children. Progress (the plant's
//!    simulation time from its heartbeats) goes to stderr.
//! 4. When the plant exits it has sent `Control::Stop`; the others get `stop_timeout_s` to
//!    finish (the recorder drains and closes its MCAP file). iceoryx2 resources of dead nodes
//!    are cleaned at the end. The plant's result file gives the table or JSON object, the same
//!    as `sbw sim` prints.

pub mod hil;
pub mod manifest;
pub mod netns;
pub mod supervisor;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, TransportKind};
use sbw_schemas::{Control, ControlCommand, NodeState, NodeStatus, Signal, Topic};

pub use manifest::{Manifest, ManifestNode, RestartPolicy};
use supervisor::Children;

use sbw_nodes::result::PlantResult;
use sbw_nodes::{EXIT_DIVERGED, NodeConfig, PlantMode, Role, StartPolicy};
use sbw_runtime::StopFlag;
use sbw_sim::ControllerKind;

/// Default manifest of `sbw run`.
pub const DEFAULT_MANIFEST: &str = "deploy/launch/local.toml";

/// Source id of the launcher on the bus.
pub const LAUNCHER_NODE_ID: u32 = 1000;

/// Command-line overrides of a manifest.
#[derive(Clone, Debug, Default)]
pub struct LaunchOptions {
    /// Transport instead of the manifest's.
    pub transport: Option<TransportKind>,
    /// Rig name instead of the manifest's (unique names keep runs apart).
    pub rig: Option<String>,
    /// Scenario instead of the manifest's.
    pub scenario: Option<PathBuf>,
    /// Controller instead of the manifest's (and the scenario's).
    pub controller: Option<ControllerKind>,
    /// Plant mode instead of the manifest's.
    pub mode: Option<PlantMode>,
    /// First Zenoh port instead of the manifest's.
    pub zenoh_port: Option<u16>,
    /// Directory of the recording (default `out/<manifest name>`).
    pub out: Option<PathBuf>,
    /// Leave out the recorder nodes (benchmarks).
    pub no_recorder: bool,
    /// Realtime: stop the plant after this many steps.
    pub max_steps: Option<u64>,
    /// Show progress on stderr.
    pub progress: bool,
}

/// What a launch produced.
#[derive(Debug)]
pub struct Outcome {
    /// The plant's result.
    pub plant: PlantResult,
    /// The MCAP file, if a recorder ran.
    pub recording: Option<PathBuf>,
    /// Run directory (node configs, result file).
    pub run_dir: PathBuf,
    /// Exit statuses of the nodes (name, status).
    pub exits: Vec<(String, Option<std::process::ExitStatus>)>,
}

/// The completed node configs of a launch, written into `run_dir`.
#[derive(Debug)]
struct Plan {
    /// Bus nodes (a bridge has its own config format: None).
    nodes: Vec<(ManifestNode, Option<NodeConfig>, PathBuf)>,
    /// Emulators (no bus): started first, waited for until their Modbus port or pty is up.
    emulators: Vec<crate::hil::PlannedEmulator>,
    launcher_bus: sbw_bus::BusConfig,
    rig: String,
    result: PathBuf,
    recording: Option<PathBuf>,
    steps: u64,
    duration: f64,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).with_context(|| format!("{}: not found", p.display()))
}

fn plan(m: &Manifest, o: &LaunchOptions, run_dir: &Path) -> Result<Plan> {
    let transport = o.transport.unwrap_or(m.transport);
    if transport == TransportKind::Inproc {
        bail!("transport = \"inproc\" cannot connect separate processes: use iceoryx2 or zenoh");
    }
    let rig = o.rig.clone().unwrap_or_else(|| m.rig.clone());
    sbw_schemas::validate_name("rig", &rig).map_err(|e| anyhow::anyhow!("rig = {rig:?}: {e}"))?;
    let scenario_path = absolute(o.scenario.as_deref().unwrap_or(&m.scenario))?;
    let scenario = sbw_sim::Scenario::load(&scenario_path)?;
    let port = o.zenoh_port.unwrap_or(m.zenoh_port);
    let mode = o.mode.unwrap_or(m.mode);
    let bus_nodes = m.bus_nodes(o.no_recorder, port);
    let nodes: Vec<&ManifestNode> = bus_nodes.iter().map(|(n, _)| *n).collect();
    let names: Vec<String> = nodes.iter().map(|n| n.name().to_owned()).collect();
    let endpoint = |i: usize| bus_nodes[i].1.clone();
    let out_dir = o
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&m.name));
    let result = run_dir.join("plant-result.json");
    let mut recording = None;
    let mut planned = Vec::new();
    for (i, n) in nodes.iter().enumerate() {
        let mut cfg = match n.role {
            Role::Bridge => crate::hil::placeholder_node_config(),
            _ => NodeConfig::load(&n.config)?,
        };
        cfg.name = n.name().to_owned();
        cfg.rig = rig.clone();
        cfg.node_id = i as u32 + 1;
        cfg.scenario = scenario_path.clone();
        if let Some(c) = o.controller.or(m.controller) {
            cfg.controller_kind = Some(c);
        }
        let mut bus = m.bus.clone();
        bus.transport = transport;
        bus.zenoh.multicast_scouting = false;
        bus.zenoh.listen = vec![endpoint(i)];
        bus.zenoh.connect = (0..i).map(endpoint).collect();
        // A node's own plan, else the manifest's `[bus] faults`; one counter file per node.
        if let Some(f) = n.faults.clone().or_else(|| bus.faults.clone()) {
            std::fs::create_dir_all(&out_dir)
                .with_context(|| format!("creating {}", out_dir.display()))?;
            bus.faults = Some(absolute(&f)?);
            bus.faults_report = Some(absolute(&out_dir)?.join(format!("{}-faults.json", n.name())));
        }
        cfg.bus = bus;
        match n.role {
            Role::Plant => {
                cfg.plant.mode = mode;
                cfg.plant.start = StartPolicy::Control;
                cfg.plant.wait_for = names.iter().filter(|x| **x != cfg.name).cloned().collect();
                cfg.plant.result = Some(result.clone());
                cfg.plant.stop_rig_at_end = true;
                cfg.plant.start_timeout_s = cfg.plant.start_timeout_s.max(m.start_timeout_s);
                if o.max_steps.is_some() {
                    cfg.plant.max_steps = o.max_steps;
                }
            }
            Role::Recorder => {
                std::fs::create_dir_all(&out_dir)
                    .with_context(|| format!("creating {}", out_dir.display()))?;
                let file = absolute(&out_dir)?.join(format!("{rig}.mcap"));
                cfg.recorder.output = file.clone();
                cfg.recorder.nodes = names.clone();
                recording = Some(file);
            }
            // A lockstep plant pauses whenever it likes (and the launcher, a recorder or the
            // machine may hold it up): that is no missing sample, so no SafeStop.
            Role::Controller if mode == PlantMode::Lockstep => {
                cfg.controller.safe_after_missed = 0;
            }
            Role::Controller | Role::Echo | Role::Emulator => {}
            Role::Bridge => {
                let path = run_dir.join(format!("{}.toml", cfg.name));
                crate::hil::plan_bridge(
                    mode,
                    &n.config,
                    &cfg.name,
                    &rig,
                    cfg.node_id,
                    &scenario_path,
                    m.controller,
                    cfg.bus.clone(),
                    &result,
                    o.max_steps,
                    &path,
                )
                .with_context(|| format!("node {}", cfg.name))?;
                planned.push(((*n).clone(), None, path));
                continue;
            }
        }
        cfg.validate()
            .with_context(|| format!("node {} ({})", cfg.name, n.config.display()))?;
        let path = run_dir.join(format!("{}.toml", cfg.name));
        std::fs::write(
            &path,
            toml::to_string(&cfg).context("serialising a node config")?,
        )
        .with_context(|| format!("writing {}", path.display()))?;
        planned.push(((*n).clone(), Some(cfg), path));
    }
    let mut launcher_bus = m.bus.clone();
    launcher_bus.faults = None; // the launcher is the test harness, never faulted
    launcher_bus.faults_report = None;
    launcher_bus.transport = transport;
    launcher_bus.zenoh.multicast_scouting = false;
    launcher_bus.zenoh.listen = Vec::new();
    launcher_bus.zenoh.connect = (0..planned.len()).map(endpoint).collect();
    let steps = match (mode, o.max_steps) {
        (PlantMode::Realtime, Some(s)) => s.min(scenario.steps()),
        _ => scenario.steps(),
    };
    let emulators = m
        .nodes
        .iter()
        .filter(|n| n.role == Role::Emulator)
        .map(|n| {
            let out = run_dir.join(format!("{}.toml", n.name()));
            crate::hil::plan_emulator(&n.config, n.name(), &scenario_path, &out)
                .with_context(|| format!("node {}", n.name()))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Plan {
        nodes: planned,
        emulators,
        launcher_bus,
        rig,
        result,
        recording,
        steps,
        duration: steps as f64 * scenario.ts,
    })
}

/// A fresh run directory under the system's temporary directory.
fn run_dir(rig: &str) -> Result<PathBuf> {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!("sbw-run-{rig}-{}-{stamp}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Runs the graph of `m` to the end (or until `stop`).
pub fn run_graph(m: &Manifest, o: &LaunchOptions, stop: &StopFlag) -> Result<Outcome> {
    let dir = run_dir(o.rig.as_deref().unwrap_or(&m.rig))?;
    let plan = plan(m, o, &dir)?;
    let exe = std::env::current_exe().context("finding the sbw executable")?;
    let transport = plan.launcher_bus.transport;
    if transport == TransportKind::Iceoryx2 {
        clean_iceoryx2();
    }
    let bus =
        Bus::new(&plan.launcher_bus, LAUNCHER_NODE_ID).context("opening the launcher's bus")?;
    let mut statuses = Vec::new();
    for (n, _, _) in &plan.nodes {
        statuses.push(bus.subscriber::<NodeStatus>(&Topic::status(&plan.rig, n.name())?)?);
    }
    let mut control = bus.publisher::<Control>(&Topic::new(&plan.rig, Signal::Control)?)?;

    // Emulators first (no bus): a bridge connects to its drive when it starts.
    let mut emulators = Children::default();
    let up_by = Instant::now() + Duration::from_secs_f64(m.start_timeout_s);
    for e in &plan.emulators {
        emulators.start(&exe, &e.name, Role::Emulator, &e.path)?;
        crate::hil::wait_emulator(e, up_by, || !emulators.poll().is_empty())?;
    }
    let mut children = Children::default();
    for (n, _, path) in &plan.nodes {
        children.start_in(&exe, n.name(), n.role, path, n.netns.as_deref())?;
    }
    let plant_ix = plan
        .nodes
        .iter()
        .position(|(n, _, _)| matches!(n.role, Role::Plant | Role::Bridge))
        .context("no rig-side node (plant or bridge)")?;

    // Ready handshake.
    let deadline = Instant::now() + Duration::from_secs_f64(m.start_timeout_s);
    let mut ready = vec![false; plan.nodes.len()];
    while !ready.iter().all(|r| *r) {
        if stop.is_set() {
            children.signal_all(rustix::process::Signal::TERM);
            children.shut_down(Duration::from_secs_f64(m.stop_timeout_s));
            bail!("interrupted before the start");
        }
        for (i, sub) in statuses.iter_mut().enumerate() {
            while let Some(s) = sub.try_recv()? {
                if matches!(s.message.state, NodeState::Ready | NodeState::Running) {
                    ready[i] = true;
                }
            }
        }
        if let Some(&i) = children.poll().first() {
            let p = &children.procs[i];
            bail!(
                "node {} exited before it was ready ({:?}); its log is above",
                p.name,
                p.status
            );
        }
        if Instant::now() >= deadline {
            let missing: Vec<&str> = plan
                .nodes
                .iter()
                .zip(&ready)
                .filter(|(_, r)| !**r)
                .map(|((n, _, _), _)| n.name())
                .collect();
            bail!(
                "nodes {missing:?} not ready within start_timeout_s = {} s",
                m.start_timeout_s
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    tracing::info!("all nodes ready: start");

    // Start, repeated until the plant runs.
    let start = Control {
        command: ControlCommand::Start,
        target: None,
    };
    let stopc = Control {
        command: ControlCommand::Stop,
        target: None,
    };
    let mut plant_running = false;
    let mut last_start = Instant::now() - Duration::from_secs(1);
    let progress =
        sbw_studies::progress::Progress::new(plan.steps, &format!("run {}", m.name), o.progress);
    let plain_progress = o.progress && !std::io::stderr().is_terminal();
    let mut shown = 0u64;
    let mut last_line = Instant::now();
    let mut plant_exit = None;
    let mut interrupted = false;
    let ts = if plan.steps > 0 {
        plan.duration / plan.steps as f64
    } else {
        1.0
    };
    loop {
        let now = Instant::now();
        if !plant_running && now.duration_since(last_start) >= Duration::from_millis(100) {
            control.publish(&start, 0)?;
            last_start = now;
        }
        for (i, sub) in statuses.iter_mut().enumerate() {
            while let Some(s) = sub.try_recv()? {
                if i == plant_ix {
                    if s.message.state == NodeState::Running {
                        plant_running = true;
                    }
                    let k = ((s.header.sim_time_ns as f64 * 1e-9) / ts).round() as u64;
                    if k > shown {
                        progress.inc(k - shown);
                        shown = k;
                    }
                }
            }
        }
        if plain_progress && now.duration_since(last_line) >= Duration::from_secs(10) {
            eprintln!(
                "sbw run: t = {:.1} s of {:.1} s",
                shown as f64 * ts,
                plan.duration
            );
            last_line = now;
        }
        for i in children.poll() {
            let p = &children.procs[i];
            if i == plant_ix {
                plant_exit = p.status;
                continue;
            }
            let ok = p.status.is_some_and(|s| s.success());
            if plant_exit.is_some() || ok {
                continue;
            }
            let (n, _, _) = &plan.nodes[i];
            if n.restart == RestartPolicy::OnFailure && p.restarts < n.max_restarts {
                tracing::warn!(node = %p.name, status = ?p.status, "node failed: restarting it");
                // A killed node leaves its iceoryx2 ports behind (a full subscriber buffer,
                // publisher slots): remove them so that the new process can open its services
                // and publishers stop delivering to the dead one.
                if transport == TransportKind::Iceoryx2 {
                    clean_iceoryx2();
                }
                children.restart(&exe, i)?;
            } else {
                let msg = format!("node {} failed ({:?})", p.name, p.status);
                control.publish(&stopc, 0)?;
                children.shut_down(Duration::from_secs_f64(m.stop_timeout_s));
                bail!("{msg}; the graph was stopped (restart = {:?})", n.restart);
            }
        }
        if let Some(&i) = emulators.poll().first() {
            let p = &emulators.procs[i];
            let msg = format!("emulator {} exited ({:?})", p.name, p.status);
            control.publish(&stopc, 0)?;
            children.shut_down(Duration::from_secs_f64(m.stop_timeout_s));
            bail!("{msg}; the graph was stopped");
        }
        if plant_exit.is_some() {
            break;
        }
        if stop.is_set() && !interrupted {
            interrupted = true;
            tracing::warn!("interrupted: stopping the graph");
            control.publish(&stopc, 0)?;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    progress.finish();
    // The plant sent Stop; send it again for nodes that joined late, then reap.
    control.publish(&stopc, 0)?;
    children.shut_down(Duration::from_secs_f64(m.stop_timeout_s));
    // Emulators serve until told to stop.
    emulators.signal_all(rustix::process::Signal::TERM);
    emulators.shut_down(Duration::from_secs_f64(m.stop_timeout_s));
    let exits: Vec<(String, Option<std::process::ExitStatus>)> = children
        .procs
        .iter()
        .map(|p| (p.name.clone(), p.status))
        .collect();
    drop(children);
    if transport == TransportKind::Iceoryx2 {
        clean_iceoryx2();
    }
    let status = plant_exit.context("plant exit status unknown")?;
    let text = std::fs::read_to_string(&plan.result).with_context(|| {
        format!(
            "the plant ({status}) wrote no result to {}; its log is above",
            plan.result.display()
        )
    })?;
    let plant: PlantResult = serde_json::from_str(&text).context("reading the plant's result")?;
    for (name, st) in &exits {
        if !st.is_some_and(|s| s.success() || s.code() == Some(i32::from(EXIT_DIVERGED))) {
            tracing::warn!(node = %name, status = ?st, "node did not exit cleanly");
        }
    }
    Ok(Outcome {
        plant,
        recording: plan.recording,
        run_dir: dir,
        exits,
    })
}

fn clean_iceoryx2() {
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
