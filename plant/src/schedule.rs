//! Friction schedules: piecewise in time, each segment a friction model with its parameters.
//!
//! Boundary convention (as in Tables 1 and 4): segment i with start t_i covers (t_i, t_{i+1}], the
//! first one [0, t_1], and the last one extends past its nominal end. The plant picks the segment
//! for a substep [t, t + h] by the substep's midpoint, so with switch times on the substep grid a
//! substep lies wholly in one segment and rounding in the accumulated time cannot move a switch.

use serde::{Deserialize, Serialize};

use crate::friction::{Coulomb, Friction, LuGre, Stribeck};
use sbw_config::{FieldError, finite, require};

/// One segment of a [`FrictionSchedule`].
///
/// TOML: `start` plus the friction model's table, flattened:
/// `{ start = 30.0, model = "lugre", fc = 30.0, fs = 35.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionSegment {
    /// Start time t_i (s); the segment covers (t_i, t_{i+1}].
    pub start: f64,
    /// The model in force and its parameters.
    #[serde(flatten)]
    pub friction: Friction,
}

/// The ready-made schedules of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionPreset {
    /// Table 1, Environment 1: LuGre throughout, levels changing every 30 s over 180 s.
    Table1Environment1,
    /// Table 1, Environment 2: Coulomb, Stribeck and LuGre alternating every 30 s over 180 s.
    Table1Environment2,
    /// Table 4, Case 1: Coulomb F_c = 10 N·m on [0, 100] s, 200 N·m on (100, 200] s.
    Table4Case1,
    /// Table 4, Case 2: Coulomb F_c = 10 N·m on [0, 100] s, LuGre 200 / 205 N·m on (100, 200] s.
    Table4Case2,
}

impl FrictionPreset {
    /// All presets, for listings and tests.
    pub const ALL: [Self; 4] = [
        Self::Table1Environment1,
        Self::Table1Environment2,
        Self::Table4Case1,
        Self::Table4Case2,
    ];

    /// The schedule of this preset.
    pub fn schedule(self) -> FrictionSchedule {
        let seg = |start: f64, friction: Friction| FrictionSegment { start, friction };
        let lugre = |fc, fs| Friction::LuGre(LuGre::new(fc, fs));
        let stribeck = |fc, fs| Friction::Stribeck(Stribeck::new(fc, fs));
        let coulomb = |fc| Friction::Coulomb(Coulomb::new(fc));
        match self {
            Self::Table1Environment1 => FrictionSchedule {
                segments: vec![
                    seg(0.0, lugre(25.0, 30.0)),
                    seg(30.0, lugre(30.0, 35.0)),
                    seg(60.0, lugre(35.0, 40.0)),
                    seg(90.0, lugre(40.0, 45.0)),
                    seg(120.0, lugre(45.0, 50.0)),
                    seg(150.0, lugre(38.0, 43.0)),
                ],
                end: Some(180.0),
            },
            Self::Table1Environment2 => FrictionSchedule {
                segments: vec![
                    seg(0.0, coulomb(35.0)),
                    seg(30.0, stribeck(37.0, 42.0)),
                    seg(60.0, lugre(30.0, 35.0)),
                    seg(90.0, lugre(25.0, 30.0)),
                    seg(120.0, stribeck(35.0, 40.0)),
                    seg(150.0, lugre(40.0, 45.0)),
                ],
                end: Some(180.0),
            },
            Self::Table4Case1 => FrictionSchedule {
                segments: vec![seg(0.0, coulomb(10.0)), seg(100.0, coulomb(200.0))],
                end: Some(200.0),
            },
            Self::Table4Case2 => FrictionSchedule {
                segments: vec![seg(0.0, coulomb(10.0)), seg(100.0, lugre(200.0, 205.0))],
                end: Some(200.0),
            },
        }
    }
}

