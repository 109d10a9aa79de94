//! The plan of a launch: every node's config completed with the manifest's rig, scenario,
//! controller, plant mode, bus and source pins, written into the run directory.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use sbw_bus::{BusConfig, TransportKind};
use sbw_nodes::{NodeConfig, PlantMode, Role, StartPolicy};
use sbw_runtime::Sources;
use sbw_sim::Scenario;

use crate::hil::PlannedEmulator;
use crate::manifest::{Manifest, ManifestNode, RestartPolicy};
use crate::options::LaunchOptions;

/// The completed node configs of a launch, written into `run_dir`.
#[derive(Debug)]
pub(crate) struct Plan {
    /// Bus nodes (a bridge has its own config format: None).
    pub nodes: Vec<(ManifestNode, Option<NodeConfig>, PathBuf)>,
    /// Emulators (no bus): started first, waited for until their Modbus port or pty is up.
    pub emulators: Vec<PlannedEmulator>,
    /// The launcher's own bus.
    pub launcher_bus: BusConfig,
    /// The rig name.
    pub rig: String,
    /// The rig side's result file.
    pub result: PathBuf,
    /// The MCAP file of the recorder, if one runs.
    pub recording: Option<PathBuf>,
    /// Steps the rig side runs.
    pub steps: u64,
    /// Simulated time of the run (s).
    pub duration: f64,
}

/// What every node of a launch shares.
struct Common<'a> {
    manifest: &'a Manifest,
    options: &'a LaunchOptions,
    run_dir: &'a Path,
    out_dir: PathBuf,
    transport: TransportKind,
    mode: PlantMode,
    rig: String,
    scenario: PathBuf,
    /// The Zenoh endpoint each bus node listens on.
    endpoints: Vec<String>,
    names: Vec<String>,
    sources: Sources,
    result: PathBuf,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).with_context(|| format!("{}: not found", p.display()))
}

/// Plans the launch of `m` with the overrides `o` into `run_dir`.
pub(crate) fn plan(m: &Manifest, o: &LaunchOptions, run_dir: &Path) -> Result<Plan> {
    let transport = o.transport.unwrap_or(m.transport);
    if transport == TransportKind::Inproc {
        bail!("transport = \"inproc\" cannot connect separate processes: use iceoryx2 or zenoh");
    }
    let rig = o.rig.clone().unwrap_or_else(|| m.rig.clone());
    sbw_schemas::validate_name("rig", &rig).map_err(|e| anyhow::anyhow!("rig = {rig:?}: {e}"))?;
    let scenario_path = absolute(o.scenario.as_deref().unwrap_or(&m.scenario))?;
    let scenario = Scenario::load(&scenario_path)?;
    let mode = o.mode.unwrap_or(m.mode);
    if mode == PlantMode::Lockstep
        && let Some(n) = m.nodes.iter().find(|n| {
            matches!(n.role, Role::Plant | Role::Bridge) && n.restart == RestartPolicy::OnFailure
        })
    {
        bail!(
            "node {}: restart = \"on_failure\" on the rig side needs mode = \"realtime\" (manifest or --mode) (a lockstep run cannot resume without its plant)",
            n.name()
        );
    }
    let bus_nodes = m.bus_nodes(o.no_recorder, o.zenoh_port.unwrap_or(m.zenoh_port));
    let nodes: Vec<&ManifestNode> = bus_nodes.iter().map(|(n, _)| *n).collect();
    let recorders = nodes.iter().filter(|n| n.role == Role::Recorder).count();
    if o.live.is_some() && recorders != 1 {
        bail!(
            "--live serves the recorder's channels: this launch has {recorders} recorders (needs exactly one; not with --no-recorder)"
        );
    }
    let common = Common {
        manifest: m,
        options: o,
        run_dir,
        out_dir: o
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(&m.name)),
        transport,
        mode,
        rig,
        scenario: scenario_path,
        endpoints: bus_nodes.iter().map(|(_, e)| e.clone()).collect(),
        names: nodes.iter().map(|n| n.name().to_owned()).collect(),
        sources: sources_of(&nodes),
        result: run_dir.join("plant-result.json"),
    };
    let mut planned = Vec::new();
    let mut recording = None;
    for (i, n) in nodes.iter().enumerate() {
        let (cfg, path) = common.node(i, n, &mut recording)?;
        planned.push(((*n).clone(), cfg, path));
    }
    let steps = match (mode, o.max_steps) {
        (PlantMode::Realtime, Some(s)) => s.min(scenario.steps()),
        _ => scenario.steps(),
    };
    Ok(Plan {
        launcher_bus: common.launcher_bus(planned.len()),
        emulators: common.emulators()?,
        nodes: planned,
        rig: common.rig,
        result: common.result,
        recording,
        steps,
        duration: steps as f64 * scenario.ts,
    })
}

