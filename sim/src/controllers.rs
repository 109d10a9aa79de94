//! The controllers a scenario can run ([`ControllerKind`]), their sections of the scenario file
//! ([`ControllerSections`]), and building one of them at the scenario's period.
//!
//! `[controller.at1fls]`, when absent, is `[controller.ait2fls]` (or the Section 5 default) with
//! type-1 sets equal to the upper membership functions: the paper's AT1FLSC "with the same
//! parameters as the proposed AIT2FLSC" (Section 5, Step 4). Whatever a section says, the
//! AIT2FLSC runs interval type-2 sets and the AT1FLSC type-1 sets (`fuzzy_type` follows the
//! controller chosen).

use std::fmt;

use serde::{Deserialize, Serialize};

use sbw_controller::Controller;
use sbw_controller::ait2fls::{Ait2fls, Ait2flsConfig};
use sbw_controller::fuzzy::FuzzyType;
use sbw_controller::kalman::{Filtered, MeasurementFilterConfig};
use sbw_controller::nastsm::{Nastsm, NastsmConfig};
use sbw_controller::pid::{Pid, PidConfig};

use sbw_config::FieldError;

/// The controllers `sbw` can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Observer-based adaptive interval type-2 fuzzy controller (the paper's AIT2FLSC).
    Ait2fls,
    /// The same controller with type-1 sets (the paper's AT1FLSC).
    At1fls,
    /// Nested adaptive super-twisting sliding mode (Eqs. 59-66).
    Nastsm,
    /// PID baseline (not in the paper).
    Pid,
}

impl ControllerKind {
    /// All kinds.
    pub const ALL: [Self; 4] = [Self::Ait2fls, Self::At1fls, Self::Nastsm, Self::Pid];

    /// Name used on the command line, in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ait2fls => "ait2fls",
            Self::At1fls => "at1fls",
            Self::Nastsm => "nastsm",
            Self::Pid => "pid",
        }
    }

    /// The paper's name.
    pub fn paper_name(self) -> &'static str {
        match self {
            Self::Ait2fls => "AIT2FLSC",
            Self::At1fls => "AT1FLSC",
            Self::Nastsm => "NASTSM",
            Self::Pid => "PID",
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;

    /// One of `ait2fls`, `at1fls`, `nastsm`, `pid`.
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("{s:?}: not one of ait2fls, at1fls, nastsm, pid"))
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The `[controller]` table: the default controller and one optional section per controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSections {
    /// Controller used when the command line does not choose one. Default `ait2fls`.
    #[serde(default = "default_controller")]
    pub default: ControllerKind,
    /// AIT2FLSC configuration (Section 5 defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ait2fls: Option<Ait2flsConfig>,
    /// AT1FLSC configuration (when absent: the AIT2FLSC section with type-1 sets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at1fls: Option<Ait2flsConfig>,
    /// NASTSM configuration (Eqs. 59-66 defaults when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nastsm: Option<NastsmConfig>,
    /// PID configuration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<PidConfig>,
    /// Filter on the measured angle before any controller sees it (Section 6: Kalman).
    #[serde(default)]
    pub filter: MeasurementFilterConfig,
}

fn default_controller() -> ControllerKind {
    ControllerKind::Ait2fls
}

impl Default for ControllerSections {
    fn default() -> Self {
        Self {
            default: ControllerKind::Ait2fls,
            ait2fls: None,
            at1fls: None,
            nastsm: None,
            pid: None,
            filter: MeasurementFilterConfig::None,
        }
    }
}

/// A controller object (static set of kinds, dynamic dispatch).
pub type DynController = Box<dyn Controller>;

impl ControllerSections {
    /// Builds the controller `kind` at the control period `ts` (it overrides every section's
    /// own `ts`), wrapped in the measurement filter if one is configured.
    pub fn build(&self, kind: ControllerKind, ts: f64) -> Result<DynController, FieldError> {
        let inner: DynController = match kind {
            ControllerKind::Pid => {
                let mut c = self.pid.unwrap_or_default();
                c.ts = ts;
                Box::new(Pid::new(c).map_err(|e| e.within("controller.pid"))?)
            }
            ControllerKind::Nastsm => {
                let mut c = self.nastsm.unwrap_or_default();
                c.ts = ts;
                Box::new(Nastsm::new(c).map_err(|e| e.within("controller.nastsm"))?)
            }
            ControllerKind::Ait2fls | ControllerKind::At1fls => self.build_fuzzy(kind, ts)?,
        };
        match self.filter {
            MeasurementFilterConfig::None => Ok(inner),
            ref f => Ok(Box::new(
                Filtered::new(inner, f).map_err(|e| e.within("controller.filter"))?,
            )),
        }
    }

    /// The configuration of the fuzzy controller `kind` (AIT2FLSC or AT1FLSC) and the TOML
    /// section it comes from.
    pub fn fuzzy_config(&self, kind: ControllerKind) -> (Ait2flsConfig, &'static str) {
        match kind {
            ControllerKind::At1fls => match &self.at1fls {
                Some(c) => (
                    Ait2flsConfig {
                        fuzzy_type: FuzzyType::Type1Upper,
                        ..c.clone()
                    },
                    "controller.at1fls",
                ),
                None => (
                    Ait2flsConfig {
                        fuzzy_type: FuzzyType::Type1Upper,
                        ..self.ait2fls.clone().unwrap_or_default()
                    },
                    "controller.ait2fls",
                ),
            },
            _ => (
                Ait2flsConfig {
                    fuzzy_type: FuzzyType::It2,
                    ..self.ait2fls.clone().unwrap_or_default()
                },
                "controller.ait2fls",
            ),
        }
    }

    /// Checks the fuzzy controller sections the file gives (design conditions included) at
    /// the period `ts`.
    pub fn validate_fuzzy(&self, ts: f64) -> Result<(), FieldError> {
        // The design checks log their warnings when the controller is built for the run; keep
        // this trial build quiet so each warning appears once.
        tracing::subscriber::with_default(tracing::subscriber::NoSubscriber::default(), || {
            if self.ait2fls.is_some() {
                self.build_fuzzy(ControllerKind::Ait2fls, ts)?;
            }
            if self.at1fls.is_some() {
                self.build_fuzzy(ControllerKind::At1fls, ts)?;
            }
            Ok(())
        })
    }

    fn build_fuzzy(&self, kind: ControllerKind, ts: f64) -> Result<DynController, FieldError> {
        let (config, section) = self.fuzzy_config(kind);
        let c = Ait2fls::new(config, ts).map_err(|e| FieldError::from(e).within(section))?;
        Ok(Box::new(c))
    }
}
