//! `sbw sim`: one scenario in-process, its per-window metrics.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_sim::output::{SimJson, metrics_table};
use sbw_sim::{ControllerKind, RunOptions, Scenario};
use sbw_studies::figures::write_run_outputs;
use sbw_studies::progress::Progress;

/// `sbw sim` arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw sim deploy/scenarios/paper-env1.toml\n  sbw sim deploy/scenarios/nastsm-case2.toml --controller nastsm --json\n  sbw sim deploy/scenarios/hil-step.toml --out out/hil-step"
)]
pub struct Args {
    /// Scenario file (TOML; see deploy/scenarios/).
    scenario: PathBuf,
    /// Controller to run instead of the scenario's `controller.default`.
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// Write the time series (CSV) and the Figs. 7-10 style plots (PNG, SVG) into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print exactly one JSON object on stdout (and nothing else there).
    #[arg(long)]
    json: bool,
}

/// Runs `sbw sim`.
pub fn run(a: Args) -> Result<ExitCode> {
    let scenario = Scenario::load(&a.scenario)?;
    let kind = scenario.controller_kind(a.controller);
    tracing::info!(scenario = %scenario.name, controller = %kind, steps = scenario.steps(), "sim");
    let progress = Progress::new(
        scenario.steps(),
        &format!("{} {}", scenario.name, kind),
        !a.json,
    );
    let options = RunOptions {
        trace: a.out.is_some(),
    };
    let result =
        sbw_sim::run(&scenario, kind, options, &mut progress.run_callback()).map_err(|e| {
            anyhow::anyhow!(
                "{}: field `{}`: {}",
                a.scenario.display(),
                e.field,
                e.message()
            )
        })?;
    progress.finish();
    if let Some(dir) = &a.out {
        write_run_outputs(&result, dir, &format!("{}-{}", scenario.name, kind))?;
    }
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &SimJson::of(&result))?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", metrics_table(&result))?;
        let what = "true angle, in-process";
        if result.diverged.is_none()
            && let Some(t) = sbw_studies::paper::paper_comparison(&result, what)
        {
            write!(stdout, "{t}")?;
        }
    }
    if let Some(d) = &result.diverged {
        tracing::error!(t = d.t, "run diverged: {}", d.reason);
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
