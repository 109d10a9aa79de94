//! Interval type-2 fuzzy logic systems (Section 3 of the paper).
//!
//! - [`membership`]: type-1 membership functions ([`MembershipFunction`]) and IT2 sets
//!   ([`It2Set`] `{ upper, lower }`), with the LMF ≤ UMF policy ([`LowerPolicy`]).
//! - [`rule_base`]: t-norms ([`TNorm`]), zero-order TSK rule bases over n inputs
//!   ([`It2RuleBase`]) and the complete system y = ½Θᵀ(ξ_l + ξ_r) ([`TskFls`]).
//! - [`type_reduction`]: Karnik-Mendel, EKM and EIASC ([`TypeReducer`]), all exact, returning
//!   y_l, y_r, switch points L, R and the regressors ξ_l, ξ_r of Eq. 17.
//!
//! Construction validates and allocates; evaluation never allocates.

pub mod membership;
pub mod rule_base;
pub mod type_reduction;

pub use membership::{It2Set, LowerPolicy, MembershipFunction};
pub use rule_base::{
    FuzzyType, InputConfig, It2RuleBase, RuleBaseConfig, RuleLayout, TNorm, TskFls,
};
pub use type_reduction::{TypeReduced, TypeReducer, TypeReductionWorkspace};

/// Errors of fuzzy-system construction and evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FuzzyError {
    /// A parameter is out of range, or an IT2 set's lower membership exceeds its upper one
    /// (with [`LowerPolicy::Reject`]). The path is relative to the rule base's caller
    /// (`rule_base.inputs[0].sets[2].upper.sigma`).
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
