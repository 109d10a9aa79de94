//! One bridge period over real (or emulated) hardware, independent of the bus: read and
//! condition the angle, apply the envelope, drive the drive. The node module moves messages
//! between this and the bus; tests drive it directly.
//!
//! Per period, in this order: [`Rig::sample`] (read δ_f, Kalman filter, timestamp) → the caller
//! publishes the sample and feeds commands and control messages to the envelope →
//! [`Rig::apply`] (poll the drive's status every `status_poll_every` periods, step the
//! envelope, write enable changes and the torque set-point).
//!
//! Hardware errors: a failed angle read gives no angle for the period (the envelope then
//! outputs zero torque) and a `Fault` sample. `drive_error_limit` consecutive failed drive
//! transactions are treated as a drive fault (the envelope latches `DriveFault`; an explicit
//! `Enable` after the link recovers re-arms) — a drive we cannot talk to is not under control,
//! and real drives stop on their own communication timeout.

use sbw_config::at_least;
use sbw_schemas::{ControlCommand, SensorStatus};
use serde::{Deserialize, Serialize};

use crate::envelope::{EnvelopeOutput, EnvelopeState, SafetyConfig, SafetyEnvelope};
use crate::error::ConfigError;
use crate::hw::{AngleSensor, Drive, HwError};
use crate::kalman::{AngleFilter, KalmanConfig};

/// Rig-level settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Safety envelope (its `period_s` is the bridge period).
    #[serde(default)]
    pub safety: SafetyConfig,
    /// Angle conditioning (Section 6 Kalman filter).
    #[serde(default)]
    pub kalman: KalmanConfig,
    /// Read the drive status every this many periods (polling rate). Default 10.
    #[serde(default = "ten")]
    pub status_poll_every: u32,
    /// Consecutive failed drive transactions that count as a drive fault. Default 3.
    #[serde(default = "three")]
    pub drive_error_limit: u32,
}

fn ten() -> u32 {
    10
}

fn three() -> u32 {
    3
}

impl Default for RigConfig {
    fn default() -> Self {
        Self {
            safety: SafetyConfig::default(),
            kalman: KalmanConfig::default(),
            status_poll_every: 10,
            drive_error_limit: 3,
        }
    }
}

impl RigConfig {
    /// Validates every part.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        self.safety.validate(&format!("{field}.safety"))?;
        self.kalman.validate(&format!("{field}.kalman"))?;
        at_least(
            &format!("{field}.status_poll_every"),
            self.status_poll_every,
            1,
        )?;
        at_least(
            &format!("{field}.drive_error_limit"),
            self.drive_error_limit,
            1,
        )?;
        Ok(())
    }
}

/// One conditioned angle reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleSample {
    /// Filtered δ_f [rad]; the last good value when the read failed.
    pub angle: f64,
    /// Raw reading, when the read succeeded.
    pub raw: Option<f64>,
    /// Ok, or Fault when the read failed.
    pub status: SensorStatus,
    /// When the read completed [ns, caller's monotonic clock].
    pub t_ns: u64,
}

/// Hardware error counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct HwCounters {
    /// Failed angle reads.
    pub sensor_errors: u64,
    /// Failed drive transactions.
    pub drive_errors: u64,
    /// Of those, Modbus exceptions.
    pub exceptions: u64,
    /// Of those, timeouts.
    pub timeouts: u64,
    /// Drive-link losses escalated to a drive fault.
    pub drive_link_faults: u64,
}

/// The bridge over one drive and one sensor.
#[derive(Debug)]
pub struct Rig<D: Drive, S: AngleSensor> {
    config: RigConfig,
    drive: D,
    sensor: S,
    envelope: SafetyEnvelope,
    filter: AngleFilter,
    last_angle: Option<f64>,
    /// What we last told the drive: None before the first write.
    drive_enabled: Option<bool>,
    period: u64,
    consecutive_drive_errors: u32,
    link_fault: bool,
    counters: HwCounters,
    last_error: Option<HwError>,
}

impl<D: Drive, S: AngleSensor> Rig<D, S> {
    /// A disabled rig.
    pub fn new(config: RigConfig, drive: D, sensor: S) -> Result<Self, ConfigError> {
        config.validate("rig")?;
        Ok(Self {
            envelope: SafetyEnvelope::new(config.safety)?,
            filter: AngleFilter::new(config.kalman)?,
            config,
            drive,
            sensor,
            last_angle: None,
            drive_enabled: None,
            period: 0,
            consecutive_drive_errors: 0,
            link_fault: false,
            counters: HwCounters::default(),
            last_error: None,
        })
    }

    /// The envelope (feed it commands and control messages).
    pub fn envelope(&self) -> &SafetyEnvelope {
        &self.envelope
    }

    /// The envelope, mutably.
    pub fn envelope_mut(&mut self) -> &mut SafetyEnvelope {
        &mut self.envelope
    }

    /// Hardware error counts.
    pub fn hw_counters(&self) -> &HwCounters {
        &self.counters
    }

    /// The last hardware error, if any.
    pub fn last_error(&self) -> Option<&HwError> {
        self.last_error.as_ref()
    }

