//! The fault matrix file (`deploy/faults/matrix.toml`): cases, what each expects, pass criteria.
//!
//! ```toml
//! [defaults]
//! manifest = "../launch/realtime.toml"   # the graph every case runs (relative to this file)
//! transports = ["iceoryx2", "zenoh"]     # each case runs once per transport
//! duration_s = 4.0                       # scenario duration of every run (s)
//! ts = 2.5e-4                            # control period of every run (s): 4 kHz realtime
//! zenoh_port = 17600                     # first Zenoh port; every run takes its own block
//! timeout_s = 90.0                       # a run that takes longer is killed and fails
//!
//! [[case]]
//! name = "sensor-loss-5pct"
//! expect = "MAE within 1.5x the fault-free run; gaps counted"
//! faults = { plant = "sensor-loss-5pct.toml" }   # node name -> fault plan (this folder)
//! pass = { mae_ratio_max = 1.5 }
//!
//! [[case]]
//! name = "kill-controller"
//! kill = { node = "controller", at_s = 1.5 }     # SIGKILL, seconds after the plant runs
//! # pause = { node = "recorder", at_s = 1.0, for_s = 1.0 }   # SIGSTOP, SIGCONT for_s later
//! pass = { exit = "success", restarted = ["controller"] }
//! ```
//!
//! One case (`baseline = true`, no faults) is the fault-free reference: it runs first for each
//! transport, and `mae_ratio_max` compares with it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use sbw_bus::TransportKind;
use serde::{Deserialize, Serialize};

/// Default matrix of `sbw faults`.
pub const DEFAULT_MATRIX: &str = "deploy/faults/matrix.toml";

fn default_transports() -> Vec<TransportKind> {
    vec![TransportKind::Iceoryx2, TransportKind::Zenoh]
}

/// Settings shared by every case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Defaults {
    /// The launch manifest (relative to the matrix file).
    pub manifest: PathBuf,
    /// Transports each case runs over.
    pub transports: Vec<TransportKind>,
    /// Scenario duration of every run (s).
    pub duration_s: f64,
    /// Control period of every run (s); none: the scenario's.
    pub ts: Option<f64>,
    /// Control period per transport, over `ts` (a case's own `ts` wins over both).
    pub transport_ts: TransportTs,
    /// First Zenoh port; run i uses `zenoh_port + 16 i ..`.
    pub zenoh_port: u16,
    /// Wall-time limit of one run (s).
    pub timeout_s: f64,
}

impl Default for Defaults {
    fn default() -> Self {
        Self {
            manifest: PathBuf::from("../launch/realtime.toml"),
            transports: default_transports(),
            duration_s: 4.0,
            ts: Some(5e-4),
            transport_ts: TransportTs::default(),
            zenoh_port: 17600,
            timeout_s: 90.0,
        }
    }
}

/// `[defaults] transport_ts = { zenoh = 5e-4 }`: a control period per transport.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransportTs {
    /// Over iceoryx2 (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iceoryx2: Option<f64>,
    /// Over Zenoh (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zenoh: Option<f64>,
}

impl TransportTs {
    fn get(&self, t: TransportKind) -> Option<f64> {
        match t {
            TransportKind::Iceoryx2 => self.iceoryx2,
            TransportKind::Zenoh => self.zenoh,
            TransportKind::Inproc => None,
        }
    }
}

/// How `sbw run` must end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExitExpect {
    /// Exit status 0: the run completed and printed its metrics.
    #[default]
    Success,
    /// A non-zero status (the launcher stopped the graph and said why).
    Failure,
    /// Either (the case checks other things).
    Any,
}

/// A bound on the rig side's time to a safe state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SafeWithin {
    /// Milliseconds.
    Ms(f64),
    /// `"watchdog+period"`: the rig-side node's `watchdog_zero_ms` plus one period
    /// (`period_s`, else the scenario's Ts), read from its config file.
    Derived(String),
}

