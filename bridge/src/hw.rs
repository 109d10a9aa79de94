//! Hardware traits: the servo drive and the steering-angle sensor, as the bridge loop sees them.
//! Synchronous on purpose: the bridge loop is a plain realtime loop; a backend that talks an
//! async protocol (Modbus through tokio-modbus) blocks on it with a timeout.

use serde::Serialize;

/// What the drive reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DriveStatus {
    /// A fault is active (the drive's power stage is off or must be considered off).
    pub fault: bool,
    /// Power-stage enabled feedback, when the drive has one.
    pub enabled: Option<bool>,
    /// Numeric fault code, when the drive has one.
    pub fault_code: Option<f64>,
}

/// A failed hardware transaction.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HwError {
    /// The device answered with a Modbus exception.
    #[error("{op}: device answered with Modbus exception {code:#04x} ({name})")]
    Exception {
        /// Operation.
        op: &'static str,
        /// Exception code.
        code: u8,
        /// Its name.
        name: String,
    },
    /// No answer within the timeout.
    #[error("{op}: no answer within {timeout_ms} ms")]
    Timeout {
        /// Operation.
        op: &'static str,
        /// The timeout.
        timeout_ms: u64,
    },
    /// Connection or protocol failure (the backend reconnects on the next operation).
    #[error("{op}: {message}")]
    Transport {
        /// Operation.
        op: &'static str,
        /// What happened.
        message: String,
    },
    /// A value cannot be represented in its register.
    #[error("{op}: {message}")]
    OutOfRange {
        /// Operation.
        op: &'static str,
        /// What happened.
        message: String,
    },
}

impl HwError {
    /// Short class name, for counters.
    pub fn class(&self) -> &'static str {
        match self {
            HwError::Exception { .. } => "exception",
            HwError::Timeout { .. } => "timeout",
            HwError::Transport { .. } => "transport",
            HwError::OutOfRange { .. } => "out_of_range",
        }
    }
}

/// A servo drive in torque mode.
pub trait Drive {
    /// Switches the power stage on or off.
    fn set_enabled(&mut self, on: bool) -> Result<(), HwError>;
    /// Writes the torque set-point τ_sm [N·m].
    fn write_torque(&mut self, torque: f64) -> Result<(), HwError>;
    /// Reads fault and enable state.
    fn read_status(&mut self) -> Result<DriveStatus, HwError>;
    /// Asks the drive to clear a latched fault (no-op when it has no such register).
    fn reset_fault(&mut self) -> Result<(), HwError>;
}

/// A steering-angle sensor.
pub trait AngleSensor {
    /// Reads δ_f [rad].
    fn read_angle(&mut self) -> Result<f64, HwError>;
}

/// One device that is both the drive and the sensor (one Modbus unit, or one serial line with
/// one master): two handles on it, one for each role of [`crate::rig::Rig`].
#[derive(Debug)]
pub struct SharedDevice<T>(std::rc::Rc<std::cell::RefCell<T>>);

impl<T> SharedDevice<T> {
    /// Two handles on `device`.
    pub fn pair(device: T) -> (Self, Self) {
        let rc = std::rc::Rc::new(std::cell::RefCell::new(device));
        (Self(rc.clone()), Self(rc))
    }

    /// Runs `f` on the device.
    pub fn with<R>(&self, f: impl FnOnce(&T) -> R) -> R {
        f(&self.0.borrow())
    }
}

impl<T: Drive> Drive for SharedDevice<T> {
    fn set_enabled(&mut self, on: bool) -> Result<(), HwError> {
        self.0.borrow_mut().set_enabled(on)
    }
    fn write_torque(&mut self, torque: f64) -> Result<(), HwError> {
        self.0.borrow_mut().write_torque(torque)
    }
    fn read_status(&mut self) -> Result<DriveStatus, HwError> {
        self.0.borrow_mut().read_status()
    }
    fn reset_fault(&mut self) -> Result<(), HwError> {
        self.0.borrow_mut().reset_fault()
    }
}

impl<T: AngleSensor> AngleSensor for SharedDevice<T> {
    fn read_angle(&mut self) -> Result<f64, HwError> {
        self.0.borrow_mut().read_angle()
    }
}
