//! The path reference: straight lines through given points, i.e. moves at constant velocity
//! (the sweeps and reversals of an identification run).

use sbw_config::{FieldError, finite};
use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// Most points of a path.
pub const MAX_PATH_POINTS: usize = 100_000;

/// Straight lines through `[time_s, value]` points (times strictly increasing): δ̇_d is the
/// slope of the segment in force (right-continuous at a corner), δ̈_d = 0. The first value holds
/// before the first point and the last after the last.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathConfig {
    /// `[time_s, value]` pairs.
    pub points: Vec<(f64, f64)>,
}

/// A path (see [`PathConfig`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl Path {
    /// Validates and builds: 2 to [`MAX_PATH_POINTS`] finite points, times strictly increasing.
    pub fn new(config: &PathConfig) -> Result<Self, ReferenceError> {
        let n = config.points.len();
        if !(2..=MAX_PATH_POINTS).contains(&n) {
            return Err(FieldError::new(
                "points",
                n,
                format!("a path needs 2 to {MAX_PATH_POINTS} points"),
            )
            .into());
        }
        for (i, &(t, y)) in config.points.iter().enumerate() {
            finite(&format!("points[{i}][0]"), t)?;
            finite(&format!("points[{i}][1]"), y)?;
            if i > 0 && t <= config.points[i - 1].0 {
                return Err(FieldError::new(
                    format!("points[{i}][0]"),
                    t,
                    "must be later than the previous point",
                )
                .into());
            }
        }
        Ok(Self {
            t: config.points.iter().map(|p| p.0).collect(),
            y: config.points.iter().map(|p| p.1).collect(),
        })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`. Pure, allocation-free, O(log n).
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let n = self.t.len();
        // Index of the segment [t_i, t_{i+1}) holding t.
        let i = self.t.partition_point(|&ti| ti <= t);
        if i == 0 || i >= n {
            let y = if i == 0 { self.y[0] } else { self.y[n - 1] };
            return Reference {
                delta_d: y,
                delta_d_dot: 0.0,
                delta_d_ddot: 0.0,
            };
        }
        let (t0, t1, y0, y1) = (self.t[i - 1], self.t[i], self.y[i - 1], self.y[i]);
        let slope = (y1 - y0) / (t1 - t0);
        Reference {
            delta_d: y0 + slope * (t - t0),
            delta_d_dot: slope,
            delta_d_ddot: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[(f64, f64)]) -> Result<Path, ReferenceError> {
        Path::new(&PathConfig {
            points: points.to_vec(),
        })
    }

    #[test]
    fn moves_at_the_slope_of_each_segment_and_holds_at_the_ends() {
        let p = path(&[(1.0, 0.0), (3.0, 0.2), (4.0, -0.1)]).unwrap();
        let r = p.sample(0.5);
        assert_eq!((r.delta_d, r.delta_d_dot), (0.0, 0.0));
        let r = p.sample(2.0);
        assert!((r.delta_d - 0.1).abs() < 1e-15 && (r.delta_d_dot - 0.1).abs() < 1e-15);
        let r = p.sample(3.0);
        assert!((r.delta_d - 0.2).abs() < 1e-15 && (r.delta_d_dot + 0.3).abs() < 1e-12);
        let r = p.sample(9.0);
        assert_eq!((r.delta_d, r.delta_d_dot), (-0.1, 0.0));
    }

    #[test]
    fn refuses_too_few_points_and_times_that_do_not_increase() {
        assert!(
            path(&[(0.0, 0.0)])
                .unwrap_err()
                .to_string()
                .contains("2 to")
        );
        let e = path(&[(0.0, 0.0), (1.0, 0.1), (1.0, 0.2)]).unwrap_err();
        assert!(e.to_string().contains("points[2][0]"), "{e}");
        let e = path(&[(0.0, 0.0), (1.0, f64::NAN)]).unwrap_err();
        assert!(e.to_string().contains("points[1][1]"), "{e}");
    }
}
