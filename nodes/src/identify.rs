//! `sbw identify RECORDING.mcap`: the rig of a recorded run, as a model that `sbw sim` and
//! `sbw emulator` load.
//!
//! The recording gives the loop's samples (angle y_k, command u_k) and the scenario the run was
//! made with; that scenario's plant is the base rig: its transmission ratio k anchors the torque
//! scale, its B_e the split of the viscous coefficient, and its integrator, torque limit and
//! initial state are kept (see `sbw_identify::model`). What is written:
//! - `scenario.toml`: the recording's scenario with `[plant]` replaced by the identified rig
//!   (name `<scenario>-identified`);
//! - `emulator.toml` (with an emulator file to start from): that file with the identified
//!   scenario and the identified sensor noise;
//! - the figure and `identified.json` (written by the command).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use sbw_identify::{FrictionKind, Identification, Options, Record, Rig, Structure};
use sbw_plant::PlantConfig;
use sbw_sim::Scenario;
use serde::Serialize;

use crate::report::recorded_loop;

/// What to identify.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// The friction model.
    pub friction: FrictionKind,
    /// Identify a first-order motor lag.
    pub lag: bool,
    /// Only the samples from this time on (s).
    pub from_s: Option<f64>,
    /// Only the samples before this time (s).
    pub to_s: Option<f64>,
    /// Report the parameters anchored on this known J_e (kg·m²) with the torque gain they imply.
    pub inertia: Option<f64>,
    /// Periods between a sample and the command acting on the rig.
    pub delay: usize,
    /// Levenberg-Marquardt patience.
    pub patience: usize,
}

/// The outcome of [`identify`].
#[derive(Debug, Clone)]
pub struct Identified {
    /// The recording's scenario.
    pub base: Scenario,
    /// Where the sample instants come from: `scheduled` (k·Ts) or `published` (the rig's clock).
    pub clock: &'static str,
    /// Index of the record's first sample in the recording.
    pub first_k: usize,
    /// The samples identified.
    pub record: Record,
    /// The estimate.
    pub identification: Identification,
    /// The identified `[plant]`.
    pub plant: PlantConfig,
    /// The identified scenario, as written to `scenario.toml`.
    pub scenario_toml: String,
    /// The same rig anchored on a known inertia, and the torque gain that implies.
    pub anchored: Option<(Rig, f64)>,
}

/// The sample range of `[from_s, to_s)` in a run of `n` samples every `ts`.
fn window(n: usize, ts: f64, from_s: Option<f64>, to_s: Option<f64>) -> Result<(usize, usize)> {
    let index = |t: f64, what: &str| -> Result<usize> {
        if !(t.is_finite() && t >= 0.0) {
            bail!("--{what} {t}: must be a time in seconds, at least 0");
        }
        Ok(((t / ts).round() as usize).min(n))
    };
    let a = from_s.map_or(Ok(0), |t| index(t, "from"))?;
    let b = to_s.map_or(Ok(n), |t| index(t, "to"))?;
    if a >= b {
        bail!(
            "the window [{:.3} s, {:.3} s) holds no sample (the recording has {:.3} s)",
            a as f64 * ts,
            b as f64 * ts,
            n as f64 * ts
        );
    }
    Ok((a, b))
}

/// The instants the samples were taken, when the recording says: a rig on the clock (bridge,
/// realtime plant) publishes sample k at about t0 + k·Ts, and its published instants (median
/// spacing within ±50 % of Ts) are used, so a slipped period counts as the time it took. A
/// lockstep plant publishes as fast as the loop runs: its samples are k·Ts apart by definition.
fn sample_instants(published: &[f64], ts: f64) -> Option<&[f64]> {
    let mut gaps: Vec<f64> = published
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite())
        .collect();
    if gaps.len() < 2 {
        return None;
    }
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    (median >= 0.5 * ts && median <= 1.5 * ts).then_some(published)
}

/// The identified scenario's TOML: the recording's scenario with `[plant]` replaced.
fn scenario_text(
    base_toml: &str,
    base: &Scenario,
    plant: &PlantConfig,
    source: &str,
) -> Result<String> {
    let mut table: toml::Table =
        toml::from_str(base_toml).context("the recording's scenario_toml is not TOML")?;
    table.insert(
        "plant".into(),
        toml::Value::try_from(plant).context("the identified plant as TOML")?,
    );
    table.insert("name".into(), format!("{}-identified", base.name).into());
    table.insert(
        "description".into(),
        format!(
            "{}: plant identified by sbw identify from {source}",
            base.description
        )
        .into(),
    );
    let body = toml::to_string(&table).context("writing the identified scenario")?;
    let text = format!(
        "# Written by `sbw identify {source}`: the recorded scenario with the identified [plant].\n{body}"
    );
    Scenario::from_toml_str(&text, "the identified scenario")
        .context("the identified scenario does not load")?;
    Ok(text)
}

