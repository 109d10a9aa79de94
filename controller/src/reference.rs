//! Reference trajectories: δ_d(t) with δ̇_d(t) and δ̈_d(t), analytic wherever possible.
//!
//! One serde-tagged enum, [`ReferenceConfig`], describes a reference in TOML
//! (`kind = "sine" | "steps" | "ramp" | "chirp" | "path" | "csv" | "preset"`); a
//! [`ReferenceGenerator`] built from it answers [`ReferenceGenerator::sample`] at any time
//! without allocating (every table is built at construction).
//!
//! Choices where the paper says nothing (documented here and in the crate README):
//! - Before its start and after its end, every reference holds its value with zero derivatives
//!   (except the sine, defined for all t, and the chirp, which keeps its end frequency).
//! - A step is right-continuous: at the switching instant the new value holds. The Dirac
//!   derivatives of an ideal step are not represented (δ̇_d = δ̈_d = 0).
//! - A transition that is interrupted by the next step starts the next one from the current
//!   position (so with `smoothstep` or `rate_limit` the velocity may jump there).
//! - The Fig. 13 / Table 6 preset follows **Table 6**: 0 → −0.3 rad at 53 s, → 0 at 124 s,
//!   → 0.3 at 233 s, → 0 at 304 s (the text of Fig. 13 says "between 0.3 and −0.3").
//! - CSV without derivative columns: derivatives at the nodes by the second-order three-point
//!   formula on the (possibly non-uniform) grid, one-sided differences at both ends; δ̈_d is the
//!   same operator applied to δ̇_d. Between nodes every column is interpolated linearly.

use serde::{Deserialize, Serialize};

use crate::Reference;

mod chirp;
mod error;
mod path;
mod ramp;
mod sine;
mod steps;
mod table;
mod trig;

pub use chirp::{Chirp, ChirpConfig};
pub use error::ReferenceError;
pub use path::{MAX_PATH_POINTS, Path, PathConfig};
pub use ramp::{Ramp, RampConfig};
pub use sine::{Sine, SineConfig};
pub use steps::{StepSchedule, StepsConfig, Transition};
pub use table::{CsvConfig, TableReference};

/// A reference in TOML, tagged by `kind`.
///
/// ```toml
/// kind = "sine"          # amplitude = 0.3, omega = 0.4, phase = 0, offset = 0 by default
///
/// kind = "steps"
/// initial = 0.0
/// steps = [[53.0, -0.3], [124.0, 0.0]]      # [time_s, value]
/// transition = { kind = "smoothstep", duration_s = 0.5 }
///
/// kind = "preset"
/// name = "table6_steps"
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceConfig {
    /// offset + amplitude · sin(ω t + phase).
    Sine(SineConfig),
    /// A schedule of set-points.
    Steps(StepsConfig),
    /// A ramp.
    Ramp(RampConfig),
    /// A linear frequency sweep.
    Chirp(ChirpConfig),
    /// Straight lines through points: constant-velocity moves.
    Path(PathConfig),
    /// Samples from a CSV file.
    Csv(CsvConfig),
    /// A named reference of the paper.
    Preset {
        /// Which one.
        name: ReferencePreset,
    },
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self::Sine(SineConfig::default())
    }
}

/// The paper's references.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferencePreset {
    /// δ_d = 0.3 sin(0.4 t) (Sections 5 and 6).
    Section5Sine,
    /// Fig. 13 as Table 6 reads: 0 → −0.3 (53 s) → 0 (124 s) → 0.3 (233 s) → 0 (304 s).
    Table6Steps,
}

impl ReferencePreset {
    /// The configuration the preset stands for.
    pub fn config(self) -> ReferenceConfig {
        match self {
            Self::Section5Sine => ReferenceConfig::Sine(SineConfig::default()),
            Self::Table6Steps => ReferenceConfig::Steps(StepsConfig::table6()),
        }
    }
}

/// A reference ready to be sampled. Build it with [`ReferenceGenerator::new`].
#[derive(Clone, Debug, PartialEq)]
pub enum ReferenceGenerator {
    /// Sine.
    Sine(Sine),
    /// Step schedule.
    Steps(StepSchedule),
    /// Ramp.
    Ramp(Ramp),
    /// Chirp.
    Chirp(Chirp),
    /// Path.
    Path(Path),
    /// Tabulated (CSV).
    Table(TableReference),
}

impl Default for ReferenceGenerator {
    fn default() -> Self {
        Self::Sine(Sine::default())
    }
}