/// A piecewise-in-time friction: structure and parameters may change at each segment start.
///
/// TOML: either `preset = "table1_environment2"` or a list of `[[friction.segments]]`, and an
/// optional nominal `end` (s; informative: the last segment holds beyond it). Serialising always
/// writes the segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ScheduleToml", into = "ScheduleToml")]
pub struct FrictionSchedule {
    /// Segments in order of strictly increasing `start`, the first starting at 0.
    pub segments: Vec<FrictionSegment>,
    /// Nominal end of the schedule (the run length the table was made for), if any.
    pub end: Option<f64>,
}

impl Default for FrictionSchedule {
    /// Table 1, Environment 1 (the paper's first simulation).
    fn default() -> Self {
        FrictionPreset::Table1Environment1.schedule()
    }
}

impl FrictionSchedule {
    /// A single segment in force for all time.
    pub fn constant(friction: Friction) -> Self {
        Self {
            segments: vec![FrictionSegment {
                start: 0.0,
                friction,
            }],
            end: None,
        }
    }

    /// Index of the segment that covers time `t` under the (t_i, t_{i+1}] convention.
    pub fn segment_index_at(&self, t: f64) -> usize {
        let started = self.segments.partition_point(|s| s.start < t);
        started.saturating_sub(1)
    }

    /// The friction in force at time `t` (see [`Self::segment_index_at`]).
    pub fn friction_at(&self, t: f64) -> &Friction {
        &self.segments[self.segment_index_at(t)].friction
    }

    /// Switch times t_1, t_2, … (the starts of all segments but the first).
    pub fn switch_times(&self) -> impl Iterator<Item = f64> + '_ {
        self.segments.iter().skip(1).map(|s| s.start)
    }

    /// Rejects an empty schedule, a first start other than 0, unsorted or non-finite starts, an
    /// `end` not after the last start, and any invalid model. `field` is the TOML path.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        let Some(first) = self.segments.first() else {
            return Err(FieldError::without_value(
                field,
                "a friction schedule needs at least one segment",
            ));
        };
        require(
            first.start == 0.0,
            &format!("{field}.segments[0].start"),
            first.start,
            "the first segment must start at 0",
        )?;
        let mut previous = f64::NEG_INFINITY;
        for (i, seg) in self.segments.iter().enumerate() {
            let path = format!("{field}.segments[{i}]");
            let start = format!("{path}.start");
            finite(&start, seg.start)?;
            require(
                seg.start > previous,
                &start,
                seg.start,
                format!("segment start times must increase strictly (previous start {previous})"),
            )?;
            previous = seg.start;
            seg.friction.validate(&path)?;
        }
        if let Some(end) = self.end {
            let path = format!("{field}.end");
            finite(&path, end)?;
            require(
                end > previous,
                &path,
                end,
                format!("must be after the last segment start {previous}"),
            )?;
        }
        Ok(())
    }
}

/// The TOML shape of a schedule: a preset or explicit segments.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScheduleToml {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    preset: Option<FrictionPreset>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    end: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    segments: Option<Vec<FrictionSegment>>,
}

impl TryFrom<ScheduleToml> for FrictionSchedule {
    type Error = FieldError;
    fn try_from(raw: ScheduleToml) -> Result<Self, Self::Error> {
        let err = |found| {
            FieldError::without_value(
                "friction",
                format!("give exactly one of `preset` and `segments` ({found})"),
            )
        };
        match (raw.preset, raw.segments) {
            (Some(preset), None) => {
                let mut s = preset.schedule();
                if raw.end.is_some() {
                    s.end = raw.end;
                }
                Ok(s)
            }
            (None, Some(segments)) => Ok(Self {
                segments,
                end: raw.end,
            }),
            (Some(_), Some(_)) => Err(err("both")),
            (None, None) => Err(err("neither")),
        }
    }
}

