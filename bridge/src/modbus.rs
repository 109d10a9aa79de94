//! Modbus TCP and RTU backend (tokio-modbus; RTU over tokio-serial) for [`Drive`] and
//! [`AngleSensor`], laid out by a [`RegisterMap`].
//!
//! Each operation is one Modbus transaction, run to completion on a private current-thread
//! tokio runtime with a timeout, so the bridge loop stays a plain synchronous loop. After a
//! timeout or a transport error the connection is dropped and re-opened at the next operation
//! (a late answer on a kept connection would otherwise be taken for the next request's). Every
//! transaction's duration is recorded per operation in [`LatencyStats`].

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tokio_modbus::client::Context;
use tokio_modbus::prelude::{Reader, Writer};
use tokio_modbus::{ExceptionCode, Slave};

use sbw_config::{at_least, positive};

use crate::error::ConfigError;
use crate::hw::{AngleSensor, Drive, DriveStatus, HwError};
use crate::regmap::{FlagField, NumberField, RegisterKind, RegisterMap};
use sbw_stats::{LatencyStats, Timing};

/// Serial parity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parity {
    /// None (8N1 with one stop bit; Modbus RTU asks for two stop bits then, most devices accept one).
    #[default]
    None,
    /// Even (the Modbus RTU default).
    Even,
    /// Odd.
    Odd,
}

/// Where the device is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Endpoint {
    /// Modbus TCP.
    Tcp {
        /// host:port, e.g. "127.0.0.1:502".
        address: String,
    },
    /// Modbus RTU on a serial line (or a pseudo-terminal).
    Rtu {
        /// Device path, e.g. "/dev/ttyUSB0".
        path: String,
        /// Baud rate. Default 115200.
        #[serde(default = "default_baud")]
        baud: u32,
        /// Parity. Default none.
        #[serde(default)]
        parity: Parity,
        /// Stop bits (1 or 2). Default 1.
        #[serde(default = "one_u8")]
        stop_bits: u8,
    },
}

fn default_baud() -> u32 {
    115_200
}

fn one_u8() -> u8 {
    1
}

/// Connection parameters of one Modbus device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModbusConfig {
    /// Where.
    pub endpoint: Endpoint,
    /// Per-transaction timeout [ms]. Default 20.
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
    /// Transaction times kept for the percentiles. Default 65536.
    #[serde(default = "default_stats")]
    pub stats_capacity: usize,
}

fn default_timeout() -> u64 {
    20
}

fn default_stats() -> usize {
    65_536
}

impl ModbusConfig {
    /// Rejects an unparsable TCP address, a zero baud rate or timeout, bad stop bits.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        match &self.endpoint {
            Endpoint::Tcp { address } => {
                address.parse::<SocketAddr>().map_err(|e| {
                    ConfigError::invalid(
                        &format!("{field}.endpoint.address"),
                        format!("{address:?}"),
                        e.to_string(),
                    )
                })?;
            }
            Endpoint::Rtu {
                path,
                baud,
                stop_bits,
                ..
            } => {
                if path.is_empty() {
                    return Err(ConfigError::invalid(
                        &format!("{field}.endpoint.path"),
                        "\"\"",
                        "must not be empty",
                    ));
                }
                positive(&format!("{field}.endpoint.baud"), *baud)?;
                if !matches!(stop_bits, 1 | 2) {
                    return Err(ConfigError::invalid(
                        &format!("{field}.endpoint.stop_bits"),
                        stop_bits,
                        "must be 1 or 2",
                    ));
                }
            }
        }
        at_least(&format!("{field}.timeout_ms"), self.timeout_ms, 1)?;
        Ok(())
    }
}

/// Operations, for the per-operation statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    ReadAngle,
    WriteTorque,
    ReadStatus,
    WriteEnable,
}

impl Op {
    fn name(self) -> &'static str {
        match self {
            Op::ReadAngle => "read_angle",
            Op::WriteTorque => "write_torque",
            Op::ReadStatus => "read_status",
            Op::WriteEnable => "write_enable",
        }
    }
}

/// Transaction statistics of a [`ModbusDevice`].
#[derive(Debug, Clone, Default, Serialize)]
pub struct ModbusStats {
    /// Angle reads.
    pub read_angle: Timing,
    /// Torque writes.
    pub write_torque: Timing,
    /// Status reads (may be several transactions each).
    pub read_status: Timing,
    /// Enable/disable/reset writes.
    pub write_enable: Timing,
    /// Exceptions received.
    pub exceptions: u64,
    /// Timeouts.
    pub timeouts: u64,
    /// Transport errors.
    pub transport_errors: u64,
    /// Connections opened (1 + reconnects).
    pub connects: u64,
}

/// One Modbus device (drive, sensor, or both on one unit).
pub struct ModbusDevice {
    config: ModbusConfig,
    map: RegisterMap,
    rt: tokio::runtime::Runtime,
    ctx: Option<Context>,
    stats: [LatencyStats; 4],
    exceptions: u64,
    timeouts: u64,
    transport_errors: u64,
    connects: u64,
}