/// Identifies the rig of `path`; `progress(simulations, rms)` follows the fit.
pub fn identify(path: &Path, req: &Request, progress: &dyn Fn(usize, f64)) -> Result<Identified> {
    if let Some(j) = req.inertia
        && !(j.is_finite() && j > 0.0)
    {
        bail!("--inertia {j}: must be a positive inertia (kg·m²)");
    }
    let recorded = recorded_loop(path)?;
    let base = recorded.scenario;
    let ts = base.ts;
    let (a, b) = window(recorded.angle.len(), ts, req.from_s, req.to_s)?;
    let mut record = Record::new(
        ts,
        recorded.angle[a..b].to_vec(),
        recorded.torque[a..b].to_vec(),
    )
    .with_context(|| format!("{}", path.display()))?;
    let instants = sample_instants(&recorded.published[a..b], ts);
    if let Some(t) = instants {
        record = record.with_times(t);
    }
    let clock = if instants.is_some() {
        "published"
    } else {
        "scheduled"
    };
    let options = Options {
        structure: Structure {
            friction: req.friction,
            lag: req.lag,
        },
        patience: req.patience,
        delay: req.delay,
        ..Options::default()
    };
    let identification = sbw_identify::identify(&record, &base.plant, &options, progress)
        .with_context(|| format!("identifying {}", path.display()))?;
    let plant = identification.plant(&base.plant);
    let source = path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    let scenario_toml = scenario_text(&recorded.scenario_toml, &base, &plant, &source)?;
    let anchored = req.inertia.map(|j| identification.rig.with_inertia(j));
    Ok(Identified {
        base,
        clock,
        first_k: a,
        record,
        identification,
        plant,
        scenario_toml,
        anchored,
    })
}

/// Writes `scenario.toml` into `dir`, and `emulator.toml` from `emulator` (an emulator file whose
/// scenario is replaced by the identified one and whose sensor noise by the identified noise);
/// returns the paths. Both files are loaded back before this returns.
pub fn write_models(id: &Identified, dir: &Path, emulator: Option<&Path>) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, &id.scenario_toml)
        .with_context(|| format!("writing {}", scenario.display()))?;
    let mut files = vec![scenario];
    if let Some(base) = emulator {
        let mut file = crate::emulator::read_file(base)?;
        file.register_map = std::path::absolute(&file.register_map)
            .with_context(|| format!("{}: register_map", base.display()))?;
        file.scenario = "scenario.toml".into();
        file.emulator.sensor.noise_std = id.identification.sensor.noise_std;
        let text = format!(
            "# Written by `sbw identify`: {} emulating the identified rig (scenario.toml).\n{}",
            base.display(),
            toml::to_string(&file).context("writing the emulator file")?
        );
        let path = dir.join("emulator.toml");
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        crate::emulator::load(&path).context("the identified emulator file does not load")?;
        files.push(path);
    }
    Ok(files)
}

/// The unit of a fitted parameter.
fn unit(name: &str) -> &'static str {
    match name {
        "j_e" => "kg·m²",
        "viscous" | "sigma1" => "N·m·s/rad",
        "eta" | "fc" | "fs" => "N·m",
        "vs" => "rad/s",
        "sigma0" => "N·m/rad",
        "lag" => "s",
        _ => "",
    }
}

/// One parameter in `--json` and `identified.json`.
#[derive(Debug, Serialize)]
struct ParameterJson<'a> {
    name: &'a str,
    value: f64,
    std_error: f64,
    initial: f64,
    unit: &'static str,
}

/// The `--json` object (and `identified.json`).
#[derive(Debug, Serialize)]
pub struct IdentifyJson<'a> {
    recording: String,
    scenario: &'a str,
    model: &'static str,
    lag: bool,
    delay_samples: usize,
    clock: &'static str,
    window_s: [f64; 2],
    samples: usize,
    moving: usize,
    parameters: Vec<ParameterJson<'a>>,
    rig: &'a Rig,
    torque_gain: f64,
    anchored: Option<&'a Rig>,
    plant: &'a PlantConfig,
    sensor: sbw_identify::SensorEstimate,
    residual_rms: f64,
    equation_error_rms: f64,
    simulations: usize,
    converged: bool,
    termination: &'a str,
    files: Vec<String>,
}

