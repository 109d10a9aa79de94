//! The time tolerance the windowed and the step-response metrics share.

/// Tolerance (s), 1 ns, when comparing a sample time with a window boundary or a switching time,
/// so that the rounding of k·Ts does not move a sample that lies on one.
pub(super) const TIME_TOL: f64 = 1e-9;