impl std::fmt::Debug for ModbusDevice {
    // tokio-modbus's client context has no Debug.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModbusDevice")
            .field("config", &self.config)
            .field("map", &self.map)
            .field("connected", &self.ctx.is_some())
            .field("connects", &self.connects)
            .finish_non_exhaustive()
    }
}

fn exception_name(e: ExceptionCode) -> String {
    format!("{e:?}")
}

impl ModbusDevice {
    /// Validates the configuration and the map and builds the runtime; connects lazily at the
    /// first operation (so a bridge can start before its device and report the failure).
    pub fn new(config: ModbusConfig, map: RegisterMap) -> Result<Self, ConfigError> {
        config.validate("modbus")?;
        map.validate("register_map")?;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| ConfigError::invalid("modbus", "runtime", e.to_string()))?;
        let cap = config.stats_capacity;
        Ok(Self {
            config,
            map,
            rt,
            ctx: None,
            stats: [
                LatencyStats::new(cap),
                LatencyStats::new(cap),
                LatencyStats::new(cap),
                LatencyStats::new(cap),
            ],
            exceptions: 0,
            timeouts: 0,
            transport_errors: 0,
            connects: 0,
        })
    }

    /// The register map.
    pub fn map(&self) -> &RegisterMap {
        &self.map
    }

    /// Transaction statistics so far.
    pub fn stats(&self) -> ModbusStats {
        ModbusStats {
            read_angle: self.stats[0].summary(),
            write_torque: self.stats[1].summary(),
            read_status: self.stats[2].summary(),
            write_enable: self.stats[3].summary(),
            exceptions: self.exceptions,
            timeouts: self.timeouts,
            transport_errors: self.transport_errors,
            connects: self.connects,
        }
    }

    /// Opens the connection now (otherwise done by the first operation).
    pub fn connect(&mut self) -> Result<(), HwError> {
        if self.ctx.is_none() {
            let timeout = Duration::from_millis(self.config.timeout_ms.max(1000));
            let slave = Slave(self.map.unit_id);
            let endpoint = self.config.endpoint.clone();
            let ctx = self.rt.block_on(async move {
                tokio::time::timeout(timeout, open(&endpoint, slave)).await
            });
            let ctx = match ctx {
                Err(_) => {
                    self.timeouts += 1;
                    return Err(HwError::Timeout {
                        op: "connect",
                        timeout_ms: timeout.as_millis() as u64,
                    });
                }
                Ok(Err(message)) => {
                    self.transport_errors += 1;
                    return Err(HwError::Transport {
                        op: "connect",
                        message,
                    });
                }
                Ok(Ok(c)) => c,
            };
            self.connects += 1;
            self.ctx = Some(ctx);
        }
        Ok(())
    }

    /// Runs one transaction with the timeout, timing it; drops the connection on failure.
    fn transact<T, F>(&mut self, op: Op, f: F) -> Result<T, HwError>
    where
        F: for<'a> FnOnce(
            &'a mut Context,
        )
            -> std::pin::Pin<Box<dyn Future<Output = tokio_modbus::Result<T>> + 'a>>,
    {
        self.connect().map_err(|e| match e {
            HwError::Transport { message, .. } => HwError::Transport {
                op: op.name(),
                message,
            },
            HwError::Timeout { timeout_ms, .. } => HwError::Timeout {
                op: op.name(),
                timeout_ms,
            },
            other => other,
        })?;
        let timeout = Duration::from_millis(self.config.timeout_ms);
        let Some(ctx) = self.ctx.as_mut() else {
            return Err(HwError::Transport {
                op: op.name(),
                message: "not connected".into(),
            });
        };
        let t0 = Instant::now();
        let r = self
            .rt
            .block_on(async { tokio::time::timeout(timeout, f(ctx)).await });
        let dt = t0.elapsed().as_nanos() as u64;
        match r {
            Err(_) => {
                self.timeouts += 1;
                self.ctx = None;
                Err(HwError::Timeout {
                    op: op.name(),
                    timeout_ms: self.config.timeout_ms,
                })
            }
            Ok(Err(e)) => {
                self.transport_errors += 1;
                self.ctx = None;
                Err(HwError::Transport {
                    op: op.name(),
                    message: e.to_string(),
                })
            }
            Ok(Ok(Err(code))) => {
                self.exceptions += 1;
                self.stats[op as usize].record(dt);
                Err(HwError::Exception {
                    op: op.name(),
                    code: code.into(),
                    name: exception_name(code),
                })
            }
            Ok(Ok(Ok(v))) => {
                self.stats[op as usize].record(dt);
                Ok(v)
            }
        }
    }

    fn read_words(
        &mut self,
        op: Op,
        kind: RegisterKind,
        address: u16,
        count: u16,
    ) -> Result<[u16; 2], HwError> {
        self.transact(op, move |ctx| {
            Box::pin(async move {
                let r = match kind {
                    RegisterKind::Holding => ctx.read_holding_registers(address, count).await,
                    RegisterKind::Input => ctx.read_input_registers(address, count).await,
                    RegisterKind::Coil => ctx
                        .read_coils(address, count)
                        .await
                        .map(|r| r.map(|b| b.iter().map(|&x| x as u16).collect())),
                    RegisterKind::DiscreteInput => ctx
                        .read_discrete_inputs(address, count)
                        .await
                        .map(|r| r.map(|b| b.iter().map(|&x| x as u16).collect())),
                };
                r.map(|r| {
                    r.map(|v| {
                        let mut w = [0u16; 2];
                        for (d, s) in w.iter_mut().zip(v.iter()) {
                            *d = *s;
                        }
                        w
                    })
                })
            })
        })
    }

    fn read_number(&mut self, op: Op, f: NumberField) -> Result<f64, HwError> {
        let words = self.read_words(op, f.kind, f.address, f.words())?;
        f.decode(&words, self.map.orders())
            .ok_or(HwError::Transport {
                op: op.name(),
                message: "short answer".into(),
            })
    }

    fn read_flag(&mut self, op: Op, f: FlagField) -> Result<bool, HwError> {
        let w = self.read_words(op, f.kind, f.address, 1)?;
        Ok(f.decode(w[0]))
    }

    fn write_flag(&mut self, op: Op, f: FlagField, on: bool) -> Result<(), HwError> {
        let raw = f.encode(on);
        self.transact(op, move |ctx| {
            Box::pin(async move {
                match f.kind {
                    RegisterKind::Coil => ctx.write_single_coil(f.address, raw != 0).await,
                    _ => ctx.write_single_register(f.address, raw).await,
                }
            })
        })
    }
}