impl<'a> IdentifyJson<'a> {
    /// The object for `id` read from `recording`, listing `files`.
    pub fn of(id: &'a Identified, recording: &Path, files: &[PathBuf]) -> Self {
        let r = &id.identification;
        let ts = id.record.ts();
        Self {
            recording: recording.display().to_string(),
            scenario: &id.base.name,
            model: r.structure.friction.name(),
            lag: r.structure.lag,
            delay_samples: r.delay,
            clock: id.clock,
            window_s: [
                id.first_k as f64 * ts,
                (id.first_k + id.record.len()) as f64 * ts,
            ],
            samples: r.samples,
            moving: r.moving,
            parameters: r
                .parameters
                .iter()
                .map(|p| ParameterJson {
                    name: p.name,
                    value: p.value,
                    std_error: p.std_error,
                    initial: p.initial,
                    unit: unit(p.name),
                })
                .collect(),
            rig: &r.rig,
            torque_gain: id.anchored.map_or(1.0, |(_, g)| g),
            anchored: id.anchored.as_ref().map(|(rig, _)| rig),
            plant: &id.plant,
            sensor: r.sensor,
            residual_rms: r.residual_rms,
            equation_error_rms: r.equation_error_rms,
            simulations: r.simulations,
            converged: r.converged,
            termination: &r.termination,
            files: files.iter().map(|f| f.display().to_string()).collect(),
        }
    }
}

/// The table `sbw identify` prints.
pub fn table(id: &Identified) -> String {
    use std::fmt::Write as _;
    let r = &id.identification;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} model{}, {} samples ({} moving), Ts = {} s ({} instants), commands acting {} period(s) after their sample",
        r.structure.friction.name(),
        if r.structure.lag {
            " with motor lag"
        } else {
            ""
        },
        r.samples,
        r.moving,
        id.record.ts(),
        id.clock,
        r.delay
    );
    let _ = writeln!(
        s,
        "{:<8} {:>14} {:>12} {:>14}  unit",
        "param", "value", "std error", "regression"
    );
    for p in &r.parameters {
        let _ = writeln!(
            s,
            "{:<8} {:>14.6} {:>12.3e} {:>14.6}  {}",
            p.name,
            p.value,
            p.std_error,
            p.initial,
            unit(p.name)
        );
    }
    if let Some((rig, gain)) = &id.anchored {
        let _ = writeln!(
            s,
            "anchored on J_e = {}: torque gain {gain:.6}, B {:.6}, η {:.6}, F_c {:.6}, F_s {:.6}",
            rig.j_e, rig.viscous, rig.eta, rig.fc, rig.fs
        );
    }
    let _ = writeln!(
        s,
        "sensor: noise {:.3e} rad, quantisation {:.3e} rad; output error {:.3e} rad RMS ({} simulations, {})",
        r.sensor.noise_std,
        r.sensor.quantization,
        r.residual_rms,
        r.simulations,
        if r.converged {
            "converged"
        } else {
            "not converged"
        }
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rig_on_the_clock_gives_its_instants_a_lockstep_plant_does_not() {
        let ts = 1e-3;
        let clocked: Vec<f64> = (0..100).map(|k| 5.0 + f64::from(k) * ts).collect();
        assert!(sample_instants(&clocked, ts).is_some());
        let lockstep: Vec<f64> = (0..100).map(|k| 5.0 + f64::from(k) * 2e-5).collect();
        assert!(sample_instants(&lockstep, ts).is_none());
        assert!(sample_instants(&[f64::NAN; 10], ts).is_none());
    }

    #[test]
    fn a_window_is_refused_when_empty_or_negative() {
        assert_eq!(window(1000, 1e-3, None, None).unwrap(), (0, 1000));
        assert_eq!(
            window(1000, 1e-3, Some(0.2), Some(0.5)).unwrap(),
            (200, 500)
        );
        assert_eq!(window(1000, 1e-3, None, Some(9.0)).unwrap(), (0, 1000));
        let e = window(1000, 1e-3, Some(0.5), Some(0.2))
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds no sample"), "{e}");
        assert!(window(1000, 1e-3, Some(-1.0), None).is_err());
    }
}
