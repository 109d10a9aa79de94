//! Tabulated references from CSV files, linearly interpolated, with nodal derivatives where
//! the file gives none.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// A CSV file: columns `time, delta_d[, delta_d_dot[, delta_d_ddot]]`.
///
/// Lines that are empty or start with `#` are skipped. An optional header line names the
/// columns (`time` or `t` or `time_s`, `delta_d`, `delta_d_dot`, `delta_d_ddot`, in any order;
/// other columns are ignored); without a header the columns are positional. Fields are
/// separated by commas.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvConfig {
    /// Path of the file (relative paths are relative to the working directory).
    pub path: PathBuf,
}

/// A tabulated reference (from CSV), linearly interpolated.
#[derive(Clone, Debug, PartialEq)]
pub struct TableReference {
    t: Vec<f64>,
    y: Vec<f64>,
    dy: Vec<f64>,
    ddy: Vec<f64>,
}

/// Nodal derivative of `y` on the grid `t` (at least two points): three-point second-order
/// formula inside, one-sided first differences at the ends.
fn nodal_derivative(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let mut d = vec![0.0; n];
    d[0] = (y[1] - y[0]) / (t[1] - t[0]);
    d[n - 1] = (y[n - 1] - y[n - 2]) / (t[n - 1] - t[n - 2]);
    for i in 1..n - 1 {
        let h0 = t[i] - t[i - 1];
        let h1 = t[i + 1] - t[i];
        d[i] = (h0 * h0 * y[i + 1] - h1 * h1 * y[i - 1] + (h1 * h1 - h0 * h0) * y[i])
            / (h0 * h1 * (h0 + h1));
    }
    d
}

impl TableReference {
    /// Builds from columns; derivatives computed when absent (see the module docs).
    /// `t` must be strictly increasing with at least two points and all values finite.
    pub fn from_columns(
        t: Vec<f64>,
        y: Vec<f64>,
        dy: Option<Vec<f64>>,
        ddy: Option<Vec<f64>>,
    ) -> Result<Self, ReferenceError> {
        let n = t.len();
        let row_err = |i: usize, message: String| ReferenceError::Csv {
            line: i + 1,
            message,
        };
        if n < 2 {
            return Err(row_err(n, format!("need at least two samples, found {n}")));
        }
        let len_ok = |v: &Option<Vec<f64>>| v.as_ref().is_none_or(|v| v.len() == n);
        if y.len() != n || !len_ok(&dy) || !len_ok(&ddy) {
            return Err(row_err(0, "columns have different lengths".into()));
        }
        for i in 1..n {
            if t[i] <= t[i - 1] {
                return Err(row_err(
                    i,
                    format!(
                        "time {} is not greater than the previous time {}",
                        t[i],
                        t[i - 1]
                    ),
                ));
            }
        }
        let dy = dy.unwrap_or_else(|| nodal_derivative(&t, &y));
        let ddy = ddy.unwrap_or_else(|| nodal_derivative(&t, &dy));
        Ok(Self { t, y, dy, ddy })
    }

