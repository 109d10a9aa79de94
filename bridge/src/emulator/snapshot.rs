//! What the emulator has done: the counters and event times that the Modbus service and the
//! physics thread update, read by tests and the final report.

use serde::Serialize;

/// What the emulator has done, for tests and the final report.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EmulatorSnapshot {
    /// Emulated time [s].
    pub t: f64,
    /// True angle δ_f [rad].
    pub angle: f64,
    /// Last reading written to the sensor register [rad] (noisy, clamped, before quantisation).
    pub reading: f64,
    /// Torque applied to the model [N·m].
    pub applied_torque: f64,
    /// The drive's power stage.
    pub enabled: bool,
    /// Drive fault active.
    pub fault: bool,
    /// Model steps.
    pub steps: u64,
    /// Steps that started later than one period after their due time.
    pub late_steps: u64,
    /// Requests served.
    pub requests: u64,
    /// Exceptions answered (injected or genuine).
    pub exceptions: u64,
    /// Requests left unanswered (silence).
    pub unanswered: u64,
    /// Times the bridge enabled the drive (rising edges seen by the model).
    pub enables: u64,
    /// Wall time since the emulator started [s] (monotonic clock), when the snapshot was taken.
    pub wall_s: f64,
    /// Wall time [s] of the last write after which the drive was commanded a non-zero torque
    /// (enable coil on and set-point ≠ 0). None: never.
    pub last_torque_command_s: Option<f64>,
    /// Wall time [s] of the write that made the commanded torque zero (set-point 0 or enable
    /// off) after it was non-zero; None while it is non-zero. With the kill time of a
    /// controller, this gives the watchdog's firing time as the drive sees it.
    pub torque_zero_since_s: Option<f64>,
    /// Wall time [s] of the write that switched the enable coil off after it was on; None while
    /// it is on.
    pub disabled_since_s: Option<f64>,
}
