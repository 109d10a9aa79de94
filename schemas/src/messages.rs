//! The message bodies, one type per [`Signal`]. Field order is the postcard wire order: never
//! reorder fields without bumping [`SCHEMA_VERSION`] (golden vectors guard this).

use serde::{Deserialize, Serialize};

use crate::theta::{THETA_CAPACITY, Theta};
use crate::topic::Signal;

/// Version of the body layouts. Bump it whenever any message's fields change.
/// History: 1 first layout; 2 added `SensorSample::friction_torque`, `NodeStatus::timeouts` and
/// `NodeStatus::interventions`; 3 added `E2eCounters::foreign` (source pinning).
pub const SCHEMA_VERSION: u8 = 3;

/// A message body that travels on one kind of topic.
pub trait Message: Serialize + for<'de> Deserialize<'de> + Clone + core::fmt::Debug {
    /// The signal (and hence data id) of the topics carrying this message.
    const SIGNAL: Signal;
    /// Upper bound of the postcard-encoded body length in bytes (worst-case varints).
    const MAX_BODY_LEN: usize;
    /// Semantic check run after decoding: values that must be finite are finite. A frame that
    /// fails it is classified CORRUPT, since the receiver cannot tell a broken publisher from
    /// corruption that slipped past the CRC.
    fn validate(&self) -> Result<(), InvalidValue> {
        Ok(())
    }
}

/// A field held a value its message does not allow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("field {field} is not finite")]
pub struct InvalidValue {
    /// Name of the field.
    pub field: &'static str,
}

fn finite(field: &'static str, v: f64) -> Result<(), InvalidValue> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(InvalidValue { field })
    }
}

// Worst-case postcard sizes of the primitive parts.
const F64: usize = 8;
const OPT_F64: usize = 1 + F64;
const U32: usize = 5;
const U64: usize = 10;
const ENUM: usize = 1; // every enum here has fewer than 128 variants

/// Health of the sensor chain as reported by the rig side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SensorStatus {
    /// Values are valid. Wire: 0.
    #[default]
    Ok,
    /// Values are usable but of reduced quality (e.g. a redundant channel lost). Wire: 1.
    Degraded,
    /// Values must not be used. Wire: 2.
    Fault,
}

/// `sbw/<rig>/sensor`: one sample of the rig, published every Ts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct SensorSample {
    /// δ_f: front-wheel steering angle [rad] (the measured output y of Eq. 19).
    pub steering_angle: f64,
    /// θ_sm: steering-motor angle [rad], if the rig measures it.
    pub motor_angle: Option<f64>,
    /// Steering-motor angular velocity [rad/s], if the rig measures it (the paper's controller
    /// does not use it: the observer of Eq. 22 estimates the rate).
    pub motor_velocity: Option<f64>,
    /// Health of the sensor chain.
    pub status: SensorStatus,
    /// τ_f: the true friction torque [N·m], published by the **simulated** plant only (for
    /// controllers that are given the friction, e.g. NASTSM's friction-from-input reading of
    /// Eq. 46); real rigs send `None`.
    pub friction_torque: Option<f64>,
}

impl Message for SensorSample {
    const SIGNAL: Signal = Signal::Sensor;
    const MAX_BODY_LEN: usize = F64 + OPT_F64 + OPT_F64 + ENUM + OPT_F64;
    fn validate(&self) -> Result<(), InvalidValue> {
        finite("steering_angle", self.steering_angle)?;
        if let Some(v) = self.motor_angle {
            finite("motor_angle", v)?;
        }
        if let Some(v) = self.motor_velocity {
            finite("motor_velocity", v)?;
        }
        if let Some(v) = self.friction_torque {
            finite("friction_torque", v)?;
        }
        Ok(())
    }
}

/// What the rig side must do with an [`ActuatorCommand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CommandMode {
    /// Apply `torque`. Wire: 0.
    #[default]
    Run,
    /// Bring the actuator to its safe state (zero torque, brake if any). Wire: 1.
    SafeStop,
    /// Power stage off. Wire: 2.
    Disable,
}

/// `sbw/<rig>/command`: the controller's answer to one [`SensorSample`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ActuatorCommand {
    /// τ_sm: steering-motor torque command [N·m] (τ_sm = τ_c + τ_r, Eq. 35).
    pub torque: f64,
    /// What to do with it.
    pub mode: CommandMode,
    /// Header sequence counter of the [`SensorSample`] this command answers (lockstep key).
    pub answers: u32,
}

impl Message for ActuatorCommand {
    const SIGNAL: Signal = Signal::Command;
    const MAX_BODY_LEN: usize = F64 + ENUM + U32;
    fn validate(&self) -> Result<(), InvalidValue> {
        finite("torque", self.torque)
    }
}

/// `sbw/<rig>/reference`: the desired steering angle and its derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ReferenceSample {
    /// δ_d [rad].
    pub delta_d: f64,
    /// δ̇_d [rad/s].
    pub delta_d_dot: f64,
    /// δ̈_d [rad/s²] (enters τ_c, Eq. 26).
    pub delta_d_ddot: f64,
}