impl ReferenceGenerator {
    /// Validates the configuration and builds the generator (reads the file of a CSV
    /// reference; everything else is pure).
    pub fn new(config: &ReferenceConfig) -> Result<Self, ReferenceError> {
        Ok(match config {
            ReferenceConfig::Sine(c) => Self::Sine(Sine::new(*c)?),
            ReferenceConfig::Steps(c) => Self::Steps(StepSchedule::new(c)?),
            ReferenceConfig::Ramp(c) => Self::Ramp(Ramp::new(*c)?),
            ReferenceConfig::Chirp(c) => Self::Chirp(Chirp::new(*c)?),
            ReferenceConfig::Path(c) => Self::Path(Path::new(c)?),
            ReferenceConfig::Csv(c) => {
                let text =
                    std::fs::read_to_string(&c.path).map_err(|source| ReferenceError::Io {
                        path: c.path.clone(),
                        source,
                    })?;
                Self::Table(TableReference::parse_csv(&text)?)
            }
            ReferenceConfig::Preset { name } => Self::new(&name.config())?,
        })
    }

    /// δ_d, δ̇_d, δ̈_d at time `t` (s). Pure and allocation-free.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        match self {
            Self::Sine(r) => r.sample(t),
            Self::Steps(r) => r.sample(t),
            Self::Ramp(r) => r.sample(t),
            Self::Chirp(r) => r.sample(t),
            Self::Path(r) => r.sample(t),
            Self::Table(r) => r.sample(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn build(cfg: &ReferenceConfig) -> ReferenceGenerator {
        ReferenceGenerator::new(cfg).unwrap()
    }

    /// Central differences of δ_d and δ̇_d at t.
    fn finite_diff(g: &ReferenceGenerator, t: f64, h: f64) -> (f64, f64) {
        let (a, b) = (g.sample(t - h), g.sample(t + h));
        (
            (b.delta_d - a.delta_d) / (2.0 * h),
            (b.delta_d_dot - a.delta_d_dot) / (2.0 * h),
        )
    }

    #[test]
    fn default_is_paper_sine() {
        let g = build(&ReferenceConfig::default());
        let r = g.sample(1.0);
        assert!((r.delta_d - 0.3 * 0.4f64.sin()).abs() < 1e-15);
        assert!((r.delta_d_dot - 0.12 * 0.4f64.cos()).abs() < 1e-15);
        assert!((r.delta_d_ddot + 0.048 * 0.4f64.sin()).abs() < 1e-15);
        assert_eq!(
            build(&ReferenceConfig::Preset {
                name: ReferencePreset::Section5Sine
            }),
            g
        );
    }

    #[test]
    fn table6_preset_values() {
        let g = build(&ReferenceConfig::Preset {
            name: ReferencePreset::Table6Steps,
        });
        let at = |t| g.sample(t).delta_d;
        assert_eq!(at(0.0), 0.0);
        assert_eq!(at(52.999), 0.0);
        assert_eq!(at(53.0), -0.3);
        assert_eq!(at(100.0), -0.3);
        assert_eq!(at(124.0), 0.0);
        assert_eq!(at(233.5), 0.3);
        assert_eq!(at(304.0), 0.0);
        assert_eq!(at(1000.0), 0.0);
        assert_eq!(g.sample(60.0).delta_d_dot, 0.0);
        let ReferenceGenerator::Steps(s) = &g else {
            panic!()
        };
        let sw: Vec<_> = s.switches().collect();
        assert_eq!(
            sw,
            vec![
                (53.0, 0.0, -0.3),
                (124.0, -0.3, 0.0),
                (233.0, 0.0, 0.3),
                (304.0, 0.3, 0.0)
            ]
        );
    }

    #[test]
    fn toml_variants() {
        let parse = |s: &str| toml::from_str::<ReferenceConfig>(s);
        assert_eq!(
            parse("kind = \"sine\"").unwrap(),
            ReferenceConfig::default()
        );
        let c = parse("kind = \"sine\"\namplitude = 0.1\nomega = 2.0").unwrap();
        assert_eq!(
            c,
            ReferenceConfig::Sine(SineConfig {
                amplitude: 0.1,
                omega: 2.0,
                ..SineConfig::default()
            })
        );
        let c = parse(
            "kind = \"steps\"\ninitial = 0.1\nsteps = [[1.0, 0.2], [2.5, -0.2]]\ntransition = { kind = \"rate_limit\", rate = 0.5 }",
        )
        .unwrap();
        let ReferenceConfig::Steps(s) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(s.steps, vec![(1.0, 0.2), (2.5, -0.2)]);
        assert_eq!(s.transition, Transition::RateLimit { rate: 0.5 });
        // TOML integers are accepted where floats are expected.
        let c = parse("kind = \"steps\"\nsteps = [[53, -0.3], [124, 0]]").unwrap();
        let ReferenceConfig::Steps(s) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(s.steps, vec![(53.0, -0.3), (124.0, 0.0)]);
        let c = parse("kind = \"preset\"\nname = \"table6_steps\"").unwrap();
        assert_eq!(
            c,
            ReferenceConfig::Preset {
                name: ReferencePreset::Table6Steps
            }
        );
        assert!(matches!(
            parse("kind = \"ramp\"\nslope = 1.0\nend_s = 3.0").unwrap(),
            ReferenceConfig::Ramp(_)
        ));
        assert!(matches!(
            parse("kind = \"chirp\"\nomega_end = 5.0").unwrap(),
            ReferenceConfig::Chirp(_)
        ));
        assert!(matches!(
            parse("kind = \"csv\"\npath = \"a.csv\"").unwrap(),
            ReferenceConfig::Csv(_)
        ));
        assert!(parse("kind = \"sine\"\namplitud = 0.1").is_err());
        assert!(parse("kind = \"triangle\"").is_err());
        // Round trip through TOML.
        let text = toml::to_string(&ReferenceConfig::Steps(StepsConfig::table6())).unwrap();
        assert_eq!(
            parse(&text).unwrap(),
            ReferenceConfig::Steps(StepsConfig::table6())
        );
    }

    #[test]
    fn invalid_configs_name_field_and_value() {
        let err = |c: ReferenceConfig| ReferenceGenerator::new(&c).unwrap_err().to_string();
        let m = err(ReferenceConfig::Sine(SineConfig {
            omega: f64::NAN,
            ..SineConfig::default()
        }));
        assert!(m.contains("omega = NaN"), "{m}");
        let m = err(ReferenceConfig::Chirp(ChirpConfig {
            duration_s: 0.0,
            ..ChirpConfig::default()
        }));
        assert!(m.contains("duration_s = 0"), "{m}");
        let m = err(ReferenceConfig::Steps(StepsConfig {
            steps: vec![(1.0, 0.1), (1.0, 0.2)],
            ..StepsConfig::default()
        }));
        assert!(
            m.contains("steps[1] = [1, 0.2]") && m.contains("increasing"),
            "{m}"
        );
        let m = err(ReferenceConfig::Steps(StepsConfig {
            transition: Transition::RateLimit { rate: -1.0 },
            ..StepsConfig::default()
        }));
        assert!(m.contains("transition.rate = -1"), "{m}");
        let m = err(ReferenceConfig::Ramp(RampConfig {
            start_s: 2.0,
            end_s: Some(1.0),
            ..RampConfig::default()
        }));
        assert!(m.contains("end_s = 1"), "{m}");
        let m = err(ReferenceConfig::Csv(CsvConfig {
            path: "/nonexistent/ref.csv".into(),
        }));
        assert!(m.contains("/nonexistent/ref.csv"), "{m}");
    }

    #[test]
    fn rate_limited_steps() {
        let g = build(&ReferenceConfig::Steps(StepsConfig {
            initial: 0.0,
            steps: vec![(1.0, 1.0), (1.5, 0.0)],
            transition: Transition::RateLimit { rate: 1.0 },
        }));
        assert_eq!(g.sample(1.25).delta_d, 0.25);
        assert_eq!(g.sample(1.25).delta_d_dot, 1.0);
        // Interrupted at 1.5 at position 0.5, back to 0 in 0.5 s.
        assert!((g.sample(1.75).delta_d - 0.25).abs() < 1e-15);
        assert_eq!(g.sample(1.75).delta_d_dot, -1.0);
        assert_eq!(g.sample(2.0).delta_d, 0.0);
        assert_eq!(g.sample(3.0).delta_d_dot, 0.0);
    }

    #[test]
    fn smoothstep_ends_and_midpoint() {
        let g = build(&ReferenceConfig::Steps(StepsConfig {
            initial: 0.0,
            steps: vec![(1.0, 0.3)],
            transition: Transition::Smoothstep { duration_s: 2.0 },
        }));
        assert_eq!(g.sample(1.0).delta_d, 0.0);
        assert!((g.sample(2.0).delta_d - 0.15).abs() < 1e-15);
        assert_eq!(g.sample(3.0).delta_d, 0.3);
        assert!(g.sample(1.0).delta_d_dot.abs() < 1e-15);
        assert!(g.sample(2.9999999).delta_d_dot.abs() < 1e-9);
        // Peak velocity of the quintic: 1.875 Δ / T.
        assert!((g.sample(2.0).delta_d_dot - 1.875 * 0.3 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn ramp_pieces() {
        let g = build(&ReferenceConfig::Ramp(RampConfig {
            start_s: 1.0,
            start_value: 0.1,
            slope: 0.2,
            end_s: Some(2.0),
        }));
        assert_eq!(g.sample(0.0).delta_d, 0.1);
        assert!((g.sample(1.5).delta_d - 0.2).abs() < 1e-15);
        assert_eq!(g.sample(1.5).delta_d_dot, 0.2);
        assert!((g.sample(5.0).delta_d - 0.3).abs() < 1e-15);
        assert_eq!(g.sample(5.0).delta_d_dot, 0.0);
    }

    #[test]
    fn chirp_instantaneous_frequency() {
        let c = ChirpConfig {
            amplitude: 1.0,
            omega_start: 1.0,
            omega_end: 3.0,
            duration_s: 10.0,
            phase: 0.0,
            offset: 0.0,
        };
        let g = build(&ReferenceConfig::Chirp(c));
        // Phase at T = ω0 T + (ω1 − ω0) T / 2 = 10 + 10 = 20; after that ω1.
        assert!((g.sample(10.0).delta_d - 20f64.sin()).abs() < 1e-12);
        assert!((g.sample(11.0).delta_d - 23f64.sin()).abs() < 1e-12);
        assert!((g.sample(11.0).delta_d_dot - 3.0 * 23f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn csv_with_header_and_derivatives() {
        let text = "# a comment\ntime, delta_d, delta_d_dot\n0, 0, 1\n1, 1, 1\n\n2, 2, 1\n";
        let t = TableReference::parse_csv(text).unwrap();
        assert_eq!(t.len(), 3);
        let r = t.sample(1.5);
        assert_eq!(r.delta_d, 1.5);
        assert_eq!(r.delta_d_dot, 1.0);
        assert_eq!(r.delta_d_ddot, 0.0);
        // Held outside.
        assert_eq!(
            t.sample(5.0),
            Reference {
                delta_d: 2.0,
                ..Reference::default()
            }
        );
        assert_eq!(
            t.sample(-5.0),
            Reference {
                delta_d: 0.0,
                ..Reference::default()
            }
        );
        // Columns in another order, extra column ignored.
        let t = TableReference::parse_csv("delta_d,extra,t\n1,9,0\n3,9,1\n").unwrap();
        assert_eq!(t.sample(0.5).delta_d, 2.0);
        assert_eq!(t.sample(0.5).delta_d_dot, 2.0);
    }

    #[test]
    fn csv_errors_have_line_numbers() {
        let err = |s: &str| TableReference::parse_csv(s).unwrap_err().to_string();
        let m = err("0,0\n1,abc\n");
        assert!(m.contains("line 2") && m.contains("abc"), "{m}");
        let m = err("# c\n0,0\n1,1\n1,2\n");
        assert!(m.contains("line 4") && m.contains("not greater"), "{m}");
        let m = err("0,0,0,0,0\n");
        assert!(m.contains("line 1") && m.contains("found 5"), "{m}");
        let m = err("0,0\n1\n");
        assert!(
            m.contains("line 2") && m.contains("missing column 2"),
            "{m}"
        );
        let m = err("time,angle\n0,0\n");
        assert!(m.contains("line 1") && m.contains("delta_d"), "{m}");
        let m = err("0,0\n");
        assert!(m.contains("at least two"), "{m}");
        let m = err("");
        assert!(m.contains("no data rows"), "{m}");
        let m = err("0,0\n1,inf\n");
        assert!(m.contains("line 2") && m.contains("not finite"), "{m}");
    }

    #[test]
    fn csv_from_file() {
        let path = std::env::temp_dir().join(format!("sbw-ref-{}.csv", std::process::id()));
        std::fs::write(&path, "0,0\n1,0.5\n").unwrap();
        let g = build(&ReferenceConfig::Csv(CsvConfig { path: path.clone() }));
        std::fs::remove_file(&path).unwrap();
        assert_eq!(g.sample(0.5).delta_d, 0.25);
    }

    #[test]
    fn csv_numerical_derivatives_of_a_sampled_sine() {
        // Non-uniform grid: the three-point formula is second-order on it.
        let mut text = String::new();
        let mut t: f64 = 0.0;
        let mut k = 0;
        while t < 20.0 {
            text.push_str(&format!("{t},{}\n", 0.3 * (0.4 * t).sin()));
            t += if k % 2 == 0 { 0.01 } else { 0.017 };
            k += 1;
        }
        let tab = TableReference::parse_csv(&text).unwrap();
        let sine = Sine::new(SineConfig::default()).unwrap();
        for &tt in &[1.0, 5.003, 12.34, 19.0] {
            let (a, b) = (tab.sample(tt), sine.sample(tt));
            assert!((a.delta_d - b.delta_d).abs() < 1e-5, "{tt}");
            assert!((a.delta_d_dot - b.delta_d_dot).abs() < 1e-4, "{tt}");
            assert!(
                (a.delta_d_ddot - b.delta_d_ddot).abs() < 1e-3,
                "{tt}: {} vs {}",
                a.delta_d_ddot,
                b.delta_d_ddot
            );
        }
    }

    proptest! {
        #[test]
        fn sine_derivatives_match_finite_differences(a in -1.0f64..1.0, w in 0.01f64..20.0, p in -3.0f64..3.0, o in -1.0f64..1.0, t in 0.0f64..100.0) {
            let g = build(&ReferenceConfig::Sine(SineConfig { amplitude: a, omega: w, phase: p, offset: o }));
            let h = 1e-5 / w.max(1.0);
            let (d1, d2) = finite_diff(&g, t, h);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6 * (1.0 + w * w));
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-5 * (1.0 + w * w * w));
        }

        #[test]
        fn chirp_derivatives_match_finite_differences(w0 in 0.01f64..5.0, w1 in 0.01f64..5.0, big_t in 1.0f64..50.0, t in -10.0f64..80.0) {
            let g = build(&ReferenceConfig::Chirp(ChirpConfig { amplitude: 0.3, omega_start: w0, omega_end: w1, duration_s: big_t, phase: 0.2, offset: 0.0 }));
            // Stay away from the kinks at 0 and T where δ̈_d jumps.
            prop_assume!(t.abs() > 1e-3 && (t - big_t).abs() > 1e-3);
            let (d1, d2) = finite_diff(&g, t, 1e-6);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6, "{} {}", d1, r.delta_d_dot);
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-4, "{} {}", d2, r.delta_d_ddot);
        }

        #[test]
        fn smoothstep_derivatives_match_finite_differences(from in -1.0f64..1.0, to in -1.0f64..1.0, d in 0.1f64..5.0, frac in 0.001f64..0.999) {
            let g = build(&ReferenceConfig::Steps(StepsConfig { initial: from, steps: vec![(2.0, to)], transition: Transition::Smoothstep { duration_s: d } }));
            let t = 2.0 + frac * d;
            let h = 1e-6 * d;
            let (d1, d2) = finite_diff(&g, t, h);
            let r = g.sample(t);
            prop_assert!((d1 - r.delta_d_dot).abs() < 1e-6 * (1.0 + 1.0 / (d * d)));
            prop_assert!((d2 - r.delta_d_ddot).abs() < 1e-4 * (1.0 + 1.0 / (d * d * d)));
        }

        #[test]
        fn rate_limit_never_exceeds_rate(steps in proptest::collection::vec((0.1f64..5.0, -1.0f64..1.0), 1..10), rate in 0.1f64..3.0, t in 0.0f64..60.0) {
            let mut time = 0.0;
            let steps: Vec<(f64, f64)> = steps.into_iter().map(|(dt, v)| { time += dt; (time, v) }).collect();
            let g = build(&ReferenceConfig::Steps(StepsConfig { initial: 0.0, steps, transition: Transition::RateLimit { rate } }));
            let h = 1e-4;
            let (a, b) = (g.sample(t), g.sample(t + h));
            prop_assert!((b.delta_d - a.delta_d).abs() <= rate * h * (1.0 + 1e-9));
            prop_assert!(a.delta_d_dot.abs() <= rate);
        }

        #[test]
        fn csv_interpolation_is_between_neighbours(ys in proptest::collection::vec(-1.0f64..1.0, 2..30), frac in 0.0f64..1.0) {
            let text: String = ys.iter().enumerate().map(|(i, y)| format!("{},{}\n", i as f64 * 0.5, y)).collect();
            let tab = TableReference::parse_csv(&text).unwrap();
            let t = frac * 0.5 * (ys.len() - 1) as f64;
            let i = ((t / 0.5).floor() as usize).min(ys.len() - 2);
            let v = tab.sample(t).delta_d;
            prop_assert!(v >= ys[i].min(ys[i + 1]) - 1e-12 && v <= ys[i].max(ys[i + 1]) + 1e-12);
        }
    }
}
