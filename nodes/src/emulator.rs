//! `sbw emulator --config FILE`: the Section 6 bench emulated on this machine — a Modbus TCP
//! and/or RTU server (the drive and the angle sensor, laid out by the bridge's register map)
//! with the sbw-plant model stepping in real time. The server, drive logic, potentiometer noise
//! and fault injection are `sbw_bridge::emulator`; this module supplies the plant model and the
//! command line.
//!
//! Config file:
//! ```toml
//! scenario = "../scenarios/hil-step.toml"     # the plant: this scenario's [plant] section
//! register_map = "../bridge/bench-map.toml"   # shared with the bridge's config
//! [emulator]                                  # sbw_bridge::emulator::EmulatorSettings
//! period_s = 1e-3
//! tcp = "127.0.0.1:1502"
//! ```
//! The plant's own sensor model is not used: the emulated potentiometer is (noise in
//! `[emulator.sensor]`, quantisation by the map's ADC field).
//!
//! What the emulator assumes (the paper gives no model of its Section 6 rig): the mechanics are
//! the scenario's plant (Eq. 5 with the scenario's friction), the drive applies the torque
//! set-point instantly (no current loop, no lag) clamped to `[emulator.drive].max_torque`, and
//! the sensor is a potentiometer with white Gaussian noise read by a 16-bit ADC. The true angle
//! is in the final snapshot (`--json`); the metrics of `sbw run` are computed by the bridge on
//! the measured angle (see `crate::bridge`).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bridge::emulator::{BenchModel, EmulatorHandle, EmulatorSettings};
use sbw_bridge::regmap::RegisterMap;
use sbw_plant::{Plant, PlantConfig};
use serde::{Deserialize, Serialize};

/// The emulator's configuration file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorFile {
    /// Scenario whose `[plant]` is emulated (relative to this file).
    pub scenario: PathBuf,
    /// Register map (relative to this file).
    pub register_map: PathBuf,
    /// Servers, drive, sensor, faults.
    pub emulator: EmulatorSettings,
}

/// The plant model as the emulator's mechanics.
#[derive(Debug)]
pub struct PlantModel(pub Plant);

impl BenchModel for PlantModel {
    fn step(&mut self, torque: f64, dt: f64) {
        self.0.step(torque, dt);
    }
    fn angle(&self) -> f64 {
        self.0.angle()
    }
}

/// Reads the file and makes its paths relative to the current directory (joined with the
/// file's directory), without loading what they name.
pub fn read_file(path: &Path) -> Result<EmulatorFile> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut file: EmulatorFile =
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    file.register_map = dir.join(&file.register_map);
    file.scenario = dir.join(&file.scenario);
    Ok(file)
}

/// Loads the file: settings, map and plant configuration (errors name the file and field).
pub fn load(path: &Path) -> Result<(EmulatorSettings, RegisterMap, PlantConfig)> {
    let file = read_file(path)?;
    let map_path = &file.register_map;
    let map_text = std::fs::read_to_string(map_path).with_context(|| {
        format!(
            "{}: register_map: reading {}",
            path.display(),
            map_path.display()
        )
    })?;
    let map =
        RegisterMap::from_toml(&map_text).with_context(|| format!("{}", map_path.display()))?;
    let scenario = sbw_sim::Scenario::load(&file.scenario)
        .map_err(anyhow::Error::new)
        .with_context(|| format!("{}: scenario", path.display()))?;
    file.emulator
        .validate("emulator")
        .with_context(|| format!("{}", path.display()))?;
    Ok((file.emulator, map, scenario.plant))
}

/// Starts an emulator from a file, with overrides (tests use a free port).
pub fn start(path: &Path, tcp_override: Option<&str>) -> Result<EmulatorHandle> {
    let (mut settings, map, plant) = load(path)?;
    if let Some(a) = tcp_override {
        settings.tcp = Some(a.to_string());
    }
    let plant = Plant::new(plant).map_err(|e| anyhow::anyhow!("{}: plant: {e}", path.display()))?;
    Ok(EmulatorHandle::start(settings, map, PlantModel(plant))?)
}

/// `sbw emulator`: serves until SIGINT/SIGTERM or `duration_s`; prints a line with the
/// addresses at start (stdout: `listening tcp=ADDR rtu=PATH`, also on stderr), and the final
/// state as JSON with `--json` (else a summary on stderr).
pub fn command(
    path: &Path,
    tcp_override: Option<&str>,
    duration_s: Option<f64>,
    json: bool,
) -> Result<ExitCode> {
    if let Some(d) = duration_s {
        sbw_config::seconds("--duration", d, crate::config::MAX_WAIT_S)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing a signal handler")?;
    }
    let emu = start(path, tcp_override)?;
    let line = format!(
        "listening tcp={} rtu={}",
        emu.tcp_addr().map_or("-".into(), |a| a.to_string()),
        emu.rtu_path().unwrap_or("-")
    );
    eprintln!("sbw emulator: {line} ({})", path.display());
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}")?;
        out.flush()?;
    }
    let end = duration_s.map(|d| Instant::now() + Duration::from_secs_f64(d));
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let snap = emu.stop();
    if json {
        let mut out = std::io::stdout().lock();
        serde_json::to_writer(&mut out, &snap)?;
        writeln!(out)?;
    } else {
        eprintln!(
            "sbw emulator: stopped after {:.1} s emulated ({} steps, {} late), {} requests, {} exceptions, {} unanswered, {} enables; true angle {:.4} rad",
            snap.t,
            snap.steps,
            snap.late_steps,
            snap.requests,
            snap.exceptions,
            snap.unanswered,
            snap.enables,
            snap.angle
        );
    }
    Ok(ExitCode::SUCCESS)
}