impl Message for ReferenceSample {
    const SIGNAL: Signal = Signal::Reference;
    const MAX_BODY_LEN: usize = 3 * F64;
    fn validate(&self) -> Result<(), InvalidValue> {
        finite("delta_d", self.delta_d)?;
        finite("delta_d_dot", self.delta_d_dot)?;
        finite("delta_d_ddot", self.delta_d_ddot)
    }
}

/// `sbw/<rig>/telemetry`: the controller's internal state after one step. Controllers without a
/// given state (PID, NASTSM, ...) send 0 there and an empty Θ. Not validated: a diverging
/// controller's non-finite values must still reach the recorder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ControllerTelemetry {
    /// Header sequence counter of the [`SensorSample`] this step consumed.
    pub answers: u32,
    /// e = δ_f − δ_d: tracking error [rad].
    pub e: f64,
    /// ỹ = e₁ − ê₁: observer output error [rad] (drives the observer, Eq. 22).
    pub y_tilde: f64,
    /// ê = [ê₁, ê₂]: observer states (angle error, angle-rate error), Eq. 22.
    pub e_hat: [f64; 2],
    /// τ_c: certainty-equivalent control torque [N·m], Eq. 26.
    pub tau_c: f64,
    /// τ_r: robust term [N·m], Eq. 35.
    pub tau_r: f64,
    /// τ_sm = τ_c + τ_r: commanded torque [N·m].
    pub tau_sm: f64,
    /// Θ: fuzzy consequent parameters, Eq. 16 (empty for a law without them: PID, NASTSM).
    /// A recording's column batch holds no column for an empty Θ, so a row read back without
    /// one has the empty Θ (postcard always carries the field).
    #[serde(default)]
    pub theta: Theta,
    /// ζ: Nussbaum argument.
    pub zeta: f64,
    /// ϖ̂: estimate of the modelling-error bound.
    pub varpi_hat: f64,
    /// σ: adaptive robust gain.
    pub sigma: f64,
    /// Time the control step took [ns] (saturates at u32::MAX ≈ 4.3 s).
    pub compute_time_ns: u32,
}

impl Message for ControllerTelemetry {
    const SIGNAL: Signal = Signal::Telemetry;
    const MAX_BODY_LEN: usize =
        U32 + F64 + F64 + 2 * F64 + 3 * F64 + (1 + THETA_CAPACITY * F64) + 3 * F64 + U32;
}

/// Role of a node in the process graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum NodeRole {
    /// Simulated plant (rig side). Wire: 0.
    #[default]
    Plant,
    /// Controller. Wire: 1.
    Controller,
    /// Recorder. Wire: 2.
    Recorder,
    /// Bridge to hardware (rig side). Wire: 3.
    Bridge,
    /// Launcher / supervisor. Wire: 4.
    Launcher,
    /// Anything else (tools, tests). Wire: 5.
    Other,
}

/// Life-cycle state of a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum NodeState {
    /// Setting up. Wire: 0.
    #[default]
    Starting,
    /// Subscribed and waiting for Start. Wire: 1.
    Ready,
    /// In the loop. Wire: 2.
    Running,
    /// In the loop with reduced function (missing inputs, faults). Wire: 3.
    Degraded,
    /// Holding the safe state. Wire: 4.
    SafeState,
    /// Shutting down. Wire: 5.
    Stopping,
    /// Done. Wire: 6.
    Stopped,
    /// Failed. Wire: 7.
    Fault,
}

/// Receiver-side end-to-end check counts (one [`crate::E2eStatus`] each, plus lost messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct E2eCounters {
    /// OK.
    pub ok: u64,
    /// REPEATED.
    pub repeated: u64,
    /// WRONG_SEQUENCE.
    pub wrong_sequence: u64,
    /// CORRUPT.
    pub corrupt: u64,
    /// STALE.
    pub stale: u64,
    /// WRONG_VERSION.
    pub wrong_version: u64,
    /// Messages missing between two OK ones (sum of counter gaps).
    pub lost: u64,
    /// FOREIGN: intact frames from a source the receiver is not pinned to (a second publisher
    /// on the topic, or one masquerading as a peer).
    pub foreign: u64,
}

impl E2eCounters {
    /// Field-wise sum (saturating), to aggregate several topics into one [`NodeStatus`].
    pub fn add(&mut self, other: &E2eCounters) {
        self.ok = self.ok.saturating_add(other.ok);
        self.repeated = self.repeated.saturating_add(other.repeated);
        self.wrong_sequence = self.wrong_sequence.saturating_add(other.wrong_sequence);
        self.corrupt = self.corrupt.saturating_add(other.corrupt);
        self.stale = self.stale.saturating_add(other.stale);
        self.wrong_version = self.wrong_version.saturating_add(other.wrong_version);
        self.lost = self.lost.saturating_add(other.lost);
        self.foreign = self.foreign.saturating_add(other.foreign);
    }

