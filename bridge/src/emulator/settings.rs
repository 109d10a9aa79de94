//! The emulator's settings: the real-time period, the servers, the emulated drive and sensor,
//! and the faults to inject.

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

use sbw_config::{finite, non_negative, positive, seconds};

use crate::envelope::MAX_PERIOD_S;
use crate::error::ConfigError;

/// Serial side of the emulator.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtuServerConfig {
    /// Serve on this existing serial device. Without it a pseudo-terminal pair is created.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// With a pseudo-terminal: make this path a symbolic link to its device, for the bridge's
    /// configuration (replaced if it exists, removed at stop).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pty_link: Option<String>,
    /// Baud rate (ignored by pseudo-terminals). Default 115200.
    #[serde(default = "default_baud")]
    pub baud: u32,
}

fn default_baud() -> u32 {
    115_200
}

/// Potentiometer and ADC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorEmulation {
    /// Standard deviation of the reading's Gaussian noise [rad] (wiper noise plus ADC noise).
    /// Default 0.002 rad.
    pub noise_std: f64,
    /// Seed of the noise stream. Default 0.
    pub seed: u64,
}

impl Default for SensorEmulation {
    fn default() -> Self {
        Self {
            noise_std: 0.002,
            seed: 0,
        }
    }
}

/// The emulated drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveEmulation {
    /// The drive's own torque limit [N·m]. Default 1000.
    pub max_torque: f64,
}

impl Default for DriveEmulation {
    fn default() -> Self {
        Self { max_torque: 1000.0 }
    }
}

/// Faults to inject.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultInjection {
    /// Answer every n-th request with an exception (0: never).
    pub exception_every: u64,
    /// The exception code (1 illegal function, 2 illegal address, 4 device failure, 6 busy…).
    /// Default 0 = 4 (server device failure).
    pub exception_code: u8,
    /// From this emulated time on [s], answer nothing at all.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub silent_after_s: Option<f64>,
    /// Delay every answer by this much [µs].
    pub answer_delay_us: u64,
    /// At this emulated time [s] the drive faults (power stage off until `fault_reset`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drive_fault_at_s: Option<f64>,
}

/// Everything but the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorSettings {
    /// Real-time step of the model [s], at most [`MAX_PERIOD_S`]. Default 1e-3.
    #[serde(default = "default_period")]
    pub period_s: f64,
    /// Modbus TCP listen address ("127.0.0.1:0" picks a free port). None: no TCP server.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp: Option<String>,
    /// Modbus RTU server. None: no RTU server.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtu: Option<RtuServerConfig>,
    /// Drive.
    #[serde(default)]
    pub drive: DriveEmulation,
    /// Sensor.
    #[serde(default)]
    pub sensor: SensorEmulation,
    /// Fault injection.
    #[serde(default)]
    pub faults: FaultInjection,
}

fn default_period() -> f64 {
    1e-3
}

impl Default for EmulatorSettings {
    fn default() -> Self {
        Self {
            period_s: default_period(),
            tcp: Some("127.0.0.1:1502".into()),
            rtu: None,
            drive: DriveEmulation::default(),
            sensor: SensorEmulation::default(),
            faults: FaultInjection::default(),
        }
    }
}

impl EmulatorSettings {
    /// Rejects a period that is not positive or over [`MAX_PERIOD_S`], bad addresses, negative
    /// noise.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        seconds(&format!("{field}.period_s"), self.period_s, MAX_PERIOD_S)?;
        if let Some(a) = &self.tcp {
            a.parse::<SocketAddr>().map_err(|e| {
                ConfigError::invalid(&format!("{field}.tcp"), format!("{a:?}"), e.to_string())
            })?;
        }
        if self.tcp.is_none() && self.rtu.is_none() {
            return Err(ConfigError::invalid(
                &format!("{field}.tcp"),
                "none",
                "give tcp, rtu or both",
            ));
        }
        positive(&format!("{field}.drive.max_torque"), self.drive.max_torque)?;
        non_negative(&format!("{field}.sensor.noise_std"), self.sensor.noise_std)?;
        if let Some(t) = self.faults.silent_after_s {
            finite(&format!("{field}.faults.silent_after_s"), t)?;
        }
        if let Some(t) = self.faults.drive_fault_at_s {
            finite(&format!("{field}.faults.drive_fault_at_s"), t)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_field() {
        EmulatorSettings::default().validate("emulator").unwrap();
        let err = |s: EmulatorSettings| s.validate("emulator").unwrap_err().to_string();
        for period_s in [0.0, -1.0, f64::NAN, 1e20] {
            let e = err(EmulatorSettings {
                period_s,
                ..EmulatorSettings::default()
            });
            let shown = sbw_config::Number::shown(period_s);
            assert!(
                e.starts_with(&format!("emulator.period_s = {shown}: ")),
                "{e}"
            );
        }
        let e = err(EmulatorSettings {
            tcp: Some("localhost:x".into()),
            ..EmulatorSettings::default()
        });
        assert!(e.starts_with("emulator.tcp = \"localhost:x\": "), "{e}");
        let e = err(EmulatorSettings {
            tcp: None,
            rtu: None,
            ..EmulatorSettings::default()
        });
        assert_eq!(e, "emulator.tcp = none: give tcp, rtu or both");
        let mut s = EmulatorSettings::default();
        s.sensor.noise_std = -0.1;
        assert_eq!(
            err(s),
            "emulator.sensor.noise_std = -0.1: must not be negative"
        );
        let mut s = EmulatorSettings::default();
        s.faults.drive_fault_at_s = Some(f64::INFINITY);
        assert_eq!(
            err(s),
            "emulator.faults.drive_fault_at_s = inf: must be a finite number"
        );
    }
}
