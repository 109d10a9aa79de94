//! The recorded messages: each wire message as one protobuf message (the Foxglove SDK's
//! `#[derive(Encode)]` writes its schema into the file), its fields named as on the wire plus a
//! `header` with the frame's source, sequence and times. Non-finite values are kept as they are
//! (protobuf doubles), so a recording holds exactly what crossed the bus.

use foxglove::Encode;
use sbw_schemas as wire;
use serde::{Deserialize, Serialize};

/// The header fields of every recorded message.
#[derive(Encode, Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordHeader {
    /// Source node id.
    pub source: u32,
    /// Sequence counter.
    pub sequence: u32,
    /// Simulation time (ns).
    pub sim_time_ns: u64,
    /// Publisher's monotonic time (ns).
    pub mono_time_ns: u64,
}

impl From<&wire::Header> for RecordHeader {
    fn from(h: &wire::Header) -> Self {
        Self {
            source: h.source,
            sequence: h.sequence,
            sim_time_ns: h.sim_time_ns,
            mono_time_ns: h.mono_time_ns,
        }
    }
}

/// A protobuf enum with the variants (and numbers) of a wire enum.
macro_rules! mirror_enum {
    ($name:ident { $($v:ident),+ $(,)? }) => {
        #[doc = concat!("`", stringify!($name), "` as recorded.")]
        #[derive(Encode, Clone, Copy, Debug, PartialEq, Eq)]
        #[allow(missing_docs)]
        pub enum $name { $($v),+ }

        impl From<wire::$name> for $name {
            fn from(w: wire::$name) -> Self {
                match w { $(wire::$name::$v => Self::$v),+ }
            }
        }
    };
}

mirror_enum!(SensorStatus {
    Ok,
    Degraded,
    Fault
});
mirror_enum!(CommandMode {
    Run,
    SafeStop,
    Disable
});
mirror_enum!(NodeRole {
    Plant,
    Controller,
    Recorder,
    Bridge,
    Launcher,
    Other
});
mirror_enum!(NodeState {
    Starting,
    Ready,
    Running,
    Degraded,
    SafeState,
    Stopping,
    Stopped,
    Fault
});
mirror_enum!(ControlCommand {
    Start,
    Stop,
    Enable,
    Disable,
    EStop
});

/// `sbw/<rig>/sensor` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct SensorSample {
    pub header: RecordHeader,
    pub steering_angle: f64,
    pub motor_angle: Option<f64>,
    pub motor_velocity: Option<f64>,
    pub status: SensorStatus,
    pub friction_torque: Option<f64>,
}

/// `sbw/<rig>/command` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct ActuatorCommand {
    pub header: RecordHeader,
    pub torque: f64,
    pub mode: CommandMode,
    pub answers: u32,
}

/// `sbw/<rig>/reference` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct ReferenceSample {
    pub header: RecordHeader,
    pub delta_d: f64,
    pub delta_d_dot: f64,
    pub delta_d_ddot: f64,
}

/// `sbw/<rig>/telemetry` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct ControllerTelemetry {
    pub header: RecordHeader,
    pub answers: u32,
    pub e: f64,
    pub y_tilde: f64,
    pub e_hat: [f64; 2],
    pub tau_c: f64,
    pub tau_r: f64,
    pub tau_sm: f64,
    /// Θ: the rule consequents (as many as the law has).
    pub theta: Vec<f64>,
    pub zeta: f64,
    pub varpi_hat: f64,
    pub sigma: f64,
    pub compute_time_ns: u32,
}

/// `sbw/<rig>/control` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct Control {
    pub header: RecordHeader,
    pub command: ControlCommand,
    pub target: Option<u32>,
}

/// End-to-end check counts as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Copy, Debug)]
pub struct E2eCounters {
    pub ok: u64,
    pub repeated: u64,
    pub wrong_sequence: u64,
    pub corrupt: u64,
    pub stale: u64,
    pub wrong_version: u64,
    pub lost: u64,
    pub foreign: u64,
}

/// Safety-envelope interventions as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Copy, Debug)]
pub struct Interventions {
    pub torque_limited: u64,
    pub slew_limited: u64,
    pub soft_limit_blocked: u64,
    pub no_angle: u64,
    pub watchdog_zero: u64,
    pub watchdog_disable: u64,
    pub estops: u64,
    pub drive_faults: u64,
    pub enable_refused: u64,
    pub rejected_non_finite: u64,
    pub rejected_stale: u64,
    pub ignored_not_armed: u64,
    pub controller_safe_requests: u64,
}