    /// Every message that was rejected (all but OK).
    pub fn rejected(&self) -> u64 {
        self.repeated
            .saturating_add(self.wrong_sequence)
            .saturating_add(self.corrupt)
            .saturating_add(self.stale)
            .saturating_add(self.wrong_version)
            .saturating_add(self.foreign)
    }
}

/// Interventions of a rig-side safety envelope (the bridge's): limit counters count
/// periods in which a rule changed the output, event counters count transitions. Zero for nodes
/// without an envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Interventions {
    /// Periods with |τ| clamped to the torque limit.
    pub torque_limited: u64,
    /// Periods with the torque step clamped to the slew limit.
    pub slew_limited: u64,
    /// Periods with torque towards a soft angle limit blocked.
    pub soft_limit_blocked: u64,
    /// Periods with zero torque because no angle was available.
    pub no_angle: u64,
    /// Watchdog first-stage firings (zero torque).
    pub watchdog_zero: u64,
    /// Watchdog second-stage firings (drive disabled).
    pub watchdog_disable: u64,
    /// E-stops received.
    pub estops: u64,
    /// Drive faults seen (rising edges).
    pub drive_faults: u64,
    /// `Enable` refused because the drive still reports a fault.
    pub enable_refused: u64,
    /// Commands rejected for a non-finite torque.
    pub rejected_non_finite: u64,
    /// Commands rejected as stale (answering a sample older than the allowed lag).
    pub rejected_stale: u64,
    /// Commands received while not armed (ignored).
    pub ignored_not_armed: u64,
    /// Safe-stop and disable commands from the controller.
    pub controller_safe_requests: u64,
}

impl Interventions {
    /// Sum of every counter (saturating), for a one-number status.
    pub fn total(&self) -> u64 {
        [
            self.torque_limited,
            self.slew_limited,
            self.soft_limit_blocked,
            self.no_angle,
            self.watchdog_zero,
            self.watchdog_disable,
            self.estops,
            self.drive_faults,
            self.enable_refused,
            self.rejected_non_finite,
            self.rejected_stale,
            self.ignored_not_armed,
            self.controller_safe_requests,
        ]
        .iter()
        .fold(0u64, |a, b| a.saturating_add(*b))
    }
}

/// `sbw/<rig>/status/<node>`: announcement and heartbeat of one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct NodeStatus {
    /// Role.
    pub role: NodeRole,
    /// State.
    pub state: NodeState,
    /// Heartbeat counter, incremented by one per status message of this node.
    pub heartbeat: u32,
    /// Monotonic time since the node started [ms].
    pub uptime_ms: u64,
    /// Messages this node published (all topics).
    pub published: u64,
    /// End-to-end check counts over every topic this node receives.
    pub e2e: E2eCounters,
    /// Loop periods whose deadline was missed (realtime) or that timed out waiting (lockstep).
    pub deadline_misses: u64,
    /// Commands that arrived after the period they were meant for.
    pub late: u64,
    /// Periods in which an input timed out and the node's timeout policy acted (controller: safe
    /// command after N missed samples; simulated plant: command-timeout policy).
    pub timeouts: u64,
    /// Safety-envelope interventions (bridge; zero elsewhere).
    pub interventions: Interventions,
}

impl Message for NodeStatus {
    const SIGNAL: Signal = Signal::Status;
    const MAX_BODY_LEN: usize =
        ENUM + ENUM + U32 + U64 + U64 + 8 * U64 + U64 + U64 + U64 + 13 * U64;
}

/// Commands on `sbw/<rig>/control`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ControlCommand {
    /// Start the loop. Wire: 0.
    #[default]
    Start,
    /// Stop the loop and exit. Wire: 1.
    Stop,
    /// Enable the actuator. Wire: 2.
    Enable,
    /// Disable the actuator. Wire: 3.
    Disable,
    /// Emergency stop: safe state now. Wire: 4.
    EStop,
}

/// `sbw/<rig>/control`: an operator or launcher command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Control {
    /// The command.
    pub command: ControlCommand,
    /// Source node id of the node it is meant for; `None`: every node.
    pub target: Option<u32>,
}

impl Message for Control {
    const SIGNAL: Signal = Signal::Control;
    const MAX_BODY_LEN: usize = ENUM + 1 + U32;
}

/// The largest [`Message::MAX_BODY_LEN`] of all messages.
pub const MAX_BODY_LEN: usize = max(
    max(
        max(SensorSample::MAX_BODY_LEN, ActuatorCommand::MAX_BODY_LEN),
        max(
            ReferenceSample::MAX_BODY_LEN,
            ControllerTelemetry::MAX_BODY_LEN,
        ),
    ),
    max(NodeStatus::MAX_BODY_LEN, Control::MAX_BODY_LEN),
);

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}