/// Pass criteria of a case. Every case also requires: no panic in any process, no process left
/// over, the run ended within `timeout_s`, and (for a case with faults) that the fault layer
/// actually injected something.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pass {
    /// How `sbw run` must exit.
    pub exit: ExitExpect,
    /// MAE at most this multiple of the fault-free run's (same transport).
    pub mae_ratio_max: Option<f64>,
    /// MAE at most this (rad).
    pub mae_max: Option<f64>,
    /// The recorder lost nothing that reached the bus: every frame that left a publisher (its
    /// count and fault counters) is in the MCAP file or was rejected by the E2E check as damaged
    /// or out of order; no sequence number twice.
    pub recorder_complete: bool,
    /// No damaged frame reached a control law: no command or telemetry answers a sample the
    /// E2E check rejected; receivers counted at least the damaged frames the recorder did not
    /// record, and no more than were injected.
    pub e2e: bool,
    /// Rig side in a safe state (Degraded / SafeState / a timeout or watchdog count) within
    /// this long after the last command before it.
    pub safe_within: Option<SafeWithin>,
    /// Nodes that must report Degraded at least once.
    pub degraded: Vec<String>,
    /// Nodes that must report Fault at least once (a law that failed its own output check).
    pub faulted: Vec<String>,
    /// Nodes the supervisor must have restarted.
    pub restarted: Vec<String>,
    /// Nodes whose input-timeout policy must have acted (`NodeStatus.timeouts` > 0).
    pub timeouts: Vec<String>,
}

impl Default for Pass {
    fn default() -> Self {
        Self {
            exit: ExitExpect::Success,
            mae_ratio_max: None,
            mae_max: None,
            recorder_complete: true,
            e2e: true,
            safe_within: None,
            degraded: Vec::new(),
            faulted: Vec::new(),
            restarted: Vec::new(),
            timeouts: Vec::new(),
        }
    }
}

/// SIGKILL of one node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kill {
    /// Node name.
    pub node: String,
    /// Seconds after the plant reported Running.
    pub at_s: f64,
    /// The killed node runs with `restart = "on_failure"` (the rig side too: realtime only).
    #[serde(default)]
    pub restart: bool,
}

/// SIGSTOP of one node for a while, then SIGCONT: a subscriber (or publisher) that stops
/// reading without dying.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pause {
    /// Node name.
    pub node: String,
    /// Seconds after the plant reported Running.
    pub at_s: f64,
    /// How long it stays stopped (s).
    pub for_s: f64,
}

/// Garbage frames published on every topic of the rig by `sbw faults` itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Garbage {
    /// Seconds after the plant reported Running.
    #[serde(default = "one")]
    pub at_s: f64,
    /// Frames per topic.
    #[serde(default = "hundred")]
    pub frames: u32,
    /// Seed of the bytes.
    #[serde(default)]
    pub seed: u64,
}

/// Well-formed frames (valid header, CRC and data id) from a second publisher with a source id
/// of its own on a control-path topic: a process that masquerades as the rig side (`sensor`)
/// or as the controller (`command`). Their sequence numbers start far above the real ones, so
/// a command answering one is told apart from any real answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Foreign {
    /// `sensor` or `command`.
    pub signal: ForeignSignal,
    /// Seconds after the plant reported Running.
    #[serde(default = "one")]
    pub at_s: f64,
    /// Frames sent (one every 200 µs).
    #[serde(default = "hundred")]
    pub frames: u32,
    /// Their source id (no node of the graph).
    #[serde(default = "foreign_source")]
    pub source: u32,
}

fn foreign_source() -> u32 {
    77
}

/// The topics a [`Foreign`] publisher may masquerade on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForeignSignal {
    /// Sensor samples (as if from the rig side).
    Sensor,
    /// Actuator commands (as if from the controller).
    Command,
}

/// A network partition between Linux network namespaces (Zenoh only): `nodes` run in a
/// namespace of their own, joined to the rest of the graph (this machine's namespace) by a veth
/// pair whose link goes down at `at_s` for `ms`. Needs root and iproute2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkPartition {
    /// Seconds after the plant reported Running.
    pub at_s: f64,
    /// How long the link stays down (ms).
    pub ms: f64,
    /// The nodes on the far side of the link. Default: the plant.
    #[serde(default = "plant_only")]
    pub nodes: Vec<String>,
}