    /// Parses CSV text (see [`CsvConfig`] for the format). Errors give the 1-based line.
    pub fn parse_csv(text: &str) -> Result<Self, ReferenceError> {
        // Column indices of time, δ_d, δ̇_d, δ̈_d.
        let mut cols: Option<(usize, usize, Option<usize>, Option<usize>)> = None;
        let (mut t, mut y, mut dy, mut ddy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut lines_of_rows = Vec::new();
        for (idx, raw) in text.lines().enumerate() {
            let line = idx + 1;
            let s = raw.trim();
            if s.is_empty() || s.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = s.split(',').map(str::trim).collect();
            let csv_err = |message: String| ReferenceError::Csv { line, message };
            let Some(layout) = cols else {
                if fields.iter().any(|f| f.parse::<f64>().is_err()) {
                    // A header.
                    let find = |names: &[&str]| {
                        fields
                            .iter()
                            .position(|f| names.contains(&f.to_ascii_lowercase().as_str()))
                    };
                    let tc = find(&["time", "t", "time_s"])
                        .ok_or_else(|| csv_err(format!("header `{s}` has no `time` column")))?;
                    let yc = find(&["delta_d"])
                        .ok_or_else(|| csv_err(format!("header `{s}` has no `delta_d` column")))?;
                    let dc = find(&["delta_d_dot"]);
                    let ddc = find(&["delta_d_ddot"]);
                    if ddc.is_some() && dc.is_none() {
                        return Err(csv_err(
                            "a `delta_d_ddot` column needs a `delta_d_dot` column".into(),
                        ));
                    }
                    cols = Some((tc, yc, dc, ddc));
                    continue;
                }
                let layout = match fields.len() {
                    2 => (0, 1, None, None),
                    3 => (0, 1, Some(2), None),
                    4 => (0, 1, Some(2), Some(3)),
                    k => {
                        return Err(csv_err(format!(
                            "expected 2 to 4 columns (time, delta_d[, delta_d_dot[, delta_d_ddot]]), found {k}"
                        )));
                    }
                };
                cols = Some(layout);
                // Fall through to parse this first data line with the layout.
                Self::push_row(&fields, layout, line, &mut t, &mut y, &mut dy, &mut ddy)?;
                lines_of_rows.push(line);
                continue;
            };
            Self::push_row(&fields, layout, line, &mut t, &mut y, &mut dy, &mut ddy)?;
            lines_of_rows.push(line);
        }
        let Some((_, _, dc, ddc)) = cols else {
            return Err(ReferenceError::Csv {
                line: text.lines().count().max(1),
                message: "no data rows".into(),
            });
        };
        if t.len() < 2 {
            return Err(ReferenceError::Csv {
                line: lines_of_rows.last().copied().unwrap_or(1),
                message: format!("need at least two data rows, found {}", t.len()),
            });
        }
        for i in 1..t.len() {
            if t[i] <= t[i - 1] {
                return Err(ReferenceError::Csv {
                    line: lines_of_rows[i],
                    message: format!(
                        "time {} is not greater than the previous time {}",
                        t[i],
                        t[i - 1]
                    ),
                });
            }
        }
        Self::from_columns(t, y, dc.map(|_| dy), ddc.map(|_| ddy))
    }

    #[allow(clippy::too_many_arguments)]
    fn push_row(
        fields: &[&str],
        (tc, yc, dc, ddc): (usize, usize, Option<usize>, Option<usize>),
        line: usize,
        t: &mut Vec<f64>,
        y: &mut Vec<f64>,
        dy: &mut Vec<f64>,
        ddy: &mut Vec<f64>,
    ) -> Result<(), ReferenceError> {
        let get = |col: usize, name: &str| -> Result<f64, ReferenceError> {
            let text = fields.get(col).ok_or_else(|| ReferenceError::Csv {
                line,
                message: format!(
                    "missing column {} (`{name}`): the row has {} fields",
                    col + 1,
                    fields.len()
                ),
            })?;
            let v: f64 = text.parse().map_err(|_| ReferenceError::Csv {
                line,
                message: format!("column {} (`{name}`): `{text}` is not a number", col + 1),
            })?;
            if !v.is_finite() {
                return Err(ReferenceError::Csv {
                    line,
                    message: format!("column {} (`{name}`): `{text}` is not finite", col + 1),
                });
            }
            Ok(v)
        };
        t.push(get(tc, "time")?);
        y.push(get(yc, "delta_d")?);
        if let Some(c) = dc {
            dy.push(get(c, "delta_d_dot")?);
        }
        if let Some(c) = ddc {
            ddy.push(get(c, "delta_d_ddot")?);
        }
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false (at least two samples).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// δ_d, δ̇_d, δ̈_d at `t`: linear interpolation; before the first and after the last
    /// sample the end value is held with zero derivatives.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let n = self.t.len();
        if t <= self.t[0] {
            let i = 0;
            return Reference {
                delta_d: self.y[i],
                delta_d_dot: if t == self.t[0] { self.dy[i] } else { 0.0 },
                delta_d_ddot: if t == self.t[0] { self.ddy[i] } else { 0.0 },
            };
        }
        if t >= self.t[n - 1] {
            let i = n - 1;
            return Reference {
                delta_d: self.y[i],
                delta_d_dot: if t == self.t[i] { self.dy[i] } else { 0.0 },
                delta_d_ddot: if t == self.t[i] { self.ddy[i] } else { 0.0 },
            };
        }
        // First index with t_i > t, minus one: t_{i} <= t < t_{i+1}.
        let i = self.t.partition_point(|&x| x <= t) - 1;
        let w = (t - self.t[i]) / (self.t[i + 1] - self.t[i]);
        let lerp = |v: &[f64]| v[i] + w * (v[i + 1] - v[i]);
        Reference {
            delta_d: lerp(&self.y),
            delta_d_dot: lerp(&self.dy),
            delta_d_ddot: lerp(&self.ddy),
        }
    }
}