impl From<FrictionSchedule> for ScheduleToml {
    fn from(s: FrictionSchedule) -> Self {
        Self {
            preset: None,
            end: s.end,
            segments: Some(s.segments),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::friction::FrictionModel;

    #[test]
    fn presets_validate_and_read_the_tables() {
        for p in FrictionPreset::ALL {
            p.schedule().validate("friction").unwrap();
        }
        let env1 = FrictionPreset::Table1Environment1.schedule();
        let levels: Vec<(f64, f64)> = env1
            .segments
            .iter()
            .map(|s| match s.friction {
                Friction::LuGre(l) => (l.fc, l.fs),
                _ => panic!("Environment 1 is LuGre throughout"),
            })
            .collect();
        assert_eq!(
            levels,
            [
                (25., 30.),
                (30., 35.),
                (35., 40.),
                (40., 45.),
                (45., 50.),
                (38., 43.)
            ]
        );
        let env2 = FrictionPreset::Table1Environment2.schedule();
        let names: Vec<&str> = env2.segments.iter().map(|s| s.friction.name()).collect();
        assert_eq!(
            names,
            ["coulomb", "stribeck", "lugre", "lugre", "stribeck", "lugre"]
        );
        assert_eq!(
            env2.switch_times().collect::<Vec<_>>(),
            [30., 60., 90., 120., 150.]
        );
        let case2 = FrictionPreset::Table4Case2.schedule();
        assert_eq!(case2.switch_times().collect::<Vec<_>>(), [100.0]);
        assert_eq!(case2.end, Some(200.0));
        assert!(
            matches!(case2.segments[1].friction, Friction::LuGre(l) if l.fc == 200.0 && l.fs == 205.0)
        );
    }

    #[test]
    fn boundary_convention_is_left_open_right_closed() {
        let s = FrictionPreset::Table1Environment1.schedule();
        assert_eq!(s.segment_index_at(0.0), 0);
        assert_eq!(s.segment_index_at(-1.0), 0);
        assert_eq!(s.segment_index_at(30.0), 0);
        assert_eq!(s.segment_index_at(30.0 + 1e-12), 1);
        assert_eq!(s.segment_index_at(60.0), 1);
        assert_eq!(s.segment_index_at(150.0), 4);
        assert_eq!(s.segment_index_at(150.5), 5);
        assert_eq!(s.segment_index_at(1e6), 5);
        assert_eq!(
            s.friction_at(45.0).steady_state_torque(1.0),
            LuGre::new(30.0, 35.0).steady_state_torque(1.0)
        );
    }

    #[test]
    fn validation_names_field_and_value() {
        let mut s = FrictionPreset::Table1Environment1.schedule();
        s.segments[2].start = 20.0;
        let e = s.validate("friction").unwrap_err();
        assert_eq!(
            e.to_string(),
            "friction.segments[2].start = 20: segment start times must increase strictly (previous start 30)"
        );
        let mut s = FrictionPreset::Table1Environment1.schedule();
        if let Friction::LuGre(l) = &mut s.segments[3].friction {
            l.fs = 10.0;
        }
        let e = s.validate("friction").unwrap_err().to_string();
        assert!(e.contains("friction.segments[3].fs = 10"), "{e}");
        let mut s = FrictionPreset::Table1Environment1.schedule();
        s.segments[0].start = 1.0;
        let e = s.validate("friction").unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.value.as_str(), e.reason.as_str()),
            (
                "friction.segments[0].start",
                "1",
                "the first segment must start at 0"
            )
        );
        s.segments.clear();
        assert_eq!(
            s.validate("friction").unwrap_err().to_string(),
            "friction: a friction schedule needs at least one segment"
        );
        let mut s = FrictionPreset::Table4Case1.schedule();
        s.end = Some(50.0);
        assert_eq!(
            s.validate("friction").unwrap_err().to_string(),
            "friction.end = 50: must be after the last segment start 100"
        );
        s.end = Some(f64::NAN);
        assert_eq!(
            s.validate("friction").unwrap_err().to_string(),
            "friction.end = NaN: must be a finite number"
        );
    }
}
