//! Validation failures of a scenario: the dotted path of the field and the reason.

/// A validation failure inside a scenario: the dotted path of the field and the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Dotted path (`plant.params.eta`).
    pub field: String,
    /// What is wrong, including the value.
    pub message: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Pulls the field a library error message names: the first `backticked` word, else the text
/// before " = " (the two conventions of the plant and controller crates).
fn field_in_message(message: &str) -> Option<String> {
    if let Some(start) = message.find('`') {
        let rest = &message[start + 1..];
        if let Some(end) = rest.find('`') {
            return Some(rest[..end].to_owned());
        }
    }
    let (head, _) = message.split_once(" = ")?;
    let head = head.rsplit(' ').next()?;
    let ok = !head.is_empty()
        && head
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '[' | ']'));
    ok.then(|| head.trim_end_matches(':').to_owned())
}

/// A library error message (plant, controller crates) as a [`FieldError`] under `section`.
pub fn field_error_from_library(section: &str, message: String) -> FieldError {
    match field_in_message(&message) {
        Some(f) if !f.is_empty() => FieldError::new(format!("{section}.{f}"), message),
        _ => FieldError::new(section, message),
    }
}

pub fn check_finite(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("{field} = {v}: must be a finite number"),
        ))
    }
}

pub fn check_positive(field: &str, v: f64) -> Result<(), FieldError> {
    check_finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("{field} = {v}: must be > 0"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_names_are_found_in_library_messages() {
        assert_eq!(
            field_in_message("params.j_f = 0: must be positive").as_deref(),
            Some("params.j_f")
        );
        assert_eq!(
            field_in_message("metrics: `window_s` = 0 is invalid: must be > 0").as_deref(),
            Some("window_s")
        );
        assert_eq!(field_in_message("something odd"), None);
    }
}
