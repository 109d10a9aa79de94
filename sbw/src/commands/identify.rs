//! `sbw identify`: the plant and friction of a recorded run, as files `sbw sim` and
//! `sbw emulator` load.

use std::cell::Cell;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_identify::FrictionKind;
use sbw_identify::equation_error::friction_points;
use sbw_identify::output_error::simulate;
use sbw_nodes::identify::{Identified, IdentifyJson, Request, identify, table, write_models};
use sbw_studies::figures::write_identification_figure;

/// The friction model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Model {
    /// F_c sgn(δ̇) plus viscous friction.
    Coulomb,
    /// The static Stribeck curve (F_c, F_s, v_s) plus viscous friction.
    Stribeck,
    /// LuGre (Eq. 6): the Stribeck curve and the bristle dynamics (σ0, σ1).
    Lugre,
}

impl From<Model> for FrictionKind {
    fn from(m: Model) -> Self {
        match m {
            Model::Coulomb => Self::Coulomb,
            Model::Stribeck => Self::Stribeck,
            Model::Lugre => Self::LuGre,
        }
    }
}

/// `sbw identify` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    long_about = "Estimates the plant of Eq. 5 (J_e, the total viscous coefficient B = B_e + σ2, η of the \
self-aligning torque), its friction (F_c, F_s, v_s; σ0, σ1 for LuGre), optionally a first-order motor \
lag, and the sensor's noise and quantisation from a recorded run (real bench through the bridge, the \
emulator, or the simulated plant): a least-squares regression on smoothed derivatives, then \
Levenberg-Marquardt on the simulation error of the sbw-plant model, with standard errors.\n\n\
The torque scale is anchored by the recorded scenario's transmission ratio k with a torque gain of 1 \
(--inertia re-anchors the report on a known J_e), and B_e keeps the scenario's value (σ2 takes the \
rest of B): the motion alone cannot tell these apart. Record an excitation scenario \
(deploy/scenarios/identify-*.toml) for parameters the data determine well.",
    after_help = "Examples:\n  sbw run deploy/launch/identify.toml\n  sbw identify out/identify/identify.mcap --model lugre --out out/identified\n  sbw identify rec.mcap --model stribeck --lag --emulator deploy/emulator/bench.toml --out out/rig --json\n  sbw sim out/identified/scenario.toml"
)]
pub struct Args {
    /// An MCAP file written by `sbw node recorder` (or `sbw run`).
    recording: PathBuf,
    /// Friction model to fit.
    #[arg(long, value_enum, default_value = "stribeck")]
    model: Model,
    /// Also identify a first-order motor lag T (τ_sm follows the command with T τ̇ = u − τ).
    #[arg(long)]
    lag: bool,
    /// Use the samples from this time on (s).
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Use the samples before this time (s).
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// Report the parameters for this known J_e (kg·m²) and the torque gain it implies (the
    /// written plant is the same motion either way).
    #[arg(long, value_name = "KG_M2")]
    inertia: Option<f64>,
    /// Write scenario.toml (the recorded scenario on the identified plant), identified.json and
    /// the figure (identify.png/.svg) into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: also write DIR/emulator.toml, this emulator file on the identified rig.
    #[arg(long, value_name = "FILE", requires = "out")]
    emulator: Option<PathBuf>,
    /// Periods between a sample and the command acting on the rig: 0 when the command answering
    /// sample k acts over [t_k, t_{k+1}) (lockstep, and a bridge whose drive updates within the
    /// period); N when a command acts N periods late.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1000))]
    delay: u32,
    /// Levenberg-Marquardt patience: at most about this many iterations per stage.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    patience: u32,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Writes the figure of `id` under `dir`.
fn figure(id: &Identified, dir: &std::path::Path) -> Result<Vec<PathBuf>> {
    let r = &id.identification;
    let rec = &id.record.delayed(r.delay);
    let simulated = simulate(
        &r.rig,
        r.structure,
        &id.base.plant,
        rec,
        2 * r.half_width + 1,
    )
    .context("simulating the identified plant")?;
    let ts = rec.ts();
    let t: Vec<f64> = (0..rec.len())
        .map(|k| (id.first_k + k) as f64 * ts)
        .collect();
    let points = friction_points(rec, &r.rig, id.base.plant.params.k, r.half_width, r.v_min);
    let v_max = points.iter().fold(0.0f64, |m, p| m.max(p.0.abs()));
    let curve: Vec<(f64, f64)> = (-40..=40)
        .filter(|&i| i != 0)
        .map(|i| {
            let v = v_max * f64::from(i) / 40.0;
            (v, r.rig.static_friction(v))
        })
        .collect();
    write_identification_figure(
        &dir.join("identify"),
        &t,
        rec.angle(),
        &simulated,
        &points,
        &curve,
    )
}

/// Runs `sbw identify`.
pub fn run(a: Args) -> Result<ExitCode> {
    let req = Request {
        friction: a.model.into(),
        lag: a.lag,
        from_s: a.from,
        to_s: a.to,
        inertia: a.inertia,
        delay: a.delay as usize,
        patience: a.patience as usize,
    };
    let started = Instant::now();
    let last = Cell::new(started);
    let progress = |n: usize, rms: f64| {
        if last.get().elapsed() >= Duration::from_secs(2) {
            last.set(Instant::now());
            eprintln!("identify: {n} simulations, output error {rms:.3e} rad RMS");
        }
    };
    let id = identify(&a.recording, &req, &progress)?;
    let mut files = Vec::new();
    if let Some(dir) = &a.out {
        files = write_models(&id, dir, a.emulator.as_deref())?;
        files.extend(figure(&id, dir)?);
        let json_path = dir.join("identified.json");
        files.push(json_path.clone());
        let json = serde_json::to_string_pretty(&IdentifyJson::of(&id, &a.recording, &files))?;
        std::fs::write(&json_path, json + "\n")
            .with_context(|| format!("writing {}", json_path.display()))?;
    }
    eprintln!("identify: {:.1} s", started.elapsed().as_secs_f64());
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &IdentifyJson::of(&id, &a.recording, &files))?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", table(&id))?;
        for f in &files {
            writeln!(stdout, "wrote {}", f.display())?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
