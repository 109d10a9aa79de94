//! The case's own copy of its graph: a manifest with a unique rig name, a free block of Zenoh
//! ports, the short scenario, the case's fault plans on their nodes, and for a link partition
//! the far-side nodes in a network namespace of their own.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use sbw_bus::TransportKind;
use sbw_launch::netns::{End, VethLink};
use sbw_launch::{Manifest, ManifestNode, RestartPolicy};
use sbw_nodes::Role;

use super::observed::RunCtx;
use crate::matrix::{Case, LinkPartition, Matrix, SafeWithin};

/// One case made ready to run: its directory and the manifest `sbw run` is given.
#[derive(Debug)]
pub(super) struct PreparedCase {
    /// The case's directory (canonical): manifest, scenario, recording, reports, stderr.
    pub dir: PathBuf,
    /// The manifest as written to `manifest_path`.
    pub manifest: Manifest,
    /// Where the manifest is.
    pub manifest_path: PathBuf,
    /// The unique rig name of this run.
    pub rig: String,
    /// First port of the run's Zenoh block.
    pub port: u16,
    /// Node names, in manifest order (node ids 1, 2, ...).
    pub names: Vec<String>,
    /// The rig-side node (plant or bridge): its status is the time origin of interventions.
    pub rig_node: String,
    /// The simulated plant publishes the state at t_N as one more sample; a bridge does not.
    pub rig_is_plant: bool,
    /// The link partition's namespace (removed on drop) and its settings.
    pub link: Option<(VethLink, LinkPartition)>,
    /// The bound on the time to the safe state (ms), when the case has one.
    pub safe_bound_ms: Option<f64>,
    /// How long the simulated plant holds a command before zero torque (`command_hold_s`, ms).
    pub command_hold_ms: Option<f64>,
}

/// Writes the case's directory and manifest.
pub(super) fn prepare(ctx: &RunCtx<'_>) -> Result<PreparedCase> {
    let (case, matrix) = (ctx.case, ctx.matrix);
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
    install_fault_plans(&mut m, case, base)?;
    for n in &mut m.nodes {
        n.config = std::fs::canonicalize(&n.config)
            .with_context(|| format!("{}: not found", n.config.display()))?;
    }
    let link = match &case.link_partition {
        Some(l) => Some((isolate(&mut m, l, ctx.index, case, base)?, l.clone())),
        None => None,
    };
    if let Some(k) = &case.kill {
        let Some(n) = m.nodes.iter_mut().find(|n| n.name() == k.node) else {
            bail!(
                "case {}: kill.node = {:?}: no such node in {}",
                case.name,
                k.node,
                base.display()
            );
        };
        if k.restart {
            n.restart = RestartPolicy::OnFailure;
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
    let safe_bound_ms = match &case.pass.safe_within {
        Some(SafeWithin::Ms(v)) => Some(*v),
        Some(SafeWithin::Derived(_)) => Some(derived_bound(&rig_config, ts)?),
        None => None,
    };
    let command_hold_ms = std::fs::read_to_string(&rig_config)
        .ok()
        .and_then(|t| toml::from_str::<toml::Value>(&t).ok())
        .and_then(|v| find_number(&v, "command_hold_s"))
        .map(|s| s * 1e3);
    let rig_is_plant = m
        .nodes
        .iter()
        .any(|n| n.role == Role::Plant && n.name() == rig_node);
    Ok(PreparedCase {
        dir,
        manifest: m,
        manifest_path,
        rig,
        port,
        names,
        rig_node,
        rig_is_plant,
        link,
        safe_bound_ms,
        command_hold_ms,
    })
}

/// Points each node the case names under `faults` at its plan (canonical path).
fn install_fault_plans(m: &mut Manifest, case: &Case, base: &Path) -> Result<()> {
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
    Ok(())
}

/// A link partition: its nodes in a namespace of their own, the rest listening on this side's
/// address of the veth pair (reachable from both sides).
fn isolate(
    m: &mut Manifest,
    l: &LinkPartition,
    index: usize,
    case: &Case,
    base: &Path,
) -> Result<VethLink> {
    for node in &l.nodes {
        if !m.nodes.iter().any(|n| n.name() == node) {
            bail!(
                "case {}: link_partition.nodes: no node {node:?} in {}",
                case.name,
                base.display()
            );
        }
    }
    let ns = link_netns(index)?;
    m.zenoh_host = ns.a.addr.clone();
    for n in m
        .nodes
        .iter_mut()
        .filter(|n| l.nodes.iter().any(|x| x == n.name()))
    {
        n.netns = ns.b.netns.clone();
        n.host = Some(ns.b.addr.clone());
    }
    Ok(ns)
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
    let duration = m.defaults.duration_s;
    t.insert("duration".into(), toml::Value::Float(duration));
    // The metrics cover the case's run: one window over all of it (the grid stays).
    let metrics = t
        .entry("metrics")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let Some(metrics) = metrics.as_table_mut() {
        metrics.remove("windows");
        for (k, v) in [
            ("start_s", 0.0),
            ("end_s", duration),
            ("window_s", duration),
        ] {
            metrics.insert(k.into(), toml::Value::Float(v));
        }
    }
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

fn rig_side(m: &Manifest) -> Option<&ManifestNode> {
    m.nodes
        .iter()
        .find(|n| n.role == Role::Plant)
        .or_else(|| m.nodes.iter().find(|n| n.name() == "bridge"))
}
