//! Interval type-2 fuzzy logic systems (Section 3 of the paper).
//!
//! - [`membership`]: type-1 membership functions ([`MembershipFunction`]) and IT2 sets
//!   ([`It2Set`] `{ upper, lower }`), with the LMF ≤ UMF policy ([`LowerPolicy`]).
//! - [`rule_base`]: t-norms ([`TNorm`]), zero-order TSK rule bases over n inputs
//!   ([`It2RuleBase`]) and the complete system y = ½Θᵀ(ξ_l + ξ_r) ([`TskFls`]).
//! - [`type_reduction`]: Karnik-Mendel, EKM and EIASC ([`TypeReducer`]), all exact, returning
//!   y_l, y_r, switch points L, R and the regressors ξ_l, ξ_r of Eq. 17.
//! - `error`: [`FuzzyError`], what all three refuse with.
//!
//! Construction validates and allocates; evaluation never allocates.

mod error;
mod lane_exp;
pub mod membership;
mod membership_lanes;
pub mod rule_base;
pub mod type_reduction;

pub use error::FuzzyError;
pub use membership::{It2Set, LowerPolicy, MembershipFunction};
pub use rule_base::{
    FuzzyType, InputConfig, It2RuleBase, RuleBaseConfig, RuleLayout, TNorm, TskFls,
};
pub use type_reduction::{TypeReduced, TypeReducer, TypeReductionWorkspace};
