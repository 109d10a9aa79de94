//! Scenario files: everything one simulation run needs (plant, friction schedule, reference,
//! controllers, Ts, duration, metric windows, seed), loaded from TOML with errors that name the
//! file, the line and the field.
//!
//! ```toml
//! name = "paper-env1"
//! ts = 1e-4            # control period Ts (s)
//! duration = 180.0     # s
//! seed = 0
//! [reference]          # sbw_controller::reference::ReferenceConfig
//! kind = "sine"
//! [plant]              # sbw_plant::PlantConfig
//! [metrics]            # sbw_controller::metrics::MetricsConfig
//! [controller]
//! default = "ait2fls"
//! [controller.ait2fls] # that controller's configuration
//! ```
//!
//! Choices (see also the crate README):
//! - The scenario's `ts` is the one control period: it overrides the `ts` of every controller
//!   section (a section that sets a different `ts` is rejected, so the file cannot disagree
//!   with itself).
//! - `seed` is the Monte Carlo seed: the sensor noise stream uses `plant.sensor.seed + seed`
//!   (wrapping), so `sbw sweep --seeds N` varies `seed` and a file may still pin a stream.
//! - `[controller.at1fls]`, when absent, is the AIT2FLSC section with type-1 sets equal to the
//!   upper membership functions: the paper's AT1FLSC "with the same parameters" (Section 5).

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use sbw_config::{positive, require, seconds};
use sbw_controller::metrics::MetricsConfig;
use sbw_controller::reference::{ReferenceConfig, ReferenceError, ReferenceGenerator};
use sbw_plant::PlantConfig;

pub use crate::controllers::{ControllerKind, ControllerSections};
use crate::toml_loc;
pub use sbw_config::FieldError;

/// Longest control period `ts` (s). A steering loop slower than 1 Hz controls nothing, and the
/// bound keeps `ts` a valid `Duration` for the nodes' timers.
pub const MAX_TS_S: f64 = 1.0;

/// What is written with `--out` besides the metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Period of the CSV time series and of the plots (s). Rounded to a whole number of control
    /// periods (at least one). Default 1e-3.
    pub record_period: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            record_period: 1e-3,
        }
    }
}

/// When a run counts as diverged and is stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DivergenceConfig {
    /// Largest admissible |δ_f| (rad). Default 2π: no steering system turns its wheels a full
    /// turn, and the paper's references stay within ±0.3 rad.
    pub max_angle: f64,
    /// Largest admissible |δ̇_f| (rad/s). Default 1e3.
    pub max_rate: f64,
}

impl Default for DivergenceConfig {
    fn default() -> Self {
        Self {
            max_angle: std::f64::consts::TAU,
            max_rate: 1e3,
        }
    }
}

/// Step-response analysis (Table 6) for step references.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepAnalysisConfig {
    /// Whether to measure overshoot and settling time at every switch of a `steps` reference.
    pub enabled: bool,
    /// Settling band.
    pub band: sbw_controller::metrics::Band,
}

/// One scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in reports and JSON.
    pub name: String,
    /// What the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Control period Ts (s), at most [`MAX_TS_S`]: the controller runs every Ts and the plant
    /// holds its command.
    pub ts: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// Monte Carlo seed (added to `plant.sensor.seed`).
    #[serde(default)]
    pub seed: u64,
    /// Reference δ_d(t).
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// Plant, friction schedule, sensor, actuator.
    #[serde(default)]
    pub plant: PlantConfig,
    /// Metric windows and sampling grid.
    #[serde(default)]
    pub metrics: MetricsConfig,
    /// Step-response analysis.
    #[serde(default)]
    pub step_analysis: StepAnalysisConfig,
    /// Controllers.
    #[serde(default)]
    pub controller: ControllerSections,
    /// Recording.
    #[serde(default)]
    pub output: OutputConfig,
    /// Divergence detection.
    #[serde(default)]
    pub divergence: DivergenceConfig,
}

/// Why a scenario could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario: {source}")]
    Io {
        /// Path as given.
        file: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file does not parse or a field is missing, of the wrong type, unknown or invalid.
    #[error("{}", format_invalid(file, *line, *column, field.as_deref(), message))]
    Invalid {
        /// Path of the file (or the origin of a generated scenario).
        file: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// 1-based column, when known.
        column: Option<usize>,
        /// Dotted path of the field, when known.
        field: Option<String>,
        /// What is wrong.
        message: String,
    },
}

