//! The files of one run: its time series (CSV) and the Figs. 7-10 style figure (PNG, SVG).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use sbw_sim::RunResult;
use sbw_sim::output::write_trace_csv;

/// CSV + figure of one run into `dir`.
pub fn write_run_outputs(result: &RunResult, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    if let Some(csv) = write_trace_csv(result, dir, stem)
        .with_context(|| format!("writing the CSV into {}", dir.display()))?
    {
        files.push(csv);
    }
    if let Some(trace) = &result.trace {
        warn_if_no_font();
        let panels = crate::plot::paper_panels(&[(result.controller.paper_name(), trace)]);
        let figs = crate::plot::write_figure(&dir.join(stem), &panels, 2)
            .map_err(|e| anyhow::anyhow!("plotting {stem}: {e}"))?;
        files.extend(figs);
    }
    for f in &files {
        tracing::info!(file = %f.display(), "wrote");
    }
    Ok(files)
}

/// Warns once that PNG figures will have no text.
pub fn warn_if_no_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if crate::plot::fonts_available().is_none() {
            tracing::warn!(
                "no TrueType font found (looked at SBW_FONT and {:?}): PNG figures are written without labels; the SVG figures have them",
                crate::plot::FONT_PATHS
            );
        }
    });
}

/// `points` sorted by x and averaged over `bins` groups of equal count.
fn binned(points: &[(f64, f64)], bins: usize) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let per = p.len().div_ceil(bins.max(1)).max(1);
    p.chunks(per)
        .map(|c| {
            let n = c.len() as f64;
            (
                c.iter().map(|q| q.0).sum::<f64>() / n,
                c.iter().map(|q| q.1).sum::<f64>() / n,
            )
        })
        .collect()
}

/// The identification figure: (a) the measured angle against the identified model's free run
/// under the recorded commands, (b) the friction the record shows at its moving samples (binned by
/// rate) against the identified static curve. Writes `stem.png` and `stem.svg`.
pub fn write_identification_figure(
    stem: &Path,
    t: &[f64],
    measured: &[f64],
    simulated: &[f64],
    points: &[(f64, f64)],
    curve: &[(f64, f64)],
) -> Result<Vec<PathBuf>> {
    use crate::plot::{Panel, Series, decimate};
    warn_if_no_font();
    let tracking = Panel {
        title: "(a) Measured and simulated angle".into(),
        x_label: "t (s)".into(),
        y_label: "δ_f (rad)".into(),
        series: vec![
            Series {
                label: "measured".into(),
                points: decimate(t, measured, 2000),
                dashed: false,
            },
            Series {
                label: "identified model".into(),
                points: decimate(t, simulated, 2000),
                dashed: true,
            },
        ],
        markers: false,
    };
    let friction = Panel {
        title: "(b) Friction: measured points and identified curve".into(),
        x_label: "δ̇_f (rad/s)".into(),
        y_label: "τ_fric + B δ̇ (N·m)".into(),
        series: vec![
            Series {
                label: "k ū − J_e δ̈ − η tanh δ (binned means)".into(),
                points: binned(points, 80),
                dashed: false,
            },
            Series {
                label: "identified".into(),
                points: curve.to_vec(),
                dashed: true,
            },
        ],
        markers: true,
    };
    crate::plot::write_figure(stem, &[tracking, friction], 2)
        .map_err(|e| anyhow::anyhow!("plotting {}: {e}", stem.display()))
}
