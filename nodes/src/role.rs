//! The roles `sbw node` runs and the exit statuses of a node.

/// The roles `sbw node` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The simulated plant (rig side): publishes SensorSample, applies ActuatorCommand.
    Plant,
    /// The control law: answers every SensorSample with an ActuatorCommand and telemetry.
    Controller,
    /// Writes every topic of the rig into an MCAP file (and CSV).
    Recorder,
    /// Republishes sensor frames on the command topic unchanged (`sbw bench` raw round trip).
    Echo,
    /// The rig side on a servo bench: sensor samples from and torque to the drive over Modbus,
    /// through the safety envelope (config: sbw_bridge::node::BridgeNodeConfig).
    Bridge,
    /// The emulated bench (no bus): Modbus server around the plant model (`sbw emulator`).
    Emulator,
}

impl Role {
    /// Name used in manifests and status topics.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Recorder => "recorder",
            Role::Echo => "echo",
            Role::Bridge => "bridge",
            Role::Emulator => "emulator",
        }
    }

    /// The wire role.
    pub fn wire(self) -> sbw_schemas::NodeRole {
        match self {
            Role::Plant => sbw_schemas::NodeRole::Plant,
            Role::Controller => sbw_schemas::NodeRole::Controller,
            Role::Recorder => sbw_schemas::NodeRole::Recorder,
            Role::Echo | Role::Emulator => sbw_schemas::NodeRole::Other,
            Role::Bridge => sbw_schemas::NodeRole::Bridge,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Exit status of a node that was stopped by a deadline it could not meet (lockstep: the
/// controller did not answer in time).
pub const EXIT_TIMEOUT: u8 = 3;
/// Exit status of a run that diverged (as `sbw sim`).
pub const EXIT_DIVERGED: u8 = 2;