fn format_invalid(
    file: &str,
    line: Option<usize>,
    column: Option<usize>,
    field: Option<&str>,
    message: &str,
) -> String {
    let mut s = file.to_owned();
    if let Some(l) = line {
        s.push_str(&format!(":{l}"));
        if let Some(c) = column {
            s.push_str(&format!(":{c}"));
        }
    }
    s.push_str(": ");
    if let Some(f) = field {
        s.push_str(&format!("field `{f}`: "));
    }
    s.push_str(message);
    s
}

impl ScenarioError {
    /// The dotted field path, when the error names one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => field.as_deref(),
            Self::Io { .. } => None,
        }
    }

    /// The 1-based line, when known.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Invalid { line, .. } => *line,
            Self::Io { .. } => None,
        }
    }
}

impl Scenario {
    /// Loads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml_str(&src, &file)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_toml_str(src: &str, file: &str) -> Result<Self, ScenarioError> {
        let mut scenario: Self = toml::from_str(src).map_err(|e| serde_error(src, file, &e))?;
        let raw: Option<toml::Table> = toml::from_str(src).ok();
        scenario.fit_metrics_to_duration(raw.as_ref());
        scenario.check(src, file, raw.as_ref())?;
        Ok(scenario)
    }

    /// Builds a scenario from a TOML value tree (used by sweeps); errors name the field but no
    /// line. `origin` names the variant in errors.
    pub fn from_value(value: toml::Value, origin: &str) -> Result<Self, ScenarioError> {
        // Re-serialising lets the same span-based error reporting find the field.
        let src = toml::to_string(&value).map_err(|e| ScenarioError::Invalid {
            file: origin.to_owned(),
            line: None,
            column: None,
            field: None,
            message: e.to_string(),
        })?;
        Self::from_toml_str(&src, origin).map_err(|e| match e {
            ScenarioError::Invalid {
                file,
                field,
                message,
                ..
            } => ScenarioError::Invalid {
                file,
                line: None,
                column: None,
                field,
                message,
            },
            other => other,
        })
    }

    fn check(&self, src: &str, file: &str, raw: Option<&toml::Table>) -> Result<(), ScenarioError> {
        self.validate_with(raw).map_err(|fe| {
            let span = toml_loc::span_of_path(src, &fe.field).or_else(|| {
                // A defaulted field is not in the file: point at its table instead.
                let mut parent = fe.field.as_str();
                loop {
                    parent = &parent[..parent.rfind(['.', '['])?];
                    if let Some(s) = toml_loc::span_of_path(src, parent) {
                        return Some(s);
                    }
                }
            });
            let (line, column) = match span {
                Some(s) => {
                    let (l, c) = toml_loc::line_col(src, s.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            ScenarioError::Invalid {
                file: file.to_owned(),
                line,
                column,
                message: fe.message(),
                field: Some(fe.field),
            }
        })
    }

    /// Uniform metric windows whose end the file leaves to the default end with the run when it
    /// is shorter than the paper's 180 s (a 10 s scenario is scored over its 10 s).
    fn fit_metrics_to_duration(&mut self, raw: Option<&toml::Table>) {
        let metrics = raw
            .and_then(|t| t.get("metrics"))
            .and_then(toml::Value::as_table);
        let given = |k: &str| metrics.is_some_and(|m| m.contains_key(k));
        if !given("end_s") && !given("windows") && self.duration < self.metrics.end_s {
            self.metrics.end_s = self.duration;
        }
    }

    /// Metric windows past the end of the run would report zeros: an error.
    fn metrics_within_duration(&self) -> Result<(), FieldError> {
        let m = &self.metrics;
        let (field, end) = match m.windows.last() {
            Some(w) => (format!("metrics.windows[{}]", m.windows.len() - 1), w.1),
            None => ("metrics.end_s".to_owned(), m.end_s),
        };
        require(
            end <= self.duration * (1.0 + 1e-9),
            &field,
            end,
            format!(
                "ends after the run (duration = {} s): a window there would hold no samples; \
                 end the metric windows at or before the duration",
                self.duration
            ),
        )
    }

    /// Checks every field; the error names the field's dotted path and the value.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.validate_with(None)
    }

    fn validate_with(&self, raw: Option<&toml::Table>) -> Result<(), FieldError> {
        require(
            !self.name.trim().is_empty(),
            "name",
            format!("{:?}", self.name),
            "must not be empty",
        )?;
        seconds("ts", self.ts, MAX_TS_S)?;
        positive("duration", self.duration)?;
        require(
            self.duration / self.ts <= 1e10,
            "duration",
            self.duration,
            format!("at ts = {} is more than 1e10 steps", self.ts),
        )?;
        self.reference_generator()?;
        self.plant.validate().map_err(|e| e.within("plant"))?;
        sbw_controller::metrics::WindowedMetrics::new(&self.metrics)
            .map_err(|e| e.within("metrics"))?;
        self.metrics_within_duration()?;
        self.step_analysis
            .band
            .validate()
            .map_err(|e| e.within("step_analysis.band"))?;
        positive("output.record_period", self.output.record_period)?;
        positive("divergence.max_angle", self.divergence.max_angle)?;
        positive("divergence.max_rate", self.divergence.max_rate)?;
        // Each controller section is checked with the scenario's period (the one it will run at).
        if let Some(pid) = &self.controller.pid {
            let mut pid = *pid;
            pid.ts = self.ts;
            pid.validate().map_err(|e| e.within("controller.pid"))?;
        }
        if let Some(n) = &self.controller.nastsm {
            let mut n = *n;
            n.ts = self.ts;
            n.validate().map_err(|e| e.within("controller.nastsm"))?;
        }
        self.controller
            .filter
            .validate()
            .map_err(|e| e.within("controller.filter"))?;
        self.controller.validate_fuzzy(self.ts)?;
        // A controller section may not contradict the scenario's control period.
        if let Some(controller) = raw
            .and_then(|r| r.get("controller"))
            .and_then(|c| c.as_table())
        {
            for (name, section) in controller {
                if let Some(ts) = section.get("ts").and_then(toml::Value::as_float) {
                    require(
                        ts == self.ts,
                        &format!("controller.{name}.ts"),
                        ts,
                        format!(
                            "differs from the scenario's ts = {}; set the control period once, \
                             at the top level",
                            self.ts
                        ),
                    )?;
                }
            }
        }
        Ok(())
    }

    /// The reference generator δ_d(t) of the scenario; a refused field is named under
    /// `reference` (for a CSV reference, a file that cannot be read or parsed is
    /// `reference.path`).
    pub fn reference_generator(&self) -> Result<ReferenceGenerator, FieldError> {
        ReferenceGenerator::new(&self.reference).map_err(|e| match e {
            ReferenceError::Field(f) => f.within("reference"),
            other => match &self.reference {
                ReferenceConfig::Csv(c) => {
                    FieldError::new("reference.path", c.path.display(), other.to_string())
                }
                _ => FieldError::without_value("reference", other.to_string()),
            },
        })
    }

    /// Number of control steps: ⌈duration / ts⌉ (a duration within 1e-9 of a whole number of
    /// periods counts as whole).
    pub fn steps(&self) -> u64 {
        let n = self.duration / self.ts;
        let r = n.round();
        if (n - r).abs() <= 1e-9 * n.max(1.0) {
            r as u64
        } else {
            n.ceil() as u64
        }
    }

    /// The controller to run: `choice` when given, else the scenario's default.
    pub fn controller_kind(&self, choice: Option<ControllerKind>) -> ControllerKind {
        choice.unwrap_or(self.controller.default)
    }
}

fn serde_error(src: &str, file: &str, e: &toml::de::Error) -> ScenarioError {
    let span = e.span();
    let (line, column) = match &span {
        Some(s) => {
            let (l, c) = toml_loc::line_col(src, s.start);
            (Some(l), Some(c))
        }
        None => (None, None),
    };
    let message = e.message().trim().to_owned();
    let mut field = span.as_ref().and_then(|s| toml_loc::path_at(src, s.start));
    // "missing field `x`" points at the table that lacks it; the document's own span is empty
    // (0..0) or covers the whole file.
    if let Some(rest) = message.strip_prefix("missing field `") {
        if span
            .as_ref()
            .is_some_and(|s| s.start == 0 && (s.end == 0 || s.end >= src.trim_end().len()))
        {
            field = None;
        }
        if let Some(end) = rest.find('`') {
            let name = &rest[..end];
            field = Some(match field {
                Some(f) => format!("{f}.{name}"),
                None => name.to_owned(),
            });
        }
    }
    // "unknown field `x`" points at the key itself, whose path ends in x already.
    ScenarioError::Invalid {
        file: file.to_owned(),
        line,
        column,
        field,
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "name = \"t\"\nts = 1e-4\nduration = 1.0\n";

    fn err(src: &str) -> ScenarioError {
        Scenario::from_toml_str(src, "s.toml").unwrap_err()
    }

    #[test]
    fn minimal_scenario_takes_the_paper_defaults() {
        let s = Scenario::from_toml_str(MINIMAL, "s.toml").unwrap();
        assert_eq!(s.controller.default, ControllerKind::Ait2fls);
        assert_eq!(s.steps(), 10_000);
        assert_eq!(s.plant, PlantConfig::default());
        assert_eq!(s.seed, 0);
    }

    #[test]
    fn metric_windows_end_with_the_run_and_never_after_it() {
        // Defaults: the paper's 30 s windows, cut at the end of a shorter run.
        let s = Scenario::from_toml_str(MINIMAL, "s.toml").unwrap();
        assert_eq!((s.metrics.end_s, s.metrics.window_s), (1.0, 30.0));
        let long = MINIMAL.replace("duration = 1.0", "duration = 200.0");
        let s = Scenario::from_toml_str(&long, "s.toml").unwrap();
        assert_eq!(s.metrics.end_s, 180.0);
        // Windows the file asks for past the end are an error naming the field and its line.
        let e = err(&format!("{MINIMAL}[metrics]\nend_s = 30.0\n"));
        assert_eq!(
            (e.field(), e.line()),
            (Some("metrics.end_s"), Some(5)),
            "{e}"
        );
        assert!(e.to_string().contains("duration = 1 s"), "{e}");
        let e = err(&format!(
            "{MINIMAL}[metrics]\nwindows = [[0.0, 0.5], [0.5, 2.0]]\n"
        ));
        assert_eq!(e.field(), Some("metrics.windows[1]"), "{e}");
        Scenario::from_toml_str(&format!("{MINIMAL}[metrics]\nend_s = 1.0\n"), "s.toml").unwrap();
    }

    #[test]
    fn missing_field_names_file_line_and_field() {
        let e = err("name = \"t\"\nduration = 1.0\n");
        assert_eq!(e.field(), Some("ts"), "{e}");
        assert!(e.to_string().starts_with("s.toml:"), "{e}");
        assert!(e.to_string().contains("missing field `ts`"), "{e}");
        let e = err(&format!(
            "{MINIMAL}[reference]\nkind = \"sine\"\n[plant.friction]\nend = 1.0\n"
        ));
        assert!(e.to_string().contains("plant.friction"), "{e}");
        assert_eq!(e.line(), Some(6), "{e}");
    }

    #[test]
    fn wrong_type_names_line_and_field() {
        let e = err("name = \"t\"\nts = \"fast\"\nduration = 1.0\n");
        assert_eq!(e.field(), Some("ts"), "{e}");
        assert_eq!(e.line(), Some(2), "{e}");
        assert!(e.to_string().starts_with("s.toml:2:"), "{e}");
        let e = err(&format!("{MINIMAL}[plant.params]\neta = \"high\"\n"));
        assert_eq!(e.field(), Some("plant.params.eta"), "{e}");
        assert_eq!(e.line(), Some(5), "{e}");
    }

    #[test]
    fn unknown_key_and_unknown_controller() {
        let e = err(&format!("{MINIMAL}[plant.params]\netaa = 950.0\n"));
        assert_eq!(e.line(), Some(5), "{e}");
        assert!(e.to_string().contains("unknown field `etaa`"), "{e}");
        assert_eq!(e.field(), Some("plant.params.etaa"), "{e}");
        let e = err(&format!("{MINIMAL}[controller]\ndefault = \"lqr\"\n"));
        assert_eq!(e.line(), Some(5), "{e}");
        assert_eq!(e.field(), Some("controller.default"), "{e}");
        assert!(e.to_string().contains("lqr"), "{e}");
    }

    #[test]
    fn non_finite_numbers_are_rejected_with_their_line() {
        let e = err("name = \"t\"\nts = nan\nduration = 1.0\n");
        assert_eq!(e.field(), Some("ts"), "{e}");
        assert_eq!(e.line(), Some(2), "{e}");
        let e = err(&format!("{MINIMAL}\n[plant.params]\neta = inf\n"));
        assert_eq!(e.field(), Some("plant.params.eta"), "{e}");
        assert_eq!(e.line(), Some(6), "{e}");
        assert!(e.to_string().contains("finite"), "{e}");
        let e = err(&format!("{MINIMAL}[metrics]\nwindow_s = -inf\n"));
        assert_eq!(e.field(), Some("metrics.window_s"), "{e}");
        assert_eq!(e.line(), Some(5), "{e}");
    }

    #[test]
    fn library_fields_are_named_under_their_section() {
        let field = |extra: &str| err(&format!("{MINIMAL}{extra}")).field().map(str::to_owned);
        let cases = [
            ("[plant.params]\nj_f = 0.0\n", "plant.params.j_f"),
            (
                "[[plant.friction.segments]]\nstart = 0.0\nmodel = \"lugre\"\nfc = 30.0\nfs = 20.0\n",
                "plant.friction.segments[0].fs",
            ),
            (
                "[reference]\nkind = \"steps\"\nsteps = [[1.0, 0.1], [1.0, 0.2]]\n",
                "reference.steps[1]",
            ),
            (
                "[reference]\nkind = \"steps\"\ntransition = { kind = \"rate_limit\", rate = -1.0 }\n",
                "reference.transition.rate",
            ),
            (
                "[reference]\nkind = \"csv\"\npath = \"/nonexistent/ref.csv\"\n",
                "reference.path",
            ),
            (
                "[metrics]\nwindows = [[0.0, 10.0], [5.0, 20.0]]\n",
                "metrics.windows[1]",
            ),
            (
                "[step_analysis.band]\nkind = \"absolute\"\nrad = 0.0\n",
                "step_analysis.band.rad",
            ),
            (
                "[controller.nastsm]\nvarsigma = 1.0\n",
                "controller.nastsm.varsigma",
            ),
            ("[controller.pid]\nkp = -1.0\n", "controller.pid.kp"),
            (
                "[controller.filter]\nkind = \"kalman\"\nr = 0.0\n",
                "controller.filter.r",
            ),
            (
                "[controller.ait2fls]\ngamma2 = -1.0\n",
                "controller.ait2fls.gamma2",
            ),
            (
                "[controller.ait2fls]\nkc = [100.0, -1.0]\n",
                "controller.ait2fls.kc",
            ),
            (
                "[controller.at1fls]\nsigma0 = 0.0\n",
                "controller.at1fls.sigma0",
            ),
        ];
        for (extra, want) in cases {
            assert_eq!(field(extra).as_deref(), Some(want), "{extra}");
        }
        let e = err(&format!(
            "{MINIMAL}[controller.ait2fls]\nkc = [100.0, -1.0]\n"
        ));
        assert!(e.to_string().contains("not Hurwitz"), "{e}");
        assert_eq!(e.line(), Some(5), "{e}");
    }

    #[test]
    fn a_period_too_long_for_a_timer_is_refused() {
        for ts in ["1e20", "2.0", "inf"] {
            let e = err(&format!("name = \"t\"\nts = {ts}\nduration = 1e30\n"));
            assert_eq!(e.field(), Some("ts"), "{e}");
            assert_eq!(e.line(), Some(2), "{e}");
        }
        let e = err("name = \"t\"\nts = 1e20\nduration = 1e30\n");
        assert!(e.to_string().contains("must be at most 1 s"), "{e}");
    }

    #[test]
    fn syntax_errors_give_a_line() {
        let e = err("name = \"t\"\nts = 1e-4\nduration = = 1\n");
        assert_eq!(e.line(), Some(3), "{e}");
    }

    #[test]
    fn a_controller_section_cannot_contradict_ts() {
        let e = err(&format!(
            "{MINIMAL}[controller]\ndefault = \"pid\"\n[controller.pid]\nts = 1e-3\n"
        ));
        assert_eq!(e.field(), Some("controller.pid.ts"), "{e}");
        assert_eq!(e.line(), Some(7), "{e}");
    }

    #[test]
    fn value_tree_errors_name_the_field() {
        let mut v: toml::Value = toml::from_str(MINIMAL).unwrap();
        v.as_table_mut()
            .unwrap()
            .insert("duration".into(), toml::Value::Float(-1.0));
        let e = Scenario::from_value(v, "variant 3").unwrap_err();
        assert_eq!(e.field(), Some("duration"));
        assert!(
            e.to_string().starts_with("variant 3: field `duration`"),
            "{e}"
        );
    }
}
