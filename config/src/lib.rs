//! Field validation for sbw configuration files (scenarios, plant, controllers, bridge).
//!
//! Every configuration check of the workspace reports the same thing: which field (as a dotted
//! TOML path, `plant.params.j_f`), the value as written, and why it was refused. A library
//! checks its own fields by their local names and a caller that embeds the section puts its
//! own path in front with [`FieldError::within`], so the path is built from structure, never
//! recovered from message text:
//!
//! ```
//! use sbw_config::{FieldError, positive};
//!
//! fn params(j_f: f64) -> Result<(), FieldError> {
//!     positive("j_f", j_f)?;
//!     Ok(())
//! }
//! let e = params(0.0).map_err(|e| e.within("params").within("plant")).unwrap_err();
//! assert_eq!(e.field, "plant.params.j_f");
//! assert_eq!(e.to_string(), "plant.params.j_f = 0: must be positive");
//! ```
//!
//! The checks are generic over [`Number`] (floats must also be finite) and return the checked
//! value. [`seconds`] turns a period or timeout into a [`Duration`] with an upper bound, so
//! `Duration` and `Instant` arithmetic downstream can never overflow on a value like `1e20`.
//!
//! No I/O; nothing here allocates unless a check fails.

use std::fmt;
use std::ops::RangeInclusive;
use std::time::Duration;

/// A configuration field that was refused: where, what was written, and why.
///
/// Displays as `"{field} = {value}: {reason}"`, or `"{field}: {reason}"` when the complaint is
/// not about one value (`value` is empty then).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}{}: {reason}", Assigned(value))]
pub struct FieldError {
    /// Dotted TOML path of the field: keys joined by `.`, array items as `[i]`
    /// (`plant.friction.segments[2].fs`). Empty only for the document itself.
    pub field: String,
    /// The value as written (`0`, `NaN`, `-1`, `"10.0.0.1:x"`); empty when the reason concerns
    /// the field as a whole (a missing choice, an inconsistent table).
    pub value: String,
    /// What the field must satisfy (`must be positive`).
    pub reason: String,
}

/// ` = value` when there is a value, nothing otherwise.
struct Assigned<'a>(&'a str);

impl fmt::Display for Assigned<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            Ok(())
        } else {
            write!(f, " = {}", self.0)
        }
    }
}

impl FieldError {
    /// `field = value: reason`.
    pub fn new(
        field: impl Into<String>,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// `field: reason`, for a complaint about the field as a whole rather than one value.
    pub fn without_value(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value: String::new(),
            reason: reason.into(),
        }
    }

    /// The same error one level down: `section` is put in front of the path
    /// (`plant` + `params.j_f` → `plant.params.j_f`; `segments` + `[2].fc` → `segments[2].fc`).
    /// An empty `section` changes nothing; an error about the document itself becomes one about
    /// `section`.
    #[must_use]
    pub fn within(mut self, section: &str) -> Self {
        if section.is_empty() {
            return self;
        }
        self.field = if self.field.is_empty() {
            section.to_owned()
        } else if self.field.starts_with('[') {
            format!("{section}{}", self.field)
        } else {
            format!("{section}.{}", self.field)
        };
        self
    }

    /// The whole message, as displayed (field, value and reason).
    pub fn message(&self) -> String {
        self.to_string()
    }
}

/// A number a field can hold. Integers are always finite.
pub trait Number: Copy + PartialOrd + fmt::Display {
    /// The zero of the type.
    const ZERO: Self;

    /// False for NaN and the infinities.
    fn is_finite(self) -> bool {
        true
    }

    /// The value as an error message shows it (as written, where the type allows).
    fn shown(self) -> String {
        self.to_string()
    }
}

