//! PNG and SVG figures like the paper's Figs. 7-10: (a) tracking, (b) tracking error,
//! (c) estimated against actual angle, (d) control torque; and line charts of a metric
//! against a varied parameter for sweeps.
//!
//! PNG text needs a TrueType font at run time (plotters' `ab_glyph` backend has none built
//! in): the first of [`FONT_PATHS`] that exists is registered. Without one the PNG is still
//! written, without any text, and [`fonts_available`] says so (the caller warns).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use sbw_sim::Trace;

/// Where a TTF font is looked for (first hit wins); `SBW_FONT` overrides.
pub const FONT_PATHS: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

static FONT: OnceLock<Option<PathBuf>> = OnceLock::new();

/// Registers a font for text in figures (once); returns the file used, or `None`.
pub fn fonts_available() -> Option<&'static Path> {
    FONT.get_or_init(|| {
        let env = std::env::var_os("SBW_FONT").map(PathBuf::from);
        let candidates = env.into_iter().chain(FONT_PATHS.iter().map(PathBuf::from));
        for path in candidates {
            let Ok(bytes) = std::fs::read(&path) else {
                continue;
            };
            // plotters keeps fonts for the life of the process: leak the bytes once.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Some(path);
            }
        }
        None
    })
    .as_deref()
}

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Dashed drawing (references).
    pub dashed: bool,
}

/// One panel: title, axis labels, lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title (e.g. "(a) Tracking").
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Mark points (sweeps) instead of only joining them.
    pub markers: bool,
}

/// Reduces `xs, ys` to at most about `2 * buckets` points, keeping each bucket's minimum and
/// maximum in time order, so oscillations keep their envelope.
pub fn decimate(xs: &[f64], ys: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = xs.len().min(ys.len());
    if n <= 2 * buckets.max(1) {
        return xs.iter().zip(ys).map(|(&x, &y)| (x, y)).collect();
    }
    let per = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for start in (0..n).step_by(per) {
        let end = (start + per).min(n);
        let (mut lo, mut hi) = (start, start);
        for i in start..end {
            if ys[i] < ys[lo] {
                lo = i;
            }
            if ys[i] > ys[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((xs[a], ys[a]));
        if b != a {
            out.push((xs[b], ys[b]));
        }
    }
    out
}

const COLORS: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 140, 70),
    RGBColor(140, 60, 170),
    RGBColor(230, 140, 0),
    RGBColor(80, 80, 80),
];

fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &(px, py) in &s.points {
            if px.is_finite() && py.is_finite() {
                x = (x.0.min(px), x.1.max(px));
                y = (y.0.min(py), y.1.max(py));
            }
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
        y = (0.0, 1.0);
    }
    if x.1 <= x.0 {
        x.1 = x.0 + 1.0;
    }
    let pad = ((y.1 - y.0) * 0.05).max(1e-12 * y.0.abs().max(1.0));
    let pad = if y.1 > y.0 {
        pad
    } else {
        y.0.abs().max(1e-9) * 0.1
    };
    ((x.0, x.1), (y.0 - pad, y.1 + pad))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    text: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds(panel);
    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if text {
        builder
            .caption(&panel.title, ("sans-serif", 20))
            .x_label_area_size(36)
            .y_label_area_size(72);
    } else {
        builder.x_label_area_size(8).y_label_area_size(8);
    }
    let mut chart = builder
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(RGBColor(235, 235, 235));
    if text {
        mesh.x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .y_label_formatter(&|v| format_tick(*v))
            .label_style(("sans-serif", 14));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| e.to_string())?;
    for (i, s) in panel.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let style = ShapeStyle::from(color).stroke_width(if s.dashed { 1 } else { 2 });
        let finite = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let anno = if s.dashed {
            let pts: Vec<(f64, f64)> = finite.collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                .map_err(|e| e.to_string())?
        } else {
            chart
                .draw_series(LineSeries::new(finite, style))
                .map_err(|e| e.to_string())?
        };
        if text {
            anno.label(&s.label).legend(move |(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    ShapeStyle::from(color).stroke_width(2),
                )
            });
        }
        if panel.markers {
            chart
                .draw_series(
                    s.points
                        .iter()
                        .filter(|p| p.0.is_finite() && p.1.is_finite())
                        .map(|&p| Circle::new(p, 4, color.filled())),
                )
                .map_err(|e| e.to_string())?;
        }
    }
    if text && panel.series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    // Ticks computed as sums land on ±1e-17 instead of 0.
    if a < 1e-12 {
        "0".to_owned()
    } else if !(1e-2..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

/// Draws `panels` in a grid of `cols` columns into `stem.png` and `stem.svg`; returns the paths.
pub fn write_figure(stem: &Path, panels: &[Panel], cols: usize) -> Result<Vec<PathBuf>, String> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (640 * cols as u32, 420 * rows as u32);
    let text = fonts_available().is_some();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel, text)?;
        }
        root.present()
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    {
        // SVG text is rendered by the viewer: it needs no font file here.
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel, true)?;
        }
        root.present()
            .map_err(|e| format!("{}: {e}", svg.display()))?;
    }
    Ok(vec![png, svg])
}