/// Source pinning of a launch: the sensor topic belongs to the rig side (plant or bridge), the
/// command topic to the controllers; the control topic admits the launcher, the operator and the
/// rig side (which stops the run at its end). Node i has source id i + 1.
fn sources_of(nodes: &[&ManifestNode]) -> Sources {
    let ids = |roles: &[Role]| -> Vec<u32> {
        (0..nodes.len())
            .filter(|&i| roles.contains(&nodes[i].role))
            .map(|i| i as u32 + 1)
            .collect()
    };
    Sources {
        sensor: ids(&[Role::Plant, Role::Bridge]),
        command: ids(&[Role::Controller, Role::Echo]),
        control: Vec::new(),
    }
}

impl Common<'_> {
    /// Node i's completed config and its file (a bridge's own format: no NodeConfig).
    fn node(
        &self,
        i: usize,
        n: &ManifestNode,
        recording: &mut Option<PathBuf>,
    ) -> Result<(Option<NodeConfig>, PathBuf)> {
        let mut cfg = match n.role {
            Role::Bridge => crate::hil::placeholder_node_config(),
            _ => NodeConfig::load(&n.config)?,
        };
        cfg.name = n.name().to_owned();
        cfg.rig = self.rig.clone();
        cfg.node_id = i as u32 + 1;
        cfg.sources = self.sources.clone();
        cfg.scenario = self.scenario.clone();
        if let Some(c) = self.options.controller.or(self.manifest.controller) {
            cfg.controller_kind = Some(c);
        }
        cfg.bus = self.bus(i, n)?;
        if let (Some(rt), Role::Plant | Role::Controller) = (&self.options.realtime, n.role) {
            cfg.realtime = rt.clone();
        }
        let path = self.run_dir.join(format!("{}.toml", cfg.name));
        if n.role == Role::Bridge {
            cfg.plant.mode = self.mode;
            cfg.plant.result = Some(self.result.clone());
            cfg.plant.max_steps = self.options.max_steps;
            crate::hil::plan_bridge(&cfg, &n.config, &path)
                .with_context(|| format!("node {}", cfg.name))?;
            return Ok((None, path));
        }
        self.role_settings(&mut cfg, n.role, recording)?;
        cfg.validate()
            .with_context(|| format!("node {} ({})", cfg.name, n.config.display()))?;
        let text = toml::to_string(&cfg).context("serialising a node config")?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        Ok((Some(cfg), path))
    }

    /// Node i's bus: the manifest's, with the transport, the realtime flag, its Zenoh endpoints
    /// (it listens on its own and dials every node started before it) and its fault plan.
    fn bus(&self, i: usize, n: &ManifestNode) -> Result<BusConfig> {
        let mut bus = self.manifest.bus.clone();
        bus.transport = self.transport;
        bus.realtime = self.mode == PlantMode::Realtime;
        bus.zenoh.multicast_scouting = false;
        bus.zenoh.listen = vec![self.endpoints[i].clone()];
        bus.zenoh.connect = self.endpoints[..i].to_vec();
        // A node's own plan, else the manifest's `[bus] faults`; one counter file per node.
        if let Some(f) = n.faults.clone().or_else(|| bus.faults.clone()) {
            let out = self.out_dir()?;
            bus.faults = Some(absolute(&f)?);
            bus.faults_report = Some(out.join(format!("{}-faults.json", n.name())));
        }
        Ok(bus)
    }

    /// The output folder, created.
    fn out_dir(&self) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.out_dir)
            .with_context(|| format!("creating {}", self.out_dir.display()))?;
        absolute(&self.out_dir)
    }

    /// What the launcher sets per role.
    fn role_settings(
        &self,
        cfg: &mut NodeConfig,
        role: Role,
        recording: &mut Option<PathBuf>,
    ) -> Result<()> {
        match role {
            Role::Plant => {
                let p = &mut cfg.plant;
                p.mode = self.mode;
                p.start = StartPolicy::Control;
                p.wait_for = self
                    .names
                    .iter()
                    .filter(|x| **x != cfg.name)
                    .cloned()
                    .collect();
                p.result = Some(self.result.clone());
                p.stop_rig_at_end = true;
                p.start_timeout_s = p.start_timeout_s.max(self.manifest.start_timeout_s);
                if self.options.max_steps.is_some() {
                    p.max_steps = self.options.max_steps;
                }
            }
            Role::Recorder => {
                let file = self.out_dir()?.join(format!("{}.mcap", self.rig));
                cfg.recorder.output = file.clone();
                cfg.recorder.nodes = self.names.clone();
                cfg.recorder.csv |= self.options.csv;
                if let Some(addr) = self.options.live {
                    // The address asked for, at the config's own rate if it has a live section.
                    let mut live = cfg.recorder.live.take().unwrap_or_default();
                    live.addr = addr;
                    cfg.recorder.live = Some(live);
                }
                let report = format!("{}-recording.json", cfg.name);
                cfg.recorder.report = Some(self.run_dir.join(report));
                *recording = Some(file);
            }
            // A lockstep plant pauses whenever it likes (and the launcher, a recorder or the
            // machine may hold it up): that is no missing sample, so no SafeStop.
            Role::Controller if self.mode == PlantMode::Lockstep => {
                cfg.controller.safe_after_missed = 0;
            }
            Role::Controller | Role::Echo | Role::Emulator | Role::Bridge => {}
        }
        Ok(())
    }

    /// The launcher's bus: the test harness, never faulted; it dials every node.
    fn launcher_bus(&self, nodes: usize) -> BusConfig {
        let mut bus = self.manifest.bus.clone();
        bus.faults = None;
        bus.faults_report = None;
        bus.transport = self.transport;
        bus.zenoh.multicast_scouting = false;
        bus.zenoh.listen = Vec::new();
        bus.zenoh.connect = self.endpoints[..nodes].to_vec();
        bus
    }

    /// The emulators of the manifest, their configs completed with the run's scenario.
    fn emulators(&self) -> Result<Vec<PlannedEmulator>> {
        self.manifest
            .nodes
            .iter()
            .filter(|n| n.role == Role::Emulator)
            .map(|n| {
                let out = self.run_dir.join(format!("{}.toml", n.name()));
                crate::hil::plan_emulator(&n.config, n.name(), &self.scenario, &out)
                    .with_context(|| format!("node {}", n.name()))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(name: &str) -> Manifest {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/launch");
        Manifest::load(&dir.join(name)).expect("a shipped manifest")
    }

    #[test]
    fn a_rig_side_restarts_only_in_realtime() {
        let dir = tempfile::tempdir().unwrap();
        let mut m = manifest("realtime.toml");
        let plant = m.nodes.iter_mut().find(|n| n.role == Role::Plant).unwrap();
        plant.restart = RestartPolicy::OnFailure;
        plan(&m, &LaunchOptions::default(), dir.path()).expect("realtime: allowed");
        let lockstep = LaunchOptions {
            mode: Some(PlantMode::Lockstep),
            ..LaunchOptions::default()
        };
        let Err(e) = plan(&m, &lockstep, dir.path()) else {
            panic!("lockstep: a restarting rig side was accepted");
        };
        assert!(
            format!("{e:#}").contains("needs mode = \"realtime\""),
            "{e:#}"
        );
    }

    #[test]
    fn live_goes_to_the_one_recorder() {
        let dir = tempfile::tempdir().unwrap();
        let addr: std::net::SocketAddr = "127.0.0.1:9999".parse().unwrap();
        let live = LaunchOptions {
            live: Some(addr),
            out: Some(dir.path().join("out")),
            ..LaunchOptions::default()
        };
        let p = plan(&manifest("local.toml"), &live, dir.path()).expect("plans");
        let recorder = p
            .nodes
            .iter()
            .find_map(|(n, cfg, _)| (n.role == Role::Recorder).then_some(cfg.as_ref()))
            .flatten()
            .expect("a recorder");
        assert_eq!(recorder.recorder.live.as_ref().map(|l| l.addr), Some(addr));
        let none = LaunchOptions {
            no_recorder: true,
            ..live
        };
        let Err(e) = plan(&manifest("local.toml"), &none, dir.path()) else {
            panic!("--live without a recorder was accepted");
        };
        assert!(format!("{e:#}").contains("0 recorders"), "{e:#}");
    }
}