async fn open(endpoint: &Endpoint, slave: Slave) -> Result<Context, String> {
    match endpoint {
        Endpoint::Tcp { address } => {
            let addr: SocketAddr = address
                .parse()
                .map_err(|e| format!("address {address:?}: {e}"))?;
            let stream = tokio::net::TcpStream::connect(addr)
                .await
                .map_err(|e| format!("connecting to {addr}: {e}"))?;
            // Small requests every period: do not let Nagle hold them back.
            stream.set_nodelay(true).map_err(|e| e.to_string())?;
            Ok(tokio_modbus::client::tcp::attach_slave(stream, slave))
        }
        Endpoint::Rtu {
            path,
            baud,
            parity,
            stop_bits,
        } => {
            use tokio_serial::SerialPortBuilderExt as _;
            let port = tokio_serial::new(path, *baud)
                .parity(match parity {
                    Parity::None => tokio_serial::Parity::None,
                    Parity::Even => tokio_serial::Parity::Even,
                    Parity::Odd => tokio_serial::Parity::Odd,
                })
                .stop_bits(if *stop_bits == 2 {
                    tokio_serial::StopBits::Two
                } else {
                    tokio_serial::StopBits::One
                })
                .open_native_async()
                .map_err(|e| format!("opening {path}: {e}"))?;
            Ok(tokio_modbus::client::rtu::attach_slave(port, slave))
        }
    }
}

impl Drive for ModbusDevice {
    fn set_enabled(&mut self, on: bool) -> Result<(), HwError> {
        let f = self.map.drive.enable;
        self.write_flag(Op::WriteEnable, f, on)
    }

    fn write_torque(&mut self, torque: f64) -> Result<(), HwError> {
        let f = self.map.drive.torque_setpoint;
        let words = f
            .encode(torque, self.map.orders())
            .map_err(|e| HwError::OutOfRange {
                op: Op::WriteTorque.name(),
                message: e.to_string(),
            })?;
        let n = f.words() as usize;
        self.transact(Op::WriteTorque, move |ctx| {
            Box::pin(async move {
                if n == 1 {
                    ctx.write_single_register(f.address, words[0]).await
                } else {
                    ctx.write_multiple_registers(f.address, &words[..n]).await
                }
            })
        })
    }

    fn read_status(&mut self) -> Result<DriveStatus, HwError> {
        let d = self.map.drive;
        let mut s = DriveStatus::default();
        if let Some(f) = d.fault {
            s.fault = self.read_flag(Op::ReadStatus, f)?;
        }
        if let Some(f) = d.enabled {
            s.enabled = Some(self.read_flag(Op::ReadStatus, f)?);
        }
        if let Some(f) = d.fault_code {
            s.fault_code = Some(self.read_number(Op::ReadStatus, f)?);
        }
        Ok(s)
    }

    fn reset_fault(&mut self) -> Result<(), HwError> {
        match self.map.drive.fault_reset {
            Some(f) => self.write_flag(Op::WriteEnable, f, true),
            None => Ok(()),
        }
    }
}

impl AngleSensor for ModbusDevice {
    fn read_angle(&mut self) -> Result<f64, HwError> {
        let f = self.map.sensor.angle;
        self.read_number(Op::ReadAngle, f)
    }
}
