//! One matrix case over one transport: a short `sbw run` of the case's graph as a child
//! process, with the case's fault plans on its nodes, a kill or garbage injected by this
//! process, and every observation the pass criteria need.
//!
//! The child is `sbw run <case manifest> --json --out <case dir>` in its own process group (so
//! a run that overstays `timeout_s` is killed with every node), its stderr (the launcher's and
//! every node's) goes to `<case dir>/stderr.log` and is scanned for panics. This process also
//! opens the rig's bus (before the launcher, as the launcher does before its nodes) to see the
//! plant's status (the time origin of kills and garbage) and to publish garbage frames.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, BusConfig, FaultCounts, FaultReport, RawPublisher, TransportKind};
use sbw_schemas::{E2eCounters, NodeState, NodeStatus, Signal, Topic};
use serde::Serialize;

use super::matrix::{Case, ExitExpect, Matrix, SafeWithin};
use super::observe::{Continuity, Recording, alive, children_of};
use sbw_launch::netns::{End, VethLink};
use sbw_launch::{LAUNCHER_NODE_ID, Manifest};
use sbw_nodes::Role;

/// Source id of `sbw faults` on the bus (status watcher and garbage publisher).
pub const FAULTS_NODE_ID: u32 = 1001;

/// One node's final state as the recording shows it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct NodeSummary {
    /// Last state reported.
    pub state: String,
    /// Whether it ever reported Degraded.
    pub degraded: bool,
    /// Whether it ever reported SafeState.
    pub safe_state: bool,
    /// Its end-to-end counters (last status).
    pub e2e: E2eCounters,
    /// Deadline misses (last status).
    pub deadline_misses: u64,
    /// Input timeouts acted on (last status).
    pub timeouts: u64,
    /// Interventions of a safety envelope (sum, last status).
    pub interventions: u64,
}

/// Everything observed in one run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Observed {
    /// Exit status of `sbw run` (none: killed by a signal or timed out).
    pub exit_code: Option<i32>,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// Whether it overstayed `timeout_s`.
    pub timed_out: bool,
    /// Control steps (from the metrics object).
    pub steps: Option<u64>,
    /// Overall MAE of the true tracking error (rad).
    pub mae: Option<f64>,
    /// MAE / the fault-free run's MAE over the same transport.
    pub mae_ratio: Option<f64>,
    /// Rig side: last command → safe reaction (ms).
    pub time_to_safe_ms: Option<f64>,
    /// The bound it was held to (ms).
    pub safe_bound_ms: Option<f64>,
    /// Injected by each node's fault layer (every topic and side).
    pub injected: BTreeMap<String, FaultCounts>,
    /// Garbage frames this process published, per topic signal.
    pub garbage: BTreeMap<String, u64>,
    /// Recorder: continuity per topic.
    pub recorder: BTreeMap<String, Continuity>,
    /// Per node, from its last recorded status.
    pub nodes: BTreeMap<String, NodeSummary>,
    /// Commands (mode Run) and telemetry answering a sample the E2E check had rejected.
    pub answers_to_rejected: u64,
    /// Sources in the recording that are no node of the graph.
    pub foreign_sources: Vec<u32>,
    /// Node killed, and when (s after the plant ran).
    pub killed: Option<String>,
    /// The namespace link cut, and when (s after the plant ran).
    pub partitioned: Option<String>,
    /// Nodes started more than once.
    pub restarted: Vec<String>,
    /// `panicked at` lines in the stderr of the run.
    pub panics: u64,
    /// Processes of the run still alive after it ended (killed then).
    pub leftover: Vec<u32>,
    /// iceoryx2 services of the rig still present after the run.
    pub leftover_services: Vec<String>,
    /// The run's stderr.
    pub log: PathBuf,
}

/// Result of one case over one transport.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Transport.
    pub transport: String,
    /// Whether every criterion held.
    pub pass: bool,
    /// Expected behaviour.
    pub expect: String,
    /// Criteria that failed (empty when it passed).
    pub failures: Vec<String>,
    /// What was seen.
    pub observed: Observed,
}

/// The run-time context of one case.
#[derive(Debug)]
pub struct RunCtx<'a> {
    /// The matrix.
    pub matrix: &'a Matrix,
    /// The case.
    pub case: &'a Case,
    /// Transport.
    pub transport: TransportKind,
    /// Index of the run (unique rig name and port block).
    pub index: usize,
    /// Where case directories go.
    pub out: &'a Path,
    /// Fault-free MAE over this transport.
    pub baseline_mae: Option<f64>,
    /// SIGINT / SIGTERM: the run is killed and the case fails as interrupted.
    pub stop: &'a sbw_runtime::StopFlag,
}