/// `sbw/<rig>/status/<node>` as recorded.
#[allow(missing_docs)]
#[derive(Encode, Clone, Debug)]
pub struct NodeStatus {
    pub header: RecordHeader,
    pub role: NodeRole,
    pub state: NodeState,
    pub heartbeat: u32,
    pub uptime_ms: u64,
    pub published: u64,
    pub e2e: E2eCounters,
    pub deadline_misses: u64,
    pub late: u64,
    pub timeouts: u64,
    pub interventions: Interventions,
}

/// A wire message and the protobuf message it is recorded as.
pub trait Record: wire::Message {
    /// The recorded form.
    type Recorded: Encode;
    /// The recorded form of `self` under `header`.
    fn record(&self, header: RecordHeader) -> Self::Recorded;
}

impl Record for wire::SensorSample {
    type Recorded = SensorSample;
    fn record(&self, header: RecordHeader) -> SensorSample {
        SensorSample {
            header,
            steering_angle: self.steering_angle,
            motor_angle: self.motor_angle,
            motor_velocity: self.motor_velocity,
            status: self.status.into(),
            friction_torque: self.friction_torque,
        }
    }
}

impl Record for wire::ActuatorCommand {
    type Recorded = ActuatorCommand;
    fn record(&self, header: RecordHeader) -> ActuatorCommand {
        ActuatorCommand {
            header,
            torque: self.torque,
            mode: self.mode.into(),
            answers: self.answers,
        }
    }
}

impl Record for wire::ReferenceSample {
    type Recorded = ReferenceSample;
    fn record(&self, header: RecordHeader) -> ReferenceSample {
        ReferenceSample {
            header,
            delta_d: self.delta_d,
            delta_d_dot: self.delta_d_dot,
            delta_d_ddot: self.delta_d_ddot,
        }
    }
}

impl Record for wire::ControllerTelemetry {
    type Recorded = ControllerTelemetry;
    fn record(&self, header: RecordHeader) -> ControllerTelemetry {
        ControllerTelemetry {
            header,
            answers: self.answers,
            e: self.e,
            y_tilde: self.y_tilde,
            e_hat: self.e_hat,
            tau_c: self.tau_c,
            tau_r: self.tau_r,
            tau_sm: self.tau_sm,
            theta: self.theta.as_slice().to_vec(),
            zeta: self.zeta,
            varpi_hat: self.varpi_hat,
            sigma: self.sigma,
            compute_time_ns: self.compute_time_ns,
        }
    }
}

impl Record for wire::Control {
    type Recorded = Control;
    fn record(&self, header: RecordHeader) -> Control {
        Control {
            header,
            command: self.command.into(),
            target: self.target,
        }
    }
}

impl From<&wire::E2eCounters> for E2eCounters {
    fn from(c: &wire::E2eCounters) -> Self {
        Self {
            ok: c.ok,
            repeated: c.repeated,
            wrong_sequence: c.wrong_sequence,
            corrupt: c.corrupt,
            stale: c.stale,
            wrong_version: c.wrong_version,
            lost: c.lost,
            foreign: c.foreign,
        }
    }
}

impl From<&wire::Interventions> for Interventions {
    fn from(i: &wire::Interventions) -> Self {
        Self {
            torque_limited: i.torque_limited,
            slew_limited: i.slew_limited,
            soft_limit_blocked: i.soft_limit_blocked,
            no_angle: i.no_angle,
            watchdog_zero: i.watchdog_zero,
            watchdog_disable: i.watchdog_disable,
            estops: i.estops,
            drive_faults: i.drive_faults,
            enable_refused: i.enable_refused,
            rejected_non_finite: i.rejected_non_finite,
            rejected_stale: i.rejected_stale,
            ignored_not_armed: i.ignored_not_armed,
            controller_safe_requests: i.controller_safe_requests,
        }
    }
}

impl Record for wire::NodeStatus {
    type Recorded = NodeStatus;
    fn record(&self, header: RecordHeader) -> NodeStatus {
        NodeStatus {
            header,
            role: self.role.into(),
            state: self.state.into(),
            heartbeat: self.heartbeat,
            uptime_ms: self.uptime_ms,
            published: self.published,
            e2e: (&self.e2e).into(),
            deadline_misses: self.deadline_misses,
            late: self.late,
            timeouts: self.timeouts,
            interventions: (&self.interventions).into(),
        }
    }
}
