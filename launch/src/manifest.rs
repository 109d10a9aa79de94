//! Launch manifests (`deploy/launch/*.toml`): the process graph of one run.
//!
//! ```toml
//! name = "local"
//! rig = "local"                              # topics sbw/<rig>/...; `sbw run --rig` overrides
//! scenario = "../scenarios/paper-env1.toml"  # relative to the manifest
//! # controller = "ait2fls"                  # default: the scenario's controller.default
//! mode = "lockstep"                          # "lockstep" | "realtime"
//! transport = "iceoryx2"                     # `sbw run --transport` overrides
//! zenoh_port = 7447                          # zenoh: node i listens on tcp/<host>:(port + i)
//! # zenoh_host = "127.0.0.1"                 # default listen address; [[node]] host overrides
//! [bus]                                      # sbw_bus::BusConfig given to every node
//! wait = "block"
//! [[node]]
//! role = "plant"
//! config = "../nodes/plant.toml"             # the node's own settings; the launcher sets rig,
//!                                            # scenario, controller, bus and the start policy
//! restart = "never"                          # "never" | "on_failure" (rig side: realtime only)
//! # netns = "benchA"                          # run inside a network namespace (root)
//! # host = "10.0.0.2"                         # this node's Zenoh listen address
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use sbw_bus::{BusConfig, TransportKind};
use serde::{Deserialize, Serialize};

use sbw_nodes::config::MAX_WAIT_S;
use sbw_nodes::{PlantMode, Role};
use sbw_sim::ControllerKind;

/// What the supervisor does when a node exits with a failure before the run is over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestartPolicy {
    /// Stop the whole graph and report the failure.
    #[default]
    Never,
    /// Start the node again (at most `max_restarts` times). On the rig side (plant or bridge)
    /// only in realtime: the launcher sends it Start again and the controller answers its new
    /// samples; a lockstep run cannot resume without its plant.
    OnFailure,
}

/// One node of the graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestNode {
    /// Its role.
    pub role: Role,
    /// Node name (default: the role's name).
    #[serde(default)]
    pub name: Option<String>,
    /// Its config file (relative to the manifest).
    pub config: PathBuf,
    /// Restart policy.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts allowed with `on_failure`.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// A fault plan for this node's transport (bus/FAULTS.md; relative to the manifest). The
    /// layer's counters go to `<out>/<name>-faults.json` when the node exits (`sbw faults`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<PathBuf>,
    /// Run this node inside a Linux network namespace (`ip netns exec NAME`; needs root and
    /// iproute2). The namespace must exist and reach the other nodes' `host` addresses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub netns: Option<String>,
    /// Zenoh: the address this node listens on (default: the manifest's `zenoh_host`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

fn default_max_restarts() -> u32 {
    3
}

impl ManifestNode {
    /// Node name.
    pub fn name(&self) -> &str {
        self.name.as_deref().unwrap_or(self.role.name())
    }
}

fn default_zenoh_port() -> u16 {
    7447
}

fn default_zenoh_host() -> String {
    "127.0.0.1".into()
}

fn default_timeout() -> f64 {
    60.0
}

fn default_stop_timeout() -> f64 {
    10.0
}

/// A launch manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Name (reports, default output directory).
    pub name: String,
    /// What it is for.
    #[serde(default)]
    pub description: String,
    /// Rig name.
    pub rig: String,
    /// Scenario file (relative to the manifest).
    pub scenario: PathBuf,
    /// Controller (default: the scenario's).
    #[serde(default)]
    pub controller: Option<ControllerKind>,
    /// Plant mode.
    #[serde(default)]
    pub mode: PlantMode,
    /// Transport of every node.
    pub transport: TransportKind,
    /// Zenoh: first port; node i listens on port + i.
    #[serde(default = "default_zenoh_port")]
    pub zenoh_port: u16,
    /// Zenoh: the address nodes listen on (a node's `host` overrides). Default 127.0.0.1.
    #[serde(default = "default_zenoh_host")]
    pub zenoh_host: String,
    /// Give up when the nodes are not all Ready within this time (s).
    #[serde(default = "default_timeout")]
    pub start_timeout_s: f64,
    /// After the run (or a stop request), how long the nodes get to exit before SIGTERM and,
    /// the same time later, SIGKILL (s).
    #[serde(default = "default_stop_timeout")]
    pub stop_timeout_s: f64,
    /// Bus settings of every node (`transport` and Zenoh endpoints are set by the launcher).
    #[serde(default)]
    pub bus: BusConfig,
    /// The nodes, started in this order.
    #[serde(rename = "node")]
    pub nodes: Vec<ManifestNode>,
}

