//! The error of fuzzy-system construction and evaluation, shared by the membership functions,
//! the rule bases and the type reducers.

/// Errors of fuzzy-system construction and evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FuzzyError {
    /// A parameter is out of range, or an IT2 set's lower membership exceeds its upper one
    /// (with [`LowerPolicy::Reject`](super::LowerPolicy::Reject)). The path is relative to the
    /// rule base's caller (`rule_base.inputs[0].sets[2].upper.sigma`).
    #[error(transparent)]
    Field(#[from] sbw_config::FieldError),
    /// Inconsistent rule-base structure.
    #[error("rule base: {0}")]
    Structure(String),
    /// A slice has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// Which slice.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An input value is NaN or infinite.
    #[error("input {input} = {value} is not finite")]
    NonFiniteInput {
        /// Index of the input.
        input: usize,
        /// The value.
        value: f64,
    },
    /// Invalid consequent or firing interval handed to a type reducer.
    #[error("rule {rule}: {what} (value {value})")]
    InvalidFiring {
        /// Rule index (original order).
        rule: usize,
        /// What is wrong.
        what: &'static str,
        /// The value.
        value: f64,
    },
}