    /// The drive backend.
    pub fn drive(&self) -> &D {
        &self.drive
    }

    /// The sensor backend.
    pub fn sensor(&self) -> &S {
        &self.sensor
    }

    fn note(&mut self, e: HwError) {
        match e {
            HwError::Exception { .. } => self.counters.exceptions += 1,
            HwError::Timeout { .. } => self.counters.timeouts += 1,
            _ => {}
        }
        self.last_error = Some(e);
    }

    /// Reads and conditions the angle. `now_ns` is taken after the read by the caller's clock
    /// function, so the timestamp is the read's completion.
    pub fn sample(&mut self, clock: impl Fn() -> u64) -> AngleSample {
        match self.sensor.read_angle() {
            Ok(raw) if raw.is_finite() => {
                let t_ns = clock();
                let angle = self.filter.step(raw);
                self.last_angle = Some(angle);
                AngleSample {
                    angle,
                    raw: Some(raw),
                    status: SensorStatus::Ok,
                    t_ns,
                }
            }
            r => {
                let t_ns = clock();
                self.counters.sensor_errors += 1;
                if let Err(e) = r {
                    self.note(e);
                }
                self.last_angle = None;
                AngleSample {
                    angle: self.filter.estimate() * self.config.kalman.c,
                    raw: None,
                    status: SensorStatus::Fault,
                    t_ns,
                }
            }
        }
    }

    fn drive_result(&mut self, r: Result<(), HwError>) {
        match r {
            Ok(()) => self.consecutive_drive_errors = 0,
            Err(e) => {
                self.counters.drive_errors += 1;
                self.consecutive_drive_errors += 1;
                self.note(e);
            }
        }
    }

    /// Steps the envelope at `now_ns` with the last sample's angle and writes the drive.
    pub fn apply(&mut self, now_ns: u64) -> EnvelopeOutput {
        if self
            .period
            .is_multiple_of(self.config.status_poll_every as u64)
        {
            match self.drive.read_status() {
                Ok(s) => {
                    self.consecutive_drive_errors = 0;
                    if !self.link_fault {
                        self.envelope.on_drive_fault(s.fault);
                    }
                }
                Err(e) => {
                    self.counters.drive_errors += 1;
                    self.consecutive_drive_errors += 1;
                    self.note(e);
                }
            }
        }
        self.period += 1;
        if self.consecutive_drive_errors >= self.config.drive_error_limit && !self.link_fault {
            self.link_fault = true;
            self.counters.drive_link_faults += 1;
            self.envelope.on_drive_fault(true);
        } else if self.link_fault && self.consecutive_drive_errors == 0 {
            // Link back: the fault flag drops, the latch stays until Enable.
            self.link_fault = false;
            self.envelope.on_drive_fault(false);
        }
        let out = self.envelope.step(now_ns, self.last_angle);
        if self.drive_enabled != Some(out.drive_enable) {
            if out.drive_enable {
                let r = self.drive.reset_fault();
                self.drive_result(r);
            }
            // Zero the set-point before the power stage changes state either way.
            let r = self.drive.write_torque(0.0);
            self.drive_result(r);
            let r = self.drive.set_enabled(out.drive_enable);
            let ok = r.is_ok();
            self.drive_result(r);
            if ok {
                self.drive_enabled = Some(out.drive_enable);
            }
        }
        if self.drive_enabled == Some(true) || out.torque != 0.0 {
            let r = self.drive.write_torque(out.torque);
            self.drive_result(r);
        }
        out
    }

    /// An operator or launcher command. `Enable` while a drive fault is latched first asks the
    /// drive to reset it and re-reads its status, so one `Enable` suffices once the cause is
    /// gone; the envelope still refuses when the drive keeps reporting the fault.
    pub fn on_control(&mut self, command: ControlCommand, now_ns: u64) {
        if command == ControlCommand::Enable && self.envelope.state() == EnvelopeState::DriveFault {
            let r = self.drive.reset_fault();
            self.drive_result(r);
            match self.drive.read_status() {
                Ok(s) => {
                    self.consecutive_drive_errors = 0;
                    self.link_fault = false;
                    self.envelope.on_drive_fault(s.fault);
                }
                Err(e) => {
                    self.counters.drive_errors += 1;
                    self.note(e);
                }
            }
        }
        self.envelope.on_control(command, now_ns);
    }