/// `1e20` rather than `100000000000000000000`: very large and very small floats in exponent
/// form, the way a config file would write them.
fn shown_f64(v: f64) -> String {
    let a = v.abs();
    if a.is_finite() && a != 0.0 && !(1e-6..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

impl Number for f64 {
    const ZERO: Self = 0.0;
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn shown(self) -> String {
        shown_f64(self)
    }
}

impl Number for f32 {
    const ZERO: Self = 0.0;
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn shown(self) -> String {
        shown_f64(f64::from(self))
    }
}

macro_rules! integer_number {
    ($($t:ty),*) => {
        $(impl Number for $t {
            const ZERO: Self = 0;
        })*
    };
}
integer_number!(
    u8, u16, u32, u64, u128, usize, i8, i16, i32, i64, i128, isize
);

/// Ok when `ok`; otherwise `field = value: reason`. For conditions the named checks do not cover.
pub fn require(
    ok: bool,
    field: &str,
    value: impl fmt::Display,
    reason: impl Into<String>,
) -> Result<(), FieldError> {
    if ok {
        Ok(())
    } else {
        Err(FieldError::new(field, value, reason))
    }
}

/// `v` when it is finite (not NaN, not infinite).
pub fn finite<T: Number>(field: &str, v: T) -> Result<T, FieldError> {
    require(v.is_finite(), field, v.shown(), "must be a finite number")?;
    Ok(v)
}

/// `v` when it is finite and > 0.
pub fn positive<T: Number>(field: &str, v: T) -> Result<T, FieldError> {
    finite(field, v)?;
    require(v > T::ZERO, field, v.shown(), "must be positive")?;
    Ok(v)
}

/// `v` when it is finite and ≥ 0.
pub fn non_negative<T: Number>(field: &str, v: T) -> Result<T, FieldError> {
    finite(field, v)?;
    require(v >= T::ZERO, field, v.shown(), "must not be negative")?;
    Ok(v)
}

/// `v` when it is finite and ≥ `min`.
pub fn at_least<T: Number>(field: &str, v: T, min: T) -> Result<T, FieldError> {
    finite(field, v)?;
    require(
        v >= min,
        field,
        v.shown(),
        format!("must be at least {}", min.shown()),
    )?;
    Ok(v)
}

/// `v` when it is finite and ≤ `max`.
pub fn at_most<T: Number>(field: &str, v: T, max: T) -> Result<T, FieldError> {
    finite(field, v)?;
    require(
        v <= max,
        field,
        v.shown(),
        format!("must be at most {}", max.shown()),
    )?;
    Ok(v)
}

/// `v` when it is finite and inside the closed `range`.
pub fn in_range<T: Number>(field: &str, v: T, range: RangeInclusive<T>) -> Result<T, FieldError> {
    finite(field, v)?;
    let (lo, hi) = (*range.start(), *range.end());
    require(
        range.contains(&v),
        field,
        v.shown(),
        format!("must be in [{}, {}]", lo.shown(), hi.shown()),
    )?;
    Ok(v)
}

/// A duration of `v` seconds when `v` is finite, > 0 and ≤ `max_s`.
///
/// The bound is what makes the result safe to use: `Duration::from_secs_f64` panics beyond
/// about 1.8e19 s, and `Instant + Duration` panics long before that. A `max_s` too large for a
/// `Duration` is reported as an error rather than a panic.
pub fn seconds(field: &str, v: f64, max_s: f64) -> Result<Duration, FieldError> {
    positive(field, v)?;
    require(
        v <= max_s,
        field,
        v.shown(),
        format!("must be at most {} s", max_s.shown()),
    )?;
    Duration::try_from_secs_f64(v)
        .map_err(|e| FieldError::new(field, v.shown(), format!("is not a duration: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn display_with_and_without_a_value() {
        let e = FieldError::new("params.j_f", 0.0, "must be positive");
        assert_eq!(e.to_string(), "params.j_f = 0: must be positive");
        assert_eq!(e.message(), e.to_string());
        let e =
            FieldError::without_value("friction", "give exactly one of `preset` and `segments`");
        assert_eq!(
            e.to_string(),
            "friction: give exactly one of `preset` and `segments`"
        );
        assert_eq!(e.value, "");
    }

    #[test]
    fn within_prefixes_keys_and_indices() {
        let e = FieldError::new("params.j_f", 0, "x").within("plant");
        assert_eq!(e.field, "plant.params.j_f");
        let e = FieldError::new("[2].fc", 0, "x")
            .within("segments")
            .within("friction");
        assert_eq!(e.field, "friction.segments[2].fc");
        let e = FieldError::new("ts", 0, "x").within("");
        assert_eq!(e.field, "ts");
        let e = FieldError::without_value("", "empty document").within("reference");
        assert_eq!(e.to_string(), "reference: empty document");
    }

    #[test]
    fn checks_name_field_value_and_reason() {
        let e = finite("eta", f64::INFINITY).unwrap_err();
        assert_eq!(e.to_string(), "eta = inf: must be a finite number");
        let e = positive("ts", f64::NAN).unwrap_err();
        assert_eq!(e.to_string(), "ts = NaN: must be a finite number");
        let e = positive("ts", 0.0).unwrap_err();
        assert_eq!(e.to_string(), "ts = 0: must be positive");
        let e = positive("n", 0u32).unwrap_err();
        assert_eq!(e.to_string(), "n = 0: must be positive");
        let e = non_negative("b_sm", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "b_sm = -1: must not be negative");
        let e = at_least("substeps", 0u32, 1).unwrap_err();
        assert_eq!(e.to_string(), "substeps = 0: must be at least 1");
        let e = at_most("bits", 65u8, 64).unwrap_err();
        assert_eq!(e.to_string(), "bits = 65: must be at most 64");
        let e = in_range("p", 1.5, 0.0..=1.0).unwrap_err();
        assert_eq!(e.to_string(), "p = 1.5: must be in [0, 1]");
        let e = in_range("p", f64::NAN, 0.0..=1.0).unwrap_err();
        assert_eq!(e.reason, "must be a finite number");
        assert_eq!(positive("x", 2.5), Ok(2.5));
        assert_eq!(non_negative("x", 0.0), Ok(0.0));
        assert_eq!(at_least("x", -3i64, -3), Ok(-3));
        assert_eq!(in_range("x", 1.0, 0.0..=1.0), Ok(1.0));
        assert!(require(false, "kp", 0, "needs Kp > 0").is_err());
        assert!(require(true, "kp", 0, "needs Kp > 0").is_ok());
    }

    #[test]
    fn seconds_are_bounded_durations() {
        assert_eq!(seconds("period_s", 1e-3, 1.0), Ok(Duration::from_millis(1)));
        assert_eq!(seconds("period_s", 1.0, 1.0), Ok(Duration::from_secs(1)));
        let e = seconds("period_s", 1e20, 1.0).unwrap_err();
        assert_eq!(e.to_string(), "period_s = 1e20: must be at most 1 s");
        assert_eq!(
            seconds("t", 0.0, 1.0).unwrap_err().reason,
            "must be positive"
        );
        assert_eq!(
            seconds("t", -1.0, 1.0).unwrap_err().reason,
            "must be positive"
        );
        assert!(seconds("t", f64::NAN, 1.0).is_err());
        // A bound beyond what a Duration holds is an error, not a panic.
        let e = seconds("t", 1e20, f64::INFINITY).unwrap_err();
        assert!(e.reason.starts_with("is not a duration"), "{e}");
    }

    proptest! {
        /// `seconds` never panics: it accepts exactly the finite values in (0, max] and then
        /// returns that many seconds (to the nanosecond resolution of a Duration).
        #[test]
        fn seconds_never_panics(v in any::<f64>(), max in prop_oneof![Just(1.0), Just(3600.0), Just(f64::MAX), any::<f64>()]) {
            match seconds("t", v, max) {
                Ok(d) => {
                    prop_assert!(v.is_finite() && v > 0.0 && v <= max);
                    prop_assert!((d.as_secs_f64() - v).abs() <= 1e-9 * v.max(1.0));
                }
                Err(e) => {
                    prop_assert_eq!(e.field, "t");
                    prop_assert!(!(v.is_finite() && v > 0.0 && v <= max) || v > 1.8e19);
                }
            }
        }

        /// Nesting `within` twice is the same as once with the joined section, and the value
        /// and reason survive.
        #[test]
        fn within_composes(a in "[a-z_]{1,8}", b in "[a-z_]{1,8}", leaf in "[a-z_]{1,8}", i in 0usize..10) {
            let e = FieldError::new(format!("[{i}].{leaf}"), 1.5, "r");
            let once = e.clone().within(&format!("{a}.{b}"));
            let twice = e.within(&b).within(&a);
            prop_assert_eq!(&once, &twice);
            prop_assert_eq!(once.field, format!("{a}.{b}[{i}].{leaf}"));
            prop_assert_eq!(twice.to_string(), format!("{a}.{b}[{i}].{leaf} = 1.5: r"));
        }

        /// The checks agree with their definitions on every float.
        #[test]
        fn checks_match_their_definitions(v in any::<f64>(), lo in -1e3f64..1e3, w in 0.0f64..1e3) {
            prop_assert_eq!(finite("x", v).is_ok(), v.is_finite());
            prop_assert_eq!(positive("x", v).is_ok(), v.is_finite() && v > 0.0);
            prop_assert_eq!(non_negative("x", v).is_ok(), v.is_finite() && v >= 0.0);
            prop_assert_eq!(at_least("x", v, lo).is_ok(), v.is_finite() && v >= lo);
            prop_assert_eq!(at_most("x", v, lo).is_ok(), v.is_finite() && v <= lo);
            prop_assert_eq!(in_range("x", v, lo..=lo + w).is_ok(), v.is_finite() && v >= lo && v <= lo + w);
        }
    }
}
