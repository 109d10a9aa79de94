//! While the run runs: this process's own bus (the plant's status is the time origin of every
//! intervention), the processes of the run, and the case's interventions: a kill, a link
//! partition, garbage frames.

use std::collections::{BTreeMap, BTreeSet};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bus::{Bus, BusConfig, Publisher, RawPublisher, Subscriber, monotonic_ns};
use sbw_launch::netns::VethLink;
use sbw_schemas::{
    ActuatorCommand, CommandMode, FrameMeta, NodeState, NodeStatus, SensorSample, Signal, Topic,
};

use super::child::RunChild;
use super::observed::{Observed, RunCtx};
use super::prepare::PreparedCase;
use crate::matrix::{Case, Foreign, ForeignSignal, LinkPartition};
use crate::observe::{alive, children_of};

/// Source id of `sbw faults` on the bus (status watcher and garbage publisher).
pub const FAULTS_NODE_ID: u32 = 1001;

/// This process on the rig's bus, opened before the launcher (as the launcher opens its bus
/// before its nodes).
pub(super) struct Watch {
    // Field order is drop order: publishers and subscriber before their bus.
    garbage: Vec<(String, Box<dyn RawPublisher>)>,
    plant_status: Subscriber<NodeStatus>,
    foreign: Option<(ForeignPort, Bus)>,
    bus: Bus,
    topics: Vec<Topic>,
    max_message_len: usize,
}

impl Watch {
    /// Opens the bus of `sbw faults` for the prepared case: status watcher and, when the case
    /// sends garbage, a raw publisher on every topic of the rig.
    pub(super) fn open(ctx: &RunCtx<'_>, prepared: &PreparedCase) -> Result<Watch> {
        let m = &prepared.manifest;
        let mut bus_cfg: BusConfig = m.bus.clone();
        bus_cfg.transport = ctx.transport;
        bus_cfg.faults = None;
        bus_cfg.faults_report = None;
        bus_cfg.zenoh.multicast_scouting = false;
        bus_cfg.zenoh.listen = Vec::new();
        bus_cfg.zenoh.connect = m
            .bus_nodes(false, prepared.port)
            .into_iter()
            .map(|(_, e)| e)
            .collect();
        let bus = Bus::new(&bus_cfg, FAULTS_NODE_ID).context("opening the bus of sbw faults")?;
        let plant_status =
            bus.subscriber::<NodeStatus>(&Topic::status(&prepared.rig, &prepared.rig_node)?)?;
        let topics = topics_of(&prepared.rig, &prepared.names)?;
        let mut garbage: Vec<(String, Box<dyn RawPublisher>)> = Vec::new();
        if ctx.case.garbage.is_some() {
            for t in &topics {
                garbage.push((signal_key(t), bus.raw_publisher(t)?));
            }
        }
        let foreign = match &ctx.case.foreign {
            Some(x) => Some(ForeignPort::open(x, &bus_cfg, &prepared.rig)?),
            None => None,
        };
        Ok(Watch {
            garbage,
            plant_status,
            foreign,
            bus,
            topics,
            max_message_len: bus_cfg.max_message_len,
        })
    }

    /// Closes the bus (publishers and subscriber first); returns the rig's topics.
    pub(super) fn close(self) -> Vec<Topic> {
        let Watch {
            garbage,
            plant_status,
            foreign,
            bus,
            topics,
            ..
        } = self;
        drop(garbage);
        drop(plant_status);
        drop(foreign);
        drop(bus);
        topics
    }
}

/// The masquerading publisher of a [`Foreign`] case (on a bus of its own: its source id).
enum ForeignPort {
    Sensor(Publisher<SensorSample>),
    Command(Publisher<ActuatorCommand>),
}

/// Sequence numbers of foreign frames start here, far above any real counter of a short run.
const FOREIGN_SEQUENCE: u32 = 3_000_000_000;

impl ForeignPort {
    fn open(x: &Foreign, cfg: &BusConfig, rig: &str) -> Result<(ForeignPort, Bus)> {
        let bus = Bus::new(cfg, x.source).context("opening the foreign publisher's bus")?;
        let port = match x.signal {
            ForeignSignal::Sensor => {
                ForeignPort::Sensor(bus.publisher(&Topic::new(rig, Signal::Sensor)?)?)
            }
            ForeignSignal::Command => {
                ForeignPort::Command(bus.publisher(&Topic::new(rig, Signal::Command)?)?)
            }
        };
        Ok((port, bus))
    }