/// Kills the run's process group on drop (early `?`, panic).
#[derive(Debug)]
struct RunGuard {
    child: Option<Child>,
}

impl RunGuard {
    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    fn kill_group(&mut self) {
        if let Some(pid) = self
            .child
            .as_ref()
            .and_then(|c| rustix::process::Pid::from_raw(c.id() as i32))
        {
            let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
        }
    }
}

impl Drop for RunGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            if c.try_wait().ok().flatten().is_none() {
                if let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32) {
                    let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
                }
                let _ = c.wait();
            }
        }
    }
}

/// The network namespace of a link partition, joined to this one by a veth pair: this side
/// 10.234.S.1, the namespace's 10.234.S.2 (the end a partition takes down).
fn link_netns(index: usize) -> Result<VethLink> {
    let tag = format!("{}x{index}", std::process::id() % 100_000);
    let subnet = (std::process::id() as usize * 13 + index * 7) % 250 + 1;
    VethLink::create(
        End {
            netns: None,
            dev: format!("vfr{tag}"),
            addr: format!("10.234.{subnet}.1"),
        },
        End {
            netns: Some(format!("sbwf{tag}")),
            dev: format!("vfn{tag}"),
            addr: format!("10.234.{subnet}.2"),
        },
    )
    .context("making the network namespace of link_partition (needs root)")
}

/// SplitMix64: garbage bytes, reproducible from the case's seed (no crypto needed).
#[derive(Debug)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

fn free_block(start: u16, n: u16) -> bool {
    (start..start.saturating_add(n)).all(|p| std::net::TcpListener::bind(("127.0.0.1", p)).is_ok())
}

/// Writes the case's scenario: the manifest's with the matrix's duration and Ts.
fn write_scenario(
    src: &Path,
    m: &Matrix,
    case: &Case,
    transport: TransportKind,
    dst: &Path,
) -> Result<()> {
    let text =
        std::fs::read_to_string(src).with_context(|| format!("reading {}", src.display()))?;
    let mut t: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing {}", src.display()))?;
    t.insert("duration".into(), toml::Value::Float(m.defaults.duration_s));
    if let Some(ts) = m.ts(case, transport) {
        t.insert("ts".into(), toml::Value::Float(ts));
    }
    std::fs::write(dst, toml::to_string(&t)?).with_context(|| format!("writing {}", dst.display()))
}

/// Looks for `key` anywhere in a TOML tree.
fn find_number(v: &toml::Value, key: &str) -> Option<f64> {
    match v {
        toml::Value::Table(t) => t
            .get(key)
            .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
            .or_else(|| t.values().find_map(|x| find_number(x, key))),
        _ => None,
    }
}

/// `watchdog+period` from the rig-side node's config file.
fn derived_bound(config: &Path, ts: f64) -> Result<f64> {
    let text =
        std::fs::read_to_string(config).with_context(|| format!("reading {}", config.display()))?;
    let v: toml::Value =
        toml::from_str(&text).with_context(|| format!("parsing {}", config.display()))?;
    let wd = find_number(&v, "watchdog_zero_ms").with_context(|| {
        format!(
            "pass.safe_within = \"watchdog+period\": {} has no watchdog_zero_ms",
            config.display()
        )
    })?;
    let period = find_number(&v, "period_s").unwrap_or(ts);
    Ok(wd + period * 1e3)
}

fn topics_of(rig: &str, nodes: &[String]) -> Result<Vec<Topic>> {
    let mut t: Vec<Topic> = [
        Signal::Sensor,
        Signal::Command,
        Signal::Reference,
        Signal::Telemetry,
        Signal::Control,
    ]
    .into_iter()
    .map(|s| Topic::new(rig, s))
    .collect::<Result<_, _>>()?;
    for n in nodes {
        t.push(Topic::status(rig, n)?);
    }
    Ok(t)
}

fn signal_key(t: &Topic) -> String {
    t.as_str().splitn(3, '/').nth(2).unwrap_or("").to_owned()
}