fn plant_only() -> Vec<String> {
    vec!["plant".into()]
}

fn one() -> f64 {
    1.0
}

fn hundred() -> u32 {
    100
}

/// One scenario of the matrix.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Name (`--filter` matches a substring of it).
    pub name: String,
    /// The expected behaviour, in words (printed in the table).
    #[serde(default)]
    pub expect: String,
    /// The fault-free reference of the MAE ratios.
    #[serde(default)]
    pub baseline: bool,
    /// Manifest instead of the default one (relative to the matrix file).
    #[serde(default)]
    pub manifest: Option<PathBuf>,
    /// Transports instead of the default ones.
    #[serde(default)]
    pub transports: Option<Vec<TransportKind>>,
    /// Control period instead of `defaults.ts` (a bench's period is fixed by its config).
    #[serde(default)]
    pub ts: Option<f64>,
    /// Node name → fault plan (relative to the matrix file).
    #[serde(default)]
    pub faults: BTreeMap<String, PathBuf>,
    /// Kill a node during the run.
    #[serde(default)]
    pub kill: Option<Kill>,
    /// A second publisher on `sensor` or `command` during the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foreign: Option<Foreign>,
    /// Stop a node (SIGSTOP) for a while during the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pause: Option<Pause>,
    /// Publish garbage on every topic during the run.
    #[serde(default)]
    pub garbage: Option<Garbage>,
    /// Cut a network link between namespaces during the run (Zenoh).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_partition: Option<LinkPartition>,
    /// Pass criteria.
    #[serde(default)]
    pub pass: Pass,
}

/// A whole matrix file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Matrix {
    /// Shared settings.
    #[serde(default)]
    pub defaults: Defaults,
    /// The cases, run in this order (the baseline first, whatever its place).
    #[serde(rename = "case")]
    pub cases: Vec<Case>,
}

/// The longest time a matrix may name (s): a day.
const MAX_S: f64 = 86_400.0;