    /// Frame `k`: a plausible lie (an angle of 0.3 rad, a torque of 5 N·m).
    fn publish(&mut self, source: u32, k: u32) -> bool {
        let meta = FrameMeta {
            source,
            sequence: FOREIGN_SEQUENCE + k,
            sim_time_ns: 0,
            mono_time_ns: monotonic_ns(),
        };
        match self {
            ForeignPort::Sensor(p) => {
                let s = SensorSample {
                    steering_angle: 0.3,
                    ..SensorSample::default()
                };
                p.publish_with_meta(&s, &meta).is_ok()
            }
            ForeignPort::Command(p) => {
                let c = ActuatorCommand {
                    torque: 5.0,
                    mode: CommandMode::Run,
                    answers: FOREIGN_SEQUENCE + k,
                };
                p.publish_with_meta(&c, &meta).is_ok()
            }
        }
    }
}

impl std::fmt::Debug for Watch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watch")
            .field("garbage_topics", &self.garbage.len())
            .field("topics", &self.topics)
            .finish_non_exhaustive()
    }
}

/// How the run ended, and which processes it had.
#[derive(Debug)]
pub(super) struct Ended {
    /// Exit status of `sbw run` (none: it could not be waited for).
    pub status: Option<ExitStatus>,
    /// Every descendant seen, with its command line.
    pub seen: BTreeMap<u32, String>,
    /// Pids of each node (more than one: restarted).
    pub pids_of: BTreeMap<String, BTreeSet<u32>>,
}