/// Runs one case over one transport.
pub fn run_case(ctx: &RunCtx<'_>) -> CaseResult {
    let mut obs = Observed::default();
    let mut failures = Vec::new();
    match run_inner(ctx, &mut obs, &mut failures) {
        Ok(()) => {}
        Err(e) => failures.push(format!("run: {e:#}")),
    }
    CaseResult {
        name: ctx.case.name.clone(),
        transport: ctx.transport.to_string(),
        pass: failures.is_empty(),
        expect: ctx.case.expect.clone(),
        failures,
        observed: obs,
    }
}

fn rig_side(m: &Manifest) -> Option<&sbw_launch::ManifestNode> {
    m.nodes
        .iter()
        .find(|n| n.role == Role::Plant)
        .or_else(|| m.nodes.iter().find(|n| n.name() == "bridge"))
}

#[allow(clippy::too_many_lines)]
fn run_inner(ctx: &RunCtx<'_>, obs: &mut Observed, failures: &mut Vec<String>) -> Result<()> {
    let case = ctx.case;
    let matrix = ctx.matrix;
    let dir = ctx
        .out
        .join(format!("{}-{}", case.name, ctx.transport.as_str()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let dir = std::fs::canonicalize(&dir)?;

    // The case's manifest: unique rig, own port block, short scenario, fault plans.
    let base = matrix.manifest(case);
    let mut m = Manifest::load(base)?;
    let rig = format!("f{}x{}", std::process::id(), ctx.index);
    m.rig = rig.clone();
    let mut port = matrix.defaults.zenoh_port + 16 * ctx.index as u16;
    while !free_block(port, m.nodes.len() as u16 + 1) {
        port = port
            .checked_add(7)
            .context("no free block of Zenoh ports")?;
    }
    m.zenoh_port = port;
    let scenario = dir.join("scenario.toml");
    write_scenario(&m.scenario, matrix, case, ctx.transport, &scenario)?;
    m.scenario = scenario;
    for (node, plan) in &case.faults {
        let n = m
            .nodes
            .iter_mut()
            .find(|n| n.name() == node)
            .with_context(|| {
                format!(
                    "case {}: faults.{node}: the manifest {} has no node {node:?}",
                    case.name,
                    base.display()
                )
            })?;
        n.faults = Some(std::fs::canonicalize(plan).with_context(|| {
            format!(
                "case {}: faults.{node} = {}: not found",
                case.name,
                plan.display()
            )
        })?);
    }
    for n in &mut m.nodes {
        n.config = std::fs::canonicalize(&n.config)
            .with_context(|| format!("{}: not found", n.config.display()))?;
    }
    // A link partition: its nodes in a namespace of their own, the rest listening on this
    // side's address of the veth pair (reachable from both sides).
    let link = match &case.link_partition {
        Some(l) => {
            for node in &l.nodes {
                if !m.nodes.iter().any(|n| n.name() == node) {
                    bail!(
                        "case {}: link_partition.nodes: no node {node:?} in {}",
                        case.name,
                        base.display()
                    );
                }
            }
            let ns = link_netns(ctx.index)?;
            m.zenoh_host = ns.a.addr.clone();
            for n in m
                .nodes
                .iter_mut()
                .filter(|n| l.nodes.iter().any(|x| x == n.name()))
            {
                n.netns = ns.b.netns.clone();
                n.host = Some(ns.b.addr.clone());
            }
            Some((ns, l.clone()))
        }
        None => None,
    };
    if let Some(k) = &case.kill {
        if !m.nodes.iter().any(|n| n.name() == k.node) {
            bail!(
                "case {}: kill.node = {:?}: no such node in {}",
                case.name,
                k.node,
                base.display()
            );
        }
    }
    let names: Vec<String> = m.nodes.iter().map(|n| n.name().to_owned()).collect();
    let rig_node = rig_side(&m)
        .map(|n| n.name().to_owned())
        .context("no rig-side node")?;
    let rig_config = rig_side(&m).map(|n| n.config.clone()).unwrap_or_default();
    let manifest_path = dir.join("manifest.toml");
    std::fs::write(&manifest_path, toml::to_string(&m)?)?;
    let ts = matrix.ts(case, ctx.transport).unwrap_or(1e-3);
    obs.safe_bound_ms = match &case.pass.safe_within {
        Some(SafeWithin::Ms(v)) => Some(*v),
        Some(SafeWithin::Derived(_)) => Some(derived_bound(&rig_config, ts)?),
        None => None,
    };

    // Our own bus: status watcher and garbage publisher.
    let mut bus_cfg: BusConfig = m.bus.clone();
    bus_cfg.transport = ctx.transport;
    bus_cfg.faults = None;
    bus_cfg.faults_report = None;
    bus_cfg.zenoh.multicast_scouting = false;
    bus_cfg.zenoh.listen = Vec::new();
    bus_cfg.zenoh.connect = m
        .bus_nodes(false, port)
        .into_iter()
        .map(|(_, e)| e)
        .collect();
    let bus = Bus::new(&bus_cfg, FAULTS_NODE_ID).context("opening the bus of sbw faults")?;
    let mut plant_status = bus.subscriber::<NodeStatus>(&Topic::status(&rig, &rig_node)?)?;
    let topics = topics_of(&rig, &names)?;
    let mut garbage_pubs: Vec<(String, Box<dyn RawPublisher>)> = Vec::new();
    if case.garbage.is_some() {
        for t in &topics {
            garbage_pubs.push((signal_key(t), bus.raw_publisher(t)?));
        }
    }

    // The run.
    let exe = std::env::current_exe().context("finding the sbw executable")?;
    let log = dir.join("stderr.log");
    obs.log = log.clone();
    let stderr = std::fs::File::create(&log)?;
    let mut cmd = Command::new(&exe);
    cmd.arg("run")
        .arg(&manifest_path)
        .arg("--json")
        .arg("--out")
        .arg(&dir)
        .arg("--transport")
        .arg(ctx.transport.as_str())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(stderr));
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let started = Instant::now();
    let mut guard = RunGuard {
        child: Some(cmd.spawn().context("starting sbw run")?),
    };
    let run_pid = guard.pid();
    let mut stdout = guard
        .child
        .as_mut()
        .and_then(|c| c.stdout.take())
        .context("no stdout")?;
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });

    let deadline = started + Duration::from_secs_f64(matrix.defaults.timeout_s);
    let mut running_at: Option<Instant> = None;
    let mut kill_done = case.kill.is_none();
    // Link partition: (down since) once cut, done once restored.
    let mut cut_since: Option<Instant> = None;
    let mut link_done = link.is_none();
    let mut garbage_done = case.garbage.is_none();
    let mut seen: BTreeMap<u32, String> = BTreeMap::new();
    let mut pids_of: BTreeMap<String, BTreeSet<u32>> = BTreeMap::new();
    let status = loop {
        if let Some(st) = guard
            .child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
        {
            break Some(st);
        }
        if ctx.stop.is_set() {
            failures.push("interrupted (SIGINT / SIGTERM)".into());
            guard.kill_group();
            break guard.child.as_mut().and_then(|c| c.wait().ok());
        }
        if Instant::now() >= deadline {
            obs.timed_out = true;
            guard.kill_group();
            break guard.child.as_mut().and_then(|c| c.wait().ok());
        }
        while let Some(s) = plant_status.try_recv()? {
            if s.message.state == NodeState::Running && running_at.is_none() {
                running_at = Some(Instant::now());
            }
        }
        for (pid, cmdline) in children_of(run_pid) {
            seen.entry(pid).or_insert_with(|| cmdline.clone());
            if let Some(n) = names
                .iter()
                .find(|n| cmdline.ends_with(&format!("/{n}.toml")))
            {
                pids_of.entry(n.clone()).or_default().insert(pid);
            }
        }
        if let Some(t0) = running_at {
            if let (false, Some(k)) = (kill_done, &case.kill) {
                if t0.elapsed().as_secs_f64() >= k.at_s {
                    let pid = pids_of
                        .get(&k.node)
                        .and_then(|s| s.iter().copied().find(|p| alive(*p)));
                    match pid.and_then(|p| rustix::process::Pid::from_raw(p as i32)) {
                        Some(p) => {
                            let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
                            obs.killed = Some(format!(
                                "{} (pid {}) at {:.2} s",
                                k.node,
                                p.as_raw_nonzero(),
                                t0.elapsed().as_secs_f64()
                            ));
                        }
                        None => {
                            failures.push(format!("kill: no running process of node {}", k.node))
                        }
                    }
                    kill_done = true;
                }
            }
            if let (false, Some((ns, l))) = (link_done, &link) {
                match cut_since {
                    None if t0.elapsed().as_secs_f64() >= l.at_s => {
                        let at = t0.elapsed().as_secs_f64();
                        match ns.set_b_up(false) {
                            Ok(()) => cut_since = Some(Instant::now()),
                            Err(e) => {
                                failures.push(format!("link_partition: {e:#}"));
                                link_done = true;
                            }
                        }
                        obs.partitioned = Some(format!("{} down at {at:.2} s", l.nodes.join(",")));
                    }
                    Some(since) if since.elapsed().as_secs_f64() * 1e3 >= l.ms => {
                        if let Err(e) = ns.set_b_up(true) {
                            failures.push(format!("link_partition: restoring the link: {e:#}"));
                        }
                        if let Some(p) = &mut obs.partitioned {
                            p.push_str(&format!(
                                " for {:.0} ms",
                                since.elapsed().as_secs_f64() * 1e3
                            ));
                        }
                        link_done = true;
                    }
                    _ => {}
                }
            }
            if let (false, Some(g)) = (garbage_done, &case.garbage) {
                if t0.elapsed().as_secs_f64() >= g.at_s {
                    let mut rng = SplitMix64(g.seed);
                    let mut buf = vec![0u8; bus_cfg.max_message_len];
                    for _ in 0..g.frames {
                        for (key, p) in &mut garbage_pubs {
                            let len = 1 + (rng.next() % buf.len() as u64) as usize;
                            for b in &mut buf[..len] {
                                *b = rng.next() as u8;
                            }
                            if p.publish(&buf[..len]).is_ok() {
                                *obs.garbage.entry(key.clone()).or_default() += 1;
                            }
                        }
                        std::thread::sleep(Duration::from_micros(200));
                    }
                    garbage_done = true;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    obs.wall_s = started.elapsed().as_secs_f64();
    obs.exit_code = status.and_then(|s| s.code());
    drop(garbage_pubs);
    drop(plant_status);
    drop(bus);
    // Whatever of the run is still alive now is left over.
    std::thread::sleep(Duration::from_millis(100));
    for (pid, cmdline) in &seen {
        // Same pid and same command line: the node itself, not a reused pid.
        let now = super::observe::cmdline(*pid);
        if alive(*pid) && &now == cmdline {
            obs.leftover.push(*pid);
        }
    }
    guard.kill_group();
    drop(guard);
    let stdout = reader.join().unwrap_or_default();
    obs.restarted = pids_of
        .iter()
        .filter(|(_, p)| p.len() > 1)
        .map(|(n, _)| n.clone())
        .collect();

    // stderr: panics
    let err = std::fs::read_to_string(&log).unwrap_or_default();
    obs.panics = err.lines().filter(|l| l.contains("panicked at")).count() as u64;

    // metrics
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(stdout.trim()) {
        obs.steps = v.get("steps").and_then(serde_json::Value::as_u64);
        obs.mae = v
            .get("overall")
            .and_then(|o| o.get("mae"))
            .and_then(serde_json::Value::as_f64);
    }
    if let (Some(mae), Some(b)) = (obs.mae, ctx.baseline_mae) {
        if b > 0.0 {
            obs.mae_ratio = Some(mae / b);
        }
    }

    // fault reports
    let mut reports: BTreeMap<String, FaultReport> = BTreeMap::new();
    for node in case.faults.keys() {
        let path = dir.join(format!("{node}-faults.json"));
        match FaultReport::read(&path) {
            Ok(r) => {
                obs.injected.insert(node.clone(), r.total("*"));
                reports.insert(node.clone(), r);
            }
            Err(e) => {
                if case.kill.as_ref().is_none_or(|k| &k.node != node) {
                    failures.push(format!("fault report of {node}: {e}"));
                }
            }
        }
    }

    // iceoryx2 services left behind
    if ctx.transport == TransportKind::Iceoryx2 {
        for t in &topics {
            if sbw_bus::service_exists(t).unwrap_or(false) {
                obs.leftover_services.push(t.as_str().to_owned());
            }
        }
    }

    // recording
    let mcap = dir.join(format!("{rig}.mcap"));
    let recording = if mcap.exists() {
        match Recording::read(&mcap) {
            Ok(r) => Some(r),
            Err(e) => {
                // A recorder killed mid-write leaves a truncated file: only a failure where
                // the case checks the recording.
                if case.pass.recorder_complete || case.pass.e2e {
                    failures.push(format!("recording: {e:#}"));
                }
                None
            }
        }
    } else {
        None
    };
    if let Some(r) = &recording {
        obs.recorder = r.topics.clone();
        for n in &names {
            if let Some(s) = r.last_status(n) {
                obs.nodes.insert(
                    n.clone(),
                    NodeSummary {
                        state: format!("{:?}", s.state),
                        degraded: r.ever(n, NodeState::Degraded),
                        safe_state: r.ever(n, NodeState::SafeState),
                        e2e: s.e2e,
                        deadline_misses: s.deadline_misses,
                        timeouts: s.timeouts,
                        interventions: s.interventions.total(),
                    },
                );
            }
        }
        obs.answers_to_rejected = r.answers_to_rejected();
        let known: BTreeSet<u32> = (1..=names.len() as u32).chain([LAUNCHER_NODE_ID]).collect();
        obs.foreign_sources = r.sources.difference(&known).copied().collect();
        // Only where something was done to the graph (a fault-free run has no "safe reaction").
        if case.pass.safe_within.is_some() {
            // The reaction to the command stream going silent: the first safe status within
            // the longest gap of the command topic, from the last command before it.
            obs.time_to_safe_ms = r.longest_command_gap().and_then(|(from, to)| {
                r.time_to_safe_ms(&rig_node, from)
                    .filter(|ms| from + (ms * 1e6) as u64 <= to)
            });
        } else if !case.faults.is_empty() || case.kill.is_some() {
            obs.time_to_safe_ms = r.time_to_safe_ms(&rig_node, 0);
        }
    }

    // The simulated plant publishes the state at t_N as one more sample; a bridge does not.
    let rig_is_plant = m
        .nodes
        .iter()
        .any(|n| n.role == Role::Plant && n.name() == rig_node);
    judge(
        ctx,
        obs,
        &reports,
        recording.as_ref(),
        rig_is_plant,
        failures,
    );
    Ok(())
}

/// Losses a publisher's fault layer explains on one topic (publisher side).
fn explained_losses(reports: &BTreeMap<String, FaultReport>, signal: &str) -> u64 {
    let mut t = FaultCounts::default();
    for r in reports.values() {
        for c in &r.counts {
            if c.side == sbw_bus::ApplySide::Publisher
                && c.topic.splitn(3, '/').nth(2) == Some(signal)
            {
                t.add(&c.counts);
            }
        }
    }
    t.dropped + t.stalled + t.partitioned + t.damaged() + t.reordered + t.hold_overflow + t.delayed
}

fn injected_total(c: &FaultCounts) -> u64 {
    c.dropped
        + c.delayed
        + c.duplicated
        + c.reordered
        + c.damaged()
        + c.stalled
        + c.partitioned
        + c.value_faulted
}

fn judge(
    ctx: &RunCtx<'_>,
    obs: &Observed,
    reports: &BTreeMap<String, FaultReport>,
    rec: Option<&Recording>,
    rig_is_plant: bool,
    failures: &mut Vec<String>,
) {
    let p = &ctx.case.pass;
    if obs.timed_out {
        failures.push(format!(
            "the run did not end within timeout_s = {} s (killed)",
            ctx.matrix.defaults.timeout_s
        ));
    }
    match (p.exit, obs.exit_code) {
        (ExitExpect::Success, Some(0)) | (ExitExpect::Any, _) => {}
        (ExitExpect::Failure, Some(c)) if c != 0 => {}
        (want, got) => failures.push(format!(
            "exit: expected {want:?}, got status {got:?} (see {})",
            obs.log.display()
        )),
    }
    if obs.panics > 0 {
        failures.push(format!("{} panic(s) in {}", obs.panics, obs.log.display()));
    }
    if !obs.leftover.is_empty() {
        failures.push(format!(
            "processes left over after the run: {:?}",
            obs.leftover
        ));
    }
    if !obs.leftover_services.is_empty() {
        failures.push(format!(
            "iceoryx2 services left over: {:?}",
            obs.leftover_services
        ));
    }
    // A case whose plans injected nothing tested nothing (a low-traffic node's layer alone
    // may well inject nothing: the sum over the case's layers counts).
    if !obs.injected.is_empty() && obs.injected.values().map(injected_total).sum::<u64>() == 0 {
        failures.push("the fault layers injected nothing (the case tested nothing)".into());
    }
    if ctx.case.garbage.is_some() && obs.garbage.values().sum::<u64>() == 0 {
        failures.push("no garbage frame could be published".into());
    }
    if let Some(max) = p.mae_ratio_max {
        match obs.mae_ratio {
            Some(r) if r <= max => {}
            Some(r) => failures.push(format!(
                "MAE ratio {r:.3} > {max} (MAE {:.3e})",
                obs.mae.unwrap_or(f64::NAN)
            )),
            None => failures.push("MAE ratio: no MAE (run or baseline failed)".into()),
        }
    }
    if let Some(max) = p.mae_max {
        match obs.mae {
            Some(m) if m <= max => {}
            Some(m) => failures.push(format!("MAE {m:.3e} > {max:e}")),
            None => failures.push("MAE: the run printed no metrics".into()),
        }
    }
    if let Some(bound) = obs.safe_bound_ms {
        match obs.time_to_safe_ms {
            Some(t) if t <= bound => {}
            Some(t) => failures.push(format!("time to safe state {t:.1} ms > {bound:.1} ms")),
            None => failures.push("the rig side never reported a safe state".into()),
        }
    }
    for n in &p.degraded {
        if !obs.nodes.get(n).is_some_and(|s| s.degraded) {
            failures.push(format!("node {n} never reported Degraded"));
        }
    }
    for n in &p.timeouts {
        if obs.nodes.get(n).is_none_or(|s| s.timeouts == 0) {
            failures.push(format!("node {n} reported no input timeout"));
        }
    }
    for n in &p.restarted {
        if !obs.restarted.contains(n) {
            failures.push(format!("node {n} was not restarted"));
        }
    }
    let needs_rec = p.recorder_complete || p.e2e;
    let finished = obs.exit_code == Some(0);
    let Some(rec) = rec else {
        if needs_rec && finished {
            failures.push("no recording to check".into());
        }
        return;
    };
    if p.e2e {
        if obs.answers_to_rejected > 0 {
            failures.push(format!(
                "{} commands/telemetry answer samples the E2E check rejected (a damaged frame reached the control law)",
                obs.answers_to_rejected
            ));
        }
        if !obs.foreign_sources.is_empty() {
            failures.push(format!(
                "recorded frames from unknown sources {:?} (garbage passed the E2E check)",
                obs.foreign_sources
            ));
        }
        // The controller counted no more damaged frames than were injected on its inputs, and
        // at least the garbage (sent well before its last status).
        if let Some(c) = obs.nodes.get("controller") {
            let inputs = ["sensor", "control", "reference"];
            let injected: u64 = inputs
                .iter()
                .map(|s| {
                    reports
                        .values()
                        .flat_map(|r| &r.counts)
                        .filter(|c| c.topic.splitn(3, '/').nth(2) == Some(*s))
                        .map(|c| c.counts.damaged())
                        .sum::<u64>()
                        + obs.garbage.get(*s).copied().unwrap_or(0)
                })
                .sum();
            // Lower bound: the topics every controller subscribes to (the reference topic only
            // with `reference = "topic"`).
            let garbage: u64 = ["sensor", "control"]
                .iter()
                .map(|s| obs.garbage.get(*s).copied().unwrap_or(0))
                .sum();
            let counted = c.e2e.corrupt + c.e2e.wrong_version;
            if counted > injected {
                failures.push(format!(
                    "controller counted {counted} damaged frames, only {injected} were injected"
                ));
            }
            // (only when the run completed: a run stopped early may report before the garbage)
            if counted < garbage && obs.exit_code == Some(0) {
                failures.push(format!("controller counted {counted} damaged frames, {garbage} garbage frames were sent to it"));
            }
        }
    }
    if p.recorder_complete {
        for (signal, c) in &rec.topics {
            let allowed = explained_losses(reports, signal);
            if c.missing > allowed {
                failures.push(format!(
                    "recorder: {signal}: {} sequence numbers missing, the fault layers explain {allowed}",
                    c.missing
                ));
            }
            if c.duplicates > 0 {
                failures.push(format!(
                    "recorder: {signal}: {} frames recorded twice",
                    c.duplicates
                ));
            }
        }
        if let (Some(steps), true) = (obs.steps, finished) {
            let c = rec.topics.get("sensor").cloned().unwrap_or_default();
            let allowed = explained_losses(reports, "sensor");
            let expected = steps + u64::from(rig_is_plant);
            if c.recorded + allowed < expected {
                failures.push(format!(
                    "recorder: sensor: {} of {expected} samples recorded, the fault layers explain {allowed} losses",
                    c.recorded
                ));
            }
        }
    }
}
