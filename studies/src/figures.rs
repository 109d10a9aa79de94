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