/// The four panels of Figs. 7-10 for one or more runs (`(label, trace)`).
pub fn paper_panels(runs: &[(&str, &Trace)]) -> Vec<Panel> {
    const BUCKETS: usize = 2000;
    let col = |t: &Trace, name: &str| t.column(name).unwrap_or_default();
    let mut tracking = Vec::new();
    let mut error = Vec::new();
    let mut estimate = Vec::new();
    let mut torque = Vec::new();
    for (i, (label, trace)) in runs.iter().enumerate() {
        let t = col(trace, "t");
        if i == 0 {
            tracking.push(Series {
                label: "δ_d (reference)".into(),
                points: decimate(&t, &col(trace, "delta_d"), BUCKETS),
                dashed: true,
            });
        }
        tracking.push(Series {
            label: format!("δ_f {label}"),
            points: decimate(&t, &col(trace, "delta"), BUCKETS),
            dashed: false,
        });
        error.push(Series {
            label: (*label).to_owned(),
            points: decimate(&t, &col(trace, "e"), BUCKETS),
            dashed: false,
        });
        if i == runs.len() - 1 {
            estimate.push(Series {
                label: format!("δ_f actual ({label})"),
                points: decimate(&t, &col(trace, "delta"), BUCKETS),
                dashed: false,
            });
            estimate.push(Series {
                label: format!("δ̂_f = δ_d + ê1 ({label})"),
                points: decimate(&t, &col(trace, "delta_hat"), BUCKETS),
                dashed: true,
            });
        }
        torque.push(Series {
            label: (*label).to_owned(),
            points: decimate(&t, &col(trace, "tau_sm"), BUCKETS),
            dashed: false,
        });
    }
    let panel = |title: &str, y: &str, series| Panel {
        title: title.into(),
        x_label: "Time (s)".into(),
        y_label: y.into(),
        series,
        markers: false,
    };
    vec![
        panel("(a) Tracking", "angle (rad)", tracking),
        panel("(b) Tracking error e = δ_f − δ_d", "error (rad)", error),
        panel("(c) Angle estimation", "angle (rad)", estimate),
        panel("(d) Control torque τ_sm", "torque (N·m)", torque),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_order() {
        let xs: Vec<f64> = (0..10_000).map(f64::from).collect();
        let ys: Vec<f64> = xs.iter().map(|x| (x * 0.01).sin()).collect();
        let d = decimate(&xs, &ys, 100);
        assert!(d.len() <= 202);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        let max = d.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p.1));
        let min = d.iter().fold(f64::INFINITY, |m, p| m.min(p.1));
        let tmax = ys.iter().fold(f64::NEG_INFINITY, |m, &y| m.max(y));
        let tmin = ys.iter().fold(f64::INFINITY, |m, &y| m.min(y));
        assert_eq!((max, min), (tmax, tmin));
        assert_eq!(decimate(&xs[..10], &ys[..10], 100).len(), 10);
    }

    #[test]
    fn figure_files_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let panel = Panel {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                label: "a".into(),
                points: vec![(0.0, 1.0), (1.0, 2.0), (2.0, f64::NAN)],
                dashed: false,
            }],
            markers: true,
        };
        let files = write_figure(&dir.path().join("fig"), &[panel.clone(), panel], 2).unwrap();
        for f in files {
            assert!(
                std::fs::metadata(&f).unwrap().len() > 100,
                "{}",
                f.display()
            );
        }
    }
}