impl Manifest {
    /// The bus nodes a launch starts (emulators have no bus; `no_recorder` leaves recorders
    /// out), in start order, with their Zenoh listen endpoint `tcp/<host>:<port + i>`.
    pub fn bus_nodes(&self, no_recorder: bool, port: u16) -> Vec<(&ManifestNode, String)> {
        self.nodes
            .iter()
            .filter(|n| !(no_recorder && n.role == Role::Recorder) && n.role != Role::Emulator)
            .enumerate()
            .map(|(i, n)| {
                let host = n.host.as_deref().unwrap_or(&self.zenoh_host);
                (n, format!("tcp/{host}:{}", usize::from(port) + i))
            })
            .collect()
    }

    /// Reads, resolves paths against the manifest's directory, validates.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut m: Self =
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        if m.scenario.is_relative() {
            m.scenario = base.join(&m.scenario);
        }
        sbw_bus::fault::resolve_paths(&mut m.bus, base);
        for n in &mut m.nodes {
            if n.config.is_relative() {
                n.config = base.join(&n.config);
            }
            if let Some(f) = n.faults.as_mut().filter(|f| f.is_relative()) {
                *f = base.join(&*f);
            }
        }
        m.validate()
            .with_context(|| format!("in {}", path.display()))?;
        Ok(m)
    }

    /// Rejects graphs that cannot run, naming the field and the value.
    pub fn validate(&self) -> Result<()> {
        sbw_schemas::validate_name("rig", &self.rig)
            .map_err(|e| anyhow::anyhow!("rig = {:?}: {e}", self.rig))?;
        for (field, v) in [
            ("start_timeout_s", self.start_timeout_s),
            ("stop_timeout_s", self.stop_timeout_s),
        ] {
            sbw_config::seconds(field, v, MAX_WAIT_S).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let plants = self
            .nodes
            .iter()
            .filter(|n| matches!(n.role, Role::Plant | Role::Bridge))
            .count();
        if plants != 1 {
            bail!(
                "node: {plants} nodes with role = \"plant\" or \"bridge\"; a graph needs exactly one rig side"
            );
        }
        let mut names: Vec<&str> = self.nodes.iter().map(ManifestNode::name).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("node: name {:?} used twice", w[0]);
        }
        for n in &self.nodes {
            sbw_schemas::validate_name("node.name", n.name())
                .map_err(|e| anyhow::anyhow!("node.name = {:?}: {e}", n.name()))?;
        }
        for (what, h) in std::iter::once(("zenoh_host", self.zenoh_host.as_str())).chain(
            self.nodes
                .iter()
                .filter_map(|n| n.host.as_deref().map(|h| ("node.host", h))),
        ) {
            if h.parse::<std::net::IpAddr>().is_err() {
                bail!("{what} = {h:?}: not an IP address");
            }
        }
        for n in &self.nodes {
            if let Some(ns) = &n.netns {
                let ok = !ns.is_empty()
                    && ns.len() <= 64
                    && ns
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
                if !ok {
                    bail!(
                        "node {}: netns = {ns:?}: expected a namespace name (letters, digits, - _ .)",
                        n.name()
                    );
                }
                if n.role == Role::Emulator {
                    bail!(
                        "node {}: netns: an emulator has no bus; run it where its bridge reaches it",
                        n.name()
                    );
                }
            }
        }
        if usize::from(self.zenoh_port) + self.nodes.len() > usize::from(u16::MAX) {
            bail!(
                "zenoh_port = {}: no room for {} ports above it",
                self.zenoh_port,
                self.nodes.len()
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_manifests_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/launch");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                let m = Manifest::load(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
                for node in &m.nodes {
                    match node.role {
                        Role::Bridge => {
                            sbw_nodes::bridge::BridgeNodeConfig::load(&node.config)
                                .unwrap_or_else(|e| panic!("{}: {e}", node.config.display()));
                        }
                        Role::Emulator => {
                            sbw_nodes::emulator::load(&node.config).unwrap();
                        }
                        _ => {
                            sbw_nodes::NodeConfig::load(&node.config).unwrap();
                        }
                    }
                }
                n += 1;
            }
        }
        assert!(n >= 2);
    }

    #[test]
    fn rejects_bad_graphs() {
        let base = "name = \"x\"\nrig = \"r\"\nscenario = \"s.toml\"\ntransport = \"zenoh\"\n";
        let two = format!(
            "{base}[[node]]\nrole = \"plant\"\nconfig = \"p.toml\"\n[[node]]\nrole = \"plant\"\nname = \"p2\"\nconfig = \"p.toml\"\n"
        );
        let m: Manifest = toml::from_str(&two).unwrap();
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("2 nodes with role")
        );
        let dup = format!(
            "{base}[[node]]\nrole = \"plant\"\nconfig = \"p.toml\"\n[[node]]\nrole = \"controller\"\nname = \"plant\"\nconfig = \"c.toml\"\n"
        );
        let m: Manifest = toml::from_str(&dup).unwrap();
        assert!(m.validate().unwrap_err().to_string().contains("used twice"));
        let bad = format!(
            "{base}stop_timeout_s = -1.0\n[[node]]\nrole = \"plant\"\nconfig = \"p.toml\"\n"
        );
        let m: Manifest = toml::from_str(&bad).unwrap();
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("stop_timeout_s = -1")
        );
        assert!(toml::from_str::<Manifest>(&format!("{base}colour = 2\nnode = []\n")).is_err());
        // Finite but absurd: would overflow Instant arithmetic at start.
        let huge = format!(
            "{base}start_timeout_s = 1e20\n[[node]]\nrole = \"plant\"\nconfig = \"p.toml\"\n"
        );
        let m: Manifest = toml::from_str(&huge).unwrap();
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("start_timeout_s = 1e20"), "{e}");
    }

    #[test]
    fn hosts_and_namespaces_place_the_endpoints() {
        let base = "name = \"x\"\nrig = \"r\"\nscenario = \"s.toml\"\ntransport = \"zenoh\"\nzenoh_host = \"10.1.0.1\"\n";
        let nodes = "[[node]]\nrole = \"emulator\"\nconfig = \"e.toml\"\n[[node]]\nrole = \"plant\"\nconfig = \"p.toml\"\nnetns = \"rigA\"\nhost = \"10.1.0.2\"\n[[node]]\nrole = \"controller\"\nconfig = \"c.toml\"\n[[node]]\nrole = \"recorder\"\nconfig = \"r.toml\"\n";
        let m: Manifest = toml::from_str(&format!("{base}{nodes}")).unwrap();
        m.validate().unwrap();
        let eps: Vec<(String, String)> = m
            .bus_nodes(true, 7000)
            .into_iter()
            .map(|(n, e)| (n.name().to_owned(), e))
            .collect();
        assert_eq!(
            eps,
            [
                ("plant".to_owned(), "tcp/10.1.0.2:7000".to_owned()),
                ("controller".to_owned(), "tcp/10.1.0.1:7001".to_owned()),
            ]
        );
        let err = |text: String| {
            toml::from_str::<Manifest>(&text)
                .unwrap()
                .validate()
                .unwrap_err()
                .to_string()
        };
        let e = err(format!("{base}{nodes}").replace("10.1.0.2", "bench-pc"));
        assert!(
            e.contains("node.host = \"bench-pc\": not an IP address"),
            "{e}"
        );
        let e = err(format!("{base}{nodes}").replace("rigA", "rig A"));
        assert!(e.contains("netns = \"rig A\""), "{e}");
        let e = err(format!("{base}{nodes}").replace(
            "config = \"e.toml\"\n",
            "config = \"e.toml\"\nnetns = \"n\"\n",
        ));
        assert!(e.contains("an emulator has no bus"), "{e}");
    }
}