    /// Safe state now (zero torque, drive disabled), best effort: for shutdown.
    pub fn shutdown(&mut self) {
        let _ = self.drive.write_torque(0.0);
        let _ = self.drive.set_enabled(false);
        self.drive_enabled = Some(false);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::DriveStatus;
    use sbw_schemas::{ActuatorCommand, CommandMode};

    #[derive(Debug, Default)]
    struct FakeDrive {
        enabled: bool,
        torque: f64,
        fault: bool,
        fail: bool,
        writes: Vec<(bool, f64)>,
    }

    impl Drive for FakeDrive {
        fn set_enabled(&mut self, on: bool) -> Result<(), HwError> {
            if self.fail {
                return Err(HwError::Timeout {
                    op: "write_enable",
                    timeout_ms: 1,
                });
            }
            self.enabled = on;
            Ok(())
        }
        fn write_torque(&mut self, torque: f64) -> Result<(), HwError> {
            if self.fail {
                return Err(HwError::Timeout {
                    op: "write_torque",
                    timeout_ms: 1,
                });
            }
            self.torque = torque;
            self.writes.push((self.enabled, torque));
            Ok(())
        }
        fn read_status(&mut self) -> Result<DriveStatus, HwError> {
            if self.fail {
                return Err(HwError::Timeout {
                    op: "read_status",
                    timeout_ms: 1,
                });
            }
            Ok(DriveStatus {
                fault: self.fault,
                ..DriveStatus::default()
            })
        }
        fn reset_fault(&mut self) -> Result<(), HwError> {
            Ok(())
        }
    }

    #[derive(Debug, Default)]
    struct FakeSensor {
        angle: f64,
        fail: bool,
    }

    impl AngleSensor for FakeSensor {
        fn read_angle(&mut self) -> Result<f64, HwError> {
            if self.fail {
                Err(HwError::Exception {
                    op: "read_angle",
                    code: 4,
                    name: "ServerDeviceFailure".into(),
                })
            } else {
                Ok(self.angle)
            }
        }
    }

    const MS: u64 = 1_000_000;

    fn rig() -> Rig<FakeDrive, FakeSensor> {
        let cfg = RigConfig {
            kalman: KalmanConfig {
                enabled: false,
                ..KalmanConfig::default()
            },
            status_poll_every: 1,
            ..RigConfig::default()
        };
        Rig::new(cfg, FakeDrive::default(), FakeSensor::default()).unwrap()
    }

    #[test]
    fn disabled_until_enable_then_torque_reaches_the_drive() {
        let mut r = rig();
        r.sample(|| 0);
        let out = r.apply(MS);
        assert!(!out.drive_enable && !r.drive().enabled);
        r.envelope_mut().on_control(ControlCommand::Enable, MS);
        let c = ActuatorCommand {
            torque: 12.0,
            mode: CommandMode::Run,
            answers: 0,
        };
        r.envelope_mut().on_command(&c, 0, MS).unwrap();
        r.sample(|| 2 * MS);
        let out = r.apply(2 * MS);
        assert!(out.drive_enable && r.drive().enabled);
        assert_eq!(r.drive().torque, 12.0);
        // The set-point was zeroed before the enable.
        assert_eq!(r.drive().writes[r.drive().writes.len() - 2], (false, 0.0));
    }

    #[test]
    fn drive_fault_disables_and_sensor_failure_zeroes_torque() {
        let mut r = rig();
        r.envelope_mut().on_control(ControlCommand::Enable, 0);
        let c = ActuatorCommand {
            torque: 12.0,
            mode: CommandMode::Run,
            answers: 0,
        };
        r.envelope_mut().on_command(&c, 0, 0).unwrap();
        r.sensor.fail = true;
        let s = r.sample(|| MS);
        assert_eq!(s.status, SensorStatus::Fault);
        assert_eq!(r.apply(MS).torque, 0.0);
        r.sensor.fail = false;
        r.sample(|| 2 * MS);
        assert_eq!(r.apply(2 * MS).torque, 12.0);
        r.drive.fault = true;
        r.sample(|| 3 * MS);
        let out = r.apply(3 * MS);
        assert_eq!(out.state, EnvelopeState::DriveFault);
        assert!(!r.drive().enabled && r.drive().torque == 0.0);
        assert_eq!(r.hw_counters().sensor_errors, 1);
        assert_eq!(r.hw_counters().exceptions, 1);
    }

    #[test]
    fn lost_drive_link_becomes_a_drive_fault_and_needs_enable() {
        let mut r = rig();
        r.envelope_mut().on_control(ControlCommand::Enable, 0);
        r.sample(|| 0);
        r.apply(0);
        r.drive.fail = true;
        let mut t = 0;
        while r.envelope().state() != EnvelopeState::DriveFault {
            t += MS;
            r.sample(|| t);
            r.apply(t);
            assert!(t < 10 * MS);
        }
        assert_eq!(r.hw_counters().drive_link_faults, 1);
        r.drive.fail = false;
        t += MS;
        r.apply(t);
        assert_eq!(r.envelope().state(), EnvelopeState::DriveFault);
        r.envelope_mut().on_control(ControlCommand::Enable, t);
        t += MS;
        assert!(r.apply(t).drive_enable);
    }

    #[test]
    fn config_validation_names_fields() {
        let bad = RigConfig {
            status_poll_every: 0,
            ..RigConfig::default()
        };
        assert!(
            bad.validate("rig")
                .unwrap_err()
                .to_string()
                .contains("rig.status_poll_every")
        );
        let bad = RigConfig {
            kalman: KalmanConfig {
                r: -1.0,
                ..KalmanConfig::default()
            },
            ..RigConfig::default()
        };
        assert!(
            bad.validate("rig")
                .unwrap_err()
                .to_string()
                .contains("rig.kalman.r")
        );
    }
}
