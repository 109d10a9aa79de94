//! `report.md` of `sbw reproduce --out DIR`: the tables, the notes on what does not reproduce,
//! the figures and the runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};

use super::analysis::{Reproduction, TOLERANCE};
use super::experiments::{EXPERIMENTS, find};
use super::text::{claims_text, other_tables, table4, window_tables};

const NOTES: &str = "
## What does not reproduce, and why

- **Tables 5 and 6 (HIL)** come from a dSPACE rig with a servo motor, a reducer and a linear
  sensor whose dynamics the paper does not give. Our `hil-*` scenarios are a stand-in: the
  Section 5 plant with one LuGre friction level, sensor noise (2 mrad), the Section 6 Kalman
  filter and controller parameters, at 1 kHz. The comparison AIT2FLSC vs AT1FLSC is
  meaningful; the absolute numbers are not expected to match. Table 5 is also internally
  inconsistent (SD 3.68e-2 > RMSE 1.11e-2 is impossible for one error signal), and the text
  gives 0.2532 rad for an overshoot that Table 6 prints as 0.1952.
- **Ideal steps** make the Nussbaum gain of the Section 6 controller run away on the stand-in
  plant (|e| = 0.3 rad is 3 ε at the switch); the `hil-step` reference therefore moves by a 2 s
  minimum-jerk blend. Settling times count from the switch and include that blend.
- **Table 4 / NASTSM**: the paper prints the friction cases but no metrics, and Eq. 59 is
  incomplete (no δ̈_d, no λė, no self-aligning torque, no h(0)). We run the literal reading,
  with the friction compensation identified on [0, 100] s (Coulomb 10 N·m) and not updated
  afterwards: the paper's argument is that NASTSM depends on an accurate friction torque. Fed
  the true friction torque (`controller.nastsm.friction = { kind = \"input\" }`, an oracle no
  real controller has), NASTSM is better than AIT2FLSC after 100 s.
- **The IT2 advantage** over AT1FLSC is to a large part a gain effect (see the caveat in
  paper-notes.md): `sbw sweep --preset fairness` separates it from the footprint of uncertainty.
";

/// Writes `report.md` with the plots into `dir`; returns its path.
pub fn write_report(rep: &Reproduction, dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::figures::warn_if_no_font();
    let mut md = String::new();
    let (w, n) = rep.tables_2_3_within;
    let _ = writeln!(
        md,
        "# sbw reproduce: the paper's experiments against its tables\n"
    );
    let _ = writeln!(
        md,
        "**{w} of {n}** entries of Tables 2-3 are within ±{} % of the paper. {} runs, {:.1} s of wall time in total.\n",
        TOLERANCE * 100.0,
        rep.results.len(),
        rep.wall_s
    );
    md.push_str(&claims_text(rep, true));
    md.push_str(&window_tables(rep, true));
    md.push_str(&table4(rep, true));
    md.push_str(&other_tables(rep, true));
    md.push_str(NOTES);
    let _ = writeln!(
        md,
        "\n## Figures (like the paper's Figs. 7-10, 12 and 14)\n"
    );
    for e in EXPERIMENTS {
        let runs: Vec<(&str, &sbw_sim::Trace)> = e
            .controllers
            .iter()
            .filter_map(|&c| find(&rep.results, e.id, c))
            .filter_map(|r| r.trace.as_ref().map(|t| (r.controller.paper_name(), t)))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let stem = dir.join(format!("fig-{}", e.id));
        crate::plot::write_figure(&stem, &crate::plot::paper_panels(&runs), 2)
            .map_err(|e| anyhow!("plotting: {e}"))?;
        let _ = writeln!(
            md,
            "### {} ({})\n\n![{}](fig-{}.png)\n",
            e.id, e.paper, e.id, e.id
        );
        for (id, r) in rep.results.iter().filter(|(id, _)| *id == e.id) {
            sbw_sim::output::write_trace_csv(r, dir, &format!("{id}-{}", r.controller))?;
        }
    }
    let _ = writeln!(
        md,
        "\n## Runs\n\n| experiment | controller | steps | wall (s) | status |\n|---|---|---:|---:|---|"
    );
    for (id, r) in &rep.results {
        let status = r.diverged.as_ref().map_or_else(
            || "ok".to_owned(),
            |d| format!("diverged at {:.3} s: {}", d.t, d.reason),
        );
        let _ = writeln!(
            md,
            "| {id} | {} | {} | {:.2} | {status} |",
            r.controller.paper_name(),
            r.steps,
            r.wall_s
        );
    }
    let path = dir.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}