/// A finite time > 0 and at most a day (no `Duration` arithmetic can overflow on it).
fn finite_pos(field: &str, v: f64) -> Result<()> {
    sbw_config::seconds(field, v, MAX_S).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// A finite time ≥ 0 and at most a day.
fn at_time(field: &str, v: f64) -> Result<()> {
    sbw_config::in_range(field, v, 0.0..=MAX_S).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

impl Matrix {
    /// Parses TOML (errors name the file), resolves paths against its folder, validates.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut m = Self::from_toml(&text).with_context(|| format!("in {}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        fix(&mut m.defaults.manifest);
        for c in &mut m.cases {
            if let Some(p) = &mut c.manifest {
                fix(p);
            }
            for p in c.faults.values_mut() {
                fix(p);
            }
        }
        Ok(m)
    }

    /// Parses TOML and validates (paths stay as written).
    pub fn from_toml(text: &str) -> Result<Self> {
        let m: Self = toml::from_str(text).context("parsing the fault matrix")?;
        m.validate()?;
        Ok(m)
    }

    /// The control period of `case` over `transport`: the case's `ts`, else
    /// `defaults.transport_ts`, else `defaults.ts` (None: the scenario's).
    pub fn ts(&self, case: &Case, transport: TransportKind) -> Option<f64> {
        case.ts
            .or(self.defaults.transport_ts.get(transport))
            .or(self.defaults.ts)
    }

    /// Rejects matrices that cannot run, naming the field and the value.
    pub fn validate(&self) -> Result<()> {
        let d = &self.defaults;
        finite_pos("defaults.duration_s", d.duration_s)?;
        finite_pos("defaults.timeout_s", d.timeout_s)?;
        if let Some(ts) = d.ts {
            finite_pos("defaults.ts", ts)?;
            if ts > d.duration_s {
                bail!(
                    "defaults.ts = {ts}: longer than duration_s = {}",
                    d.duration_s
                );
            }
        }
        for (t, v) in [
            ("iceoryx2", d.transport_ts.iceoryx2),
            ("zenoh", d.transport_ts.zenoh),
        ] {
            if let Some(ts) = v {
                finite_pos(&format!("defaults.transport_ts.{t}"), ts)?;
                if ts > d.duration_s {
                    bail!(
                        "defaults.transport_ts.{t} = {ts}: longer than duration_s = {}",
                        d.duration_s
                    );
                }
            }
        }
        if d.transports.is_empty() {
            bail!("defaults.transports = []: name at least one transport");
        }
        if self.cases.is_empty() {
            bail!("case: the matrix has no case");
        }
        let mut names: Vec<&str> = self.cases.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("case.name = {:?}: used twice", w[0]);
        }
        if self.cases.iter().filter(|c| c.baseline).count() > 1 {
            bail!("case.baseline: more than one baseline case");
        }
        let runs = self
            .cases
            .iter()
            .map(|c| self.transports(c).len())
            .sum::<usize>();
        if usize::from(d.zenoh_port) + 16 * runs > usize::from(u16::MAX) {
            bail!(
                "defaults.zenoh_port = {}: no room for {runs} blocks of 16 ports above it",
                d.zenoh_port
            );
        }
        for (i, c) in self.cases.iter().enumerate() {
            self.validate_case(i, c)?;
        }
        Ok(())
    }

    /// One case: its name, period and transports, its interventions, its pass criteria.
    fn validate_case(&self, i: usize, c: &Case) -> Result<()> {
        let f = |what: &str| format!("case[{i}] ({}).{what}", c.name);
        sbw_schemas::validate_name("case.name", &c.name)
            .map_err(|e| anyhow::anyhow!("{} = {:?}: {e}", f("name"), c.name))?;
        if let Some(ts) = c.ts {
            finite_pos(&f("ts"), ts)?;
        }
        if c.transports.as_ref().is_some_and(Vec::is_empty) {
            bail!("{} = []: name at least one transport", f("transports"));
        }
        if self.transports(c).contains(&TransportKind::Inproc) {
            bail!(
                "{} = \"inproc\": cannot connect separate processes",
                f("transports")
            );
        }
        self.validate_interventions(i, c)?;
        self.validate_pass(i, c)
    }

    /// What a case does to the graph: link partition, kill, garbage (none for the baseline).
    fn validate_interventions(&self, i: usize, c: &Case) -> Result<()> {
        let f = |what: &str| format!("case[{i}] ({}).{what}", c.name);
        if let Some(l) = &c.link_partition {
            at_time(&f("link_partition.at_s"), l.at_s)?;
            finite_pos(&f("link_partition.ms"), l.ms)?;
            if l.nodes.is_empty() {
                bail!(
                    "{} = []: name the nodes behind the link",
                    f("link_partition.nodes")
                );
            }
            if self.transports(c).contains(&TransportKind::Iceoryx2) {
                bail!(
                    "{}: iceoryx2 connects processes through shared memory, which no network namespace separates; set transports = [\"zenoh\"]",
                    f("link_partition")
                );
            }
        }
        if c.baseline
            && (!c.faults.is_empty()
                || c.kill.is_some()
                || c.pause.is_some()
                || c.foreign.is_some()
                || c.garbage.is_some()
                || c.link_partition.is_some())
        {
            bail!(
                "{}: a baseline case has no faults, kill, pause, foreign publisher, garbage or link partition",
                f("baseline")
            );
        }
        if let Some(k) = &c.kill {
            at_time(&f("kill.at_s"), k.at_s)?;
            sbw_schemas::validate_name("node", &k.node)
                .map_err(|e| anyhow::anyhow!("{} = {:?}: {e}", f("kill.node"), k.node))?;
        }
        if let Some(p) = &c.pause {
            at_time(&f("pause.at_s"), p.at_s)?;
            finite_pos(&f("pause.for_s"), p.for_s)?;
            sbw_schemas::validate_name("node", &p.node)
                .map_err(|e| anyhow::anyhow!("{} = {:?}: {e}", f("pause.node"), p.node))?;
        }
        if let Some(x) = &c.foreign {
            at_time(&f("foreign.at_s"), x.at_s)?;
            if x.frames == 0 || x.frames > 100_000 {
                bail!(
                    "{} = {}: must be in 1..=100000",
                    f("foreign.frames"),
                    x.frames
                );
            }
        }
        if let Some(g) = &c.garbage {
            at_time(&f("garbage.at_s"), g.at_s)?;
            if g.frames == 0 {
                bail!("{} = 0: must be at least 1", f("garbage.frames"));
            }
        }
        Ok(())
    }

    /// A case's pass criteria.
    fn validate_pass(&self, i: usize, c: &Case) -> Result<()> {
        let f = |what: &str| format!("case[{i}] ({}).{what}", c.name);
        let p = &c.pass;
        for (field, v) in [
            ("pass.mae_ratio_max", p.mae_ratio_max),
            ("pass.mae_max", p.mae_max),
        ] {
            if let Some(v) = v {
                finite_pos(&f(field), v)?;
            }
        }
        match &p.safe_within {
            Some(SafeWithin::Ms(v)) => finite_pos(&f("pass.safe_within"), *v)?,
            Some(SafeWithin::Derived(s)) if s != "watchdog+period" => bail!(
                "{} = {s:?}: must be a number of ms or \"watchdog+period\"",
                f("pass.safe_within")
            ),
            _ => {}
        }
        if p.mae_ratio_max.is_some() && !self.cases.iter().any(|c| c.baseline) {
            bail!(
                "{}: needs a case with baseline = true",
                f("pass.mae_ratio_max")
            );
        }
        Ok(())
    }

    /// The transports of a case.
    pub fn transports<'a>(&'a self, c: &'a Case) -> &'a [TransportKind] {
        c.transports.as_deref().unwrap_or(&self.defaults.transports)
    }

    /// The manifest of a case.
    pub fn manifest<'a>(&'a self, c: &'a Case) -> &'a Path {
        c.manifest.as_deref().unwrap_or(&self.defaults.manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "[[case]]\nname = \"base\"\nbaseline = true\n";

    #[test]
    fn absurd_times_are_refused_with_their_field() {
        for (text, field) in [
            (
                format!("[defaults]\ntimeout_s = 1e20\n{MIN}"),
                "defaults.timeout_s",
            ),
            (
                format!(
                    "{MIN}[[case]]\nname = \"p\"\npause = {{ node = \"recorder\", at_s = 1, for_s = 1e20 }}\n"
                ),
                "case[1] (p).pause.for_s",
            ),
            (
                format!(
                    "{MIN}[[case]]\nname = \"k\"\nkill = {{ node = \"plant\", at_s = 1e20 }}\n"
                ),
                "case[1] (k).kill.at_s",
            ),
        ] {
            let e = Matrix::from_toml(&text).unwrap_err().to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
    }

    #[test]
    fn minimal_matrix_has_paper_friendly_defaults() {
        let m = Matrix::from_toml(MIN).unwrap();
        assert_eq!(m.defaults.transports, default_transports());
        assert_eq!(m.cases[0].pass.exit, ExitExpect::Success);
        assert!(m.cases[0].pass.recorder_complete && m.cases[0].pass.e2e);
    }

    #[test]
    fn bad_values_are_named() {
        let e = |t: &str| Matrix::from_toml(t).unwrap_err().to_string();
        let err = e(&format!("[defaults]\nduration_s = nan\n{MIN}"));
        assert!(err.contains("defaults.duration_s = NaN"), "{err}");
        let err = e(&format!("{MIN}[[case]]\nname = \"base\"\n"));
        assert!(err.contains("used twice"), "{err}");
        let err = e(&format!(
            "{MIN}[[case]]\nname = \"k\"\nkill = {{ node = \"controller\", at_s = -1 }}\n"
        ));
        assert!(err.contains("case[1] (k).kill.at_s = -1"), "{err}");
        let err = e(&format!(
            "{MIN}[[case]]\nname = \"s\"\npass = {{ safe_within = \"soon\" }}\n"
        ));
        assert!(err.contains("pass.safe_within = \"soon\""), "{err}");
        let err = e("[[case]]\nname = \"r\"\npass = { mae_ratio_max = 1.5 }\n");
        assert!(err.contains("needs a case with baseline"), "{err}");
        let err = e(&format!(
            "{MIN}[[case]]\nname = \"t\"\ntransports = [\"inproc\"]\n"
        ));
        assert!(err.contains("inproc"), "{err}");
        assert!(Matrix::from_toml(&format!("{MIN}colour = 1\n")).is_err());
        assert!(Matrix::from_toml(&format!("{MIN}[case.pass]\nmae = 1\n")).is_err());
    }

    #[test]
    fn period_precedence_case_then_transport_then_default() {
        let m = Matrix::from_toml(&format!(
            "[defaults]\nts = 2.5e-4\ntransport_ts = {{ zenoh = 5e-4 }}\n{MIN}[[case]]\nname = \"own\"\nts = 1e-3\n"
        ))
        .unwrap();
        let (base, own) = (&m.cases[0], &m.cases[1]);
        assert_eq!(m.ts(base, TransportKind::Iceoryx2), Some(2.5e-4));
        assert_eq!(m.ts(base, TransportKind::Zenoh), Some(5e-4));
        assert_eq!(m.ts(own, TransportKind::Zenoh), Some(1e-3));
        let err = Matrix::from_toml(&format!(
            "[defaults]\ntransport_ts = {{ zenoh = -1 }}\n{MIN}"
        ))
        .unwrap_err()
        .to_string();
        assert!(err.contains("defaults.transport_ts.zenoh = -1"), "{err}");
    }

    #[test]
    fn link_partitions_are_zenoh_only_and_checked() {
        let e = |t: &str| Matrix::from_toml(t).unwrap_err().to_string();
        let err = e(&format!(
            "{MIN}[[case]]\nname = \"p\"\nlink_partition = {{ at_s = 1, ms = 500 }}\n"
        ));
        assert!(
            err.contains("case[1] (p).link_partition: iceoryx2"),
            "{err}"
        );
        let err = e(&format!(
            "{MIN}[[case]]\nname = \"p\"\ntransports = [\"zenoh\"]\nlink_partition = {{ at_s = 1, ms = 0 }}\n"
        ));
        assert!(err.contains("link_partition.ms = 0"), "{err}");
        let m = Matrix::from_toml(&format!(
            "{MIN}[[case]]\nname = \"p\"\ntransports = [\"zenoh\"]\nlink_partition = {{ at_s = 1, ms = 500 }}\n"
        ))
        .unwrap();
        assert_eq!(
            m.cases[1].link_partition.as_ref().map(|l| l.nodes.clone()),
            Some(vec!["plant".to_owned()])
        );
    }

    #[test]
    fn safe_within_takes_ms_or_the_derived_bound() {
        let m = Matrix::from_toml(&format!(
            "{MIN}[[case]]\nname = \"a\"\npass = {{ safe_within = 21 }}\n[[case]]\nname = \"b\"\npass = {{ safe_within = \"watchdog+period\" }}\n"
        ))
        .unwrap();
        assert_eq!(m.cases[1].pass.safe_within, Some(SafeWithin::Ms(21.0)));
        assert_eq!(
            m.cases[2].pass.safe_within,
            Some(SafeWithin::Derived("watchdog+period".into()))
        );
    }

    #[test]
    fn shipped_matrix_loads_and_its_plans_exist() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(DEFAULT_MATRIX);
        let m = Matrix::load(&path).unwrap_or_else(|e| panic!("{e:#}"));
        for c in &m.cases {
            for (node, plan) in &c.faults {
                let text = std::fs::read_to_string(plan)
                    .unwrap_or_else(|e| panic!("{} {node}: {}: {e}", c.name, plan.display()));
                sbw_bus::FaultPlan::from_toml(&text)
                    .unwrap_or_else(|e| panic!("{}: {e}", plan.display()));
            }
        }
        assert!(m.cases.iter().any(|c| c.baseline));
        assert!(m.cases.iter().any(|c| c.garbage.is_some()));
        assert!(m.cases.iter().filter(|c| c.kill.is_some()).count() >= 3);
    }
}