/// Watches the run until it ends (or overstays `timeout_s`, or SIGINT / SIGTERM arrives),
/// carrying out the case's interventions once the plant runs.
pub(super) fn supervise(
    ctx: &RunCtx<'_>,
    prepared: &PreparedCase,
    watch: &mut Watch,
    child: &mut RunChild,
    obs: &mut Observed,
    failures: &mut Vec<String>,
) -> Result<Ended> {
    let deadline = child.started + Duration::from_secs_f64(ctx.matrix.defaults.timeout_s);
    let mut running_at: Option<Instant> = None;
    let mut steps = Interventions::new(ctx.case, prepared.link.as_ref());
    let mut seen: BTreeMap<u32, String> = BTreeMap::new();
    let mut pids_of: BTreeMap<String, BTreeSet<u32>> = BTreeMap::new();
    let status = loop {
        if let Some(st) = child.try_wait() {
            break Some(st);
        }
        if ctx.stop.is_set() {
            failures.push("interrupted (SIGINT / SIGTERM)".into());
            break child.kill_and_wait();
        }
        if Instant::now() >= deadline {
            obs.timed_out = true;
            break child.kill_and_wait();
        }
        while let Some(s) = watch.plant_status.try_recv()? {
            if s.message.state == NodeState::Running && running_at.is_none() {
                running_at = Some(Instant::now());
            }
        }
        for (pid, cmdline) in children_of(child.pid) {
            seen.entry(pid).or_insert_with(|| cmdline.clone());
            if let Some(n) = prepared
                .names
                .iter()
                .find(|n| cmdline.ends_with(&format!("/{n}.toml")))
            {
                pids_of.entry(n.clone()).or_default().insert(pid);
            }
        }
        if let Some(t0) = running_at {
            steps.kill(t0, &pids_of, obs, failures);
            steps.pause(t0, &pids_of, obs, failures);
            steps.partition(t0, obs, failures);
            steps.garbage(t0, watch, obs);
            steps.foreign(t0, watch, obs);
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    steps.resume();
    Ok(Ended {
        status,
        seen,
        pids_of,
    })
}

/// The case's interventions and how far each has got.
struct Interventions<'a> {
    case: &'a Case,
    link: Option<&'a (VethLink, LinkPartition)>,
    kill_done: bool,
    /// Link partition: down since (once cut); done once restored.
    cut_since: Option<Instant>,
    link_done: bool,
    garbage_done: bool,
    /// Pause: the stopped process and since when; done once continued.
    paused: Option<(rustix::process::Pid, Instant)>,
    pause_done: bool,
    foreign_done: bool,
}

impl<'a> Interventions<'a> {
    fn new(case: &'a Case, link: Option<&'a (VethLink, LinkPartition)>) -> Self {
        Interventions {
            case,
            link,
            kill_done: case.kill.is_none(),
            cut_since: None,
            link_done: link.is_none(),
            garbage_done: case.garbage.is_none(),
            paused: None,
            pause_done: case.pause.is_none(),
            foreign_done: case.foreign.is_none(),
        }
    }

    /// Publishes `foreign.frames` well-formed frames from the foreign source, `at_s` after `t0`.
    fn foreign(&mut self, t0: Instant, watch: &mut Watch, obs: &mut Observed) {
        let (false, Some(x), Some((port, _))) =
            (self.foreign_done, &self.case.foreign, &mut watch.foreign)
        else {
            return;
        };
        if t0.elapsed().as_secs_f64() < x.at_s {
            return;
        }
        for k in 0..x.frames {
            if port.publish(x.source, k) {
                obs.foreign_sent += 1;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        self.foreign_done = true;
    }

    /// SIGSTOP to the node `pause.node` names at `pause.at_s` after `t0`, SIGCONT `for_s` later.
    fn pause(
        &mut self,
        t0: Instant,
        pids_of: &BTreeMap<String, BTreeSet<u32>>,
        obs: &mut Observed,
        failures: &mut Vec<String>,
    ) {
        use rustix::process::{Signal, kill_process};
        let (false, Some(p)) = (self.pause_done, &self.case.pause) else {
            return;
        };
        match self.paused {
            None if t0.elapsed().as_secs_f64() >= p.at_s => {
                let Some(pid) = running_pid(pids_of, &p.node) else {
                    failures.push(format!("pause: no running process of node {}", p.node));
                    self.pause_done = true;
                    return;
                };
                let _ = kill_process(pid, Signal::STOP);
                self.paused = Some((pid, Instant::now()));
                obs.paused = Some(format!(
                    "{} (pid {}) at {:.2} s",
                    p.node,
                    pid.as_raw_nonzero(),
                    t0.elapsed().as_secs_f64()
                ));
            }
            Some((_, since)) if since.elapsed().as_secs_f64() >= p.for_s => {
                let held = since.elapsed().as_secs_f64();
                self.resume();
                if let Some(s) = &mut obs.paused {
                    s.push_str(&format!(" for {:.0} ms", held * 1e3));
                }
            }
            _ => {}
        }
    }

    /// SIGCONT to a paused node (also when the run ended while it was stopped).
    fn resume(&mut self) {
        if let Some((pid, _)) = self.paused.take() {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::CONT);
            self.pause_done = true;
        }
    }

    /// SIGKILL to the node `kill.node` names, `kill.at_s` after `t0`.
    fn kill(
        &mut self,
        t0: Instant,
        pids_of: &BTreeMap<String, BTreeSet<u32>>,
        obs: &mut Observed,
        failures: &mut Vec<String>,
    ) {
        let (false, Some(k)) = (self.kill_done, &self.case.kill) else {
            return;
        };
        if t0.elapsed().as_secs_f64() < k.at_s {
            return;
        }
        match running_pid(pids_of, &k.node) {
            Some(p) => {
                let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
                obs.killed = Some(format!(
                    "{} (pid {}) at {:.2} s",
                    k.node,
                    p.as_raw_nonzero(),
                    t0.elapsed().as_secs_f64()
                ));
            }
            None => failures.push(format!("kill: no running process of node {}", k.node)),
        }
        self.kill_done = true;
    }

    /// Takes the far side of the veth link down at `at_s` after `t0`, and up again `ms` later.
    fn partition(&mut self, t0: Instant, obs: &mut Observed, failures: &mut Vec<String>) {
        let (false, Some((ns, l))) = (self.link_done, self.link) else {
            return;
        };
        match self.cut_since {
            None if t0.elapsed().as_secs_f64() >= l.at_s => {
                let at = t0.elapsed().as_secs_f64();
                match ns.set_b_up(false) {
                    Ok(()) => self.cut_since = Some(Instant::now()),
                    Err(e) => {
                        failures.push(format!("link_partition: {e:#}"));
                        self.link_done = true;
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
                self.link_done = true;
            }
            _ => {}
        }
    }

    /// Publishes `garbage.frames` random frames on every topic, `garbage.at_s` after `t0`.
    fn garbage(&mut self, t0: Instant, watch: &mut Watch, obs: &mut Observed) {
        let (false, Some(g)) = (self.garbage_done, &self.case.garbage) else {
            return;
        };
        if t0.elapsed().as_secs_f64() < g.at_s {
            return;
        }
        let mut rng = SplitMix64(g.seed);
        let mut buf = vec![0u8; watch.max_message_len];
        for _ in 0..g.frames {
            for (key, p) in &mut watch.garbage {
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
        self.garbage_done = true;
    }
}

/// A process of `node` still running, if any.
fn running_pid(
    pids_of: &BTreeMap<String, BTreeSet<u32>>,
    node: &str,
) -> Option<rustix::process::Pid> {
    let pid = pids_of.get(node)?.iter().copied().find(|p| alive(*p))?;
    rustix::process::Pid::from_raw(i32::try_from(pid).ok()?)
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
