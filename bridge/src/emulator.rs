//! Bench emulator: a Modbus TCP and RTU server that behaves like the Section 6 bench — a servo
//! drive in torque mode and a linear potentiometer (KTF-100 type) read by a 16-bit ADC — with a
//! [`BenchModel`] (the plant model, in `sbw emulator`) stepping in real time.
//!
//! The register layout is the bridge's own [`RegisterMap`], so the bridge and the emulator can
//! never disagree about it. The sensor reading is `Q(δ_f + n)` with n ~ N(0, noise_std²)
//! (seeded), clamped to the angle field's range (the potentiometer's travel) and quantised by the
//! field's integer encoding (one ADC count = the field's `scale`).
//!
//! Fault injection (for the bridge's tests): Modbus exceptions on every n-th request, silence
//! (no answer at all) after a time, a fixed answer delay, and a drive fault at a time (the drive
//! then drops its power stage until `fault_reset` is written).

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use sbw_config::{finite, non_negative, positive, seconds};

use crate::envelope::MAX_PERIOD_S;
use crate::error::ConfigError;
use crate::regmap::{FlagField, NumberField, RegisterKind, RegisterMap};

/// The mechanics the emulator steps: Eq. 5 in `sbw emulator`, anything in tests.
pub trait BenchModel: Send + 'static {
    /// Advances by `dt` [s] with motor torque τ_sm [N·m].
    fn step(&mut self, torque: f64, dt: f64);
    /// True steering angle δ_f [rad].
    fn angle(&self) -> f64;
}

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
    /// Real-time step of the model [s]. Default 1e-3.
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

/// The four Modbus tables.
#[derive(Debug)]
struct Bank {
    coils: Vec<bool>,
    discrete: Vec<bool>,
    holding: Vec<u16>,
    input: Vec<u16>,
}

impl Bank {
    fn new() -> Self {
        Self {
            coils: vec![false; 65_536],
            discrete: vec![false; 65_536],
            holding: vec![0; 65_536],
            input: vec![0; 65_536],
        }
    }

    fn word(&self, kind: RegisterKind, a: u16) -> u16 {
        let a = a as usize;
        match kind {
            RegisterKind::Coil => self.coils[a] as u16,
            RegisterKind::DiscreteInput => self.discrete[a] as u16,
            RegisterKind::Holding => self.holding[a],
            RegisterKind::Input => self.input[a],
        }
    }

    fn get_flag(&self, f: &FlagField) -> bool {
        f.decode(self.word(f.kind, f.address))
    }

    fn set_flag(&mut self, f: &FlagField, on: bool) {
        let a = f.address as usize;
        let bits = f.encode(on);
        match f.kind {
            RegisterKind::Coil => self.coils[a] = bits != 0,
            RegisterKind::DiscreteInput => self.discrete[a] = bits != 0,
            RegisterKind::Holding => self.holding[a] = (self.holding[a] & !f.mask) | bits,
            RegisterKind::Input => self.input[a] = (self.input[a] & !f.mask) | bits,
        }
    }

    fn get_number(&self, f: &NumberField, map: &RegisterMap) -> f64 {
        let w = [
            self.word(f.kind, f.address),
            self.word(f.kind, f.address.saturating_add(1)),
        ];
        f.decode(&w, map.orders()).unwrap_or(0.0)
    }

    fn set_number(&mut self, f: &NumberField, map: &RegisterMap, v: f64) {
        let (lo, hi) = f.range();
        let Ok(w) = f.encode(v.clamp(lo, hi), map.orders()) else {
            return;
        };
        let table = match f.kind {
            RegisterKind::Holding => &mut self.holding,
            _ => &mut self.input,
        };
        for i in 0..f.words() as usize {
            table[f.address as usize + i] = w[i];
        }
    }
}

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

#[derive(Debug)]
struct Shared {
    bank: Bank,
    snap: EmulatorSnapshot,
    fault_injected: bool,
    /// Wall-clock origin of the `*_s` event times.
    start: Instant,
    /// The enable coil has been written on at least once.
    coil_was_on: bool,
}

impl Shared {
    /// Records when the commanded torque and the enable coil change, as the bridge writes them.
    fn note_writes(&mut self, map: &RegisterMap) {
        let now = self.start.elapsed().as_secs_f64();
        let enable = self.bank.get_flag(&map.drive.enable);
        let torque = self.bank.get_number(&map.drive.torque_setpoint, map);
        if enable && torque != 0.0 {
            self.snap.last_torque_command_s = Some(now);
            self.snap.torque_zero_since_s = None;
        } else if self.snap.last_torque_command_s.is_some()
            && self.snap.torque_zero_since_s.is_none()
        {
            self.snap.torque_zero_since_s = Some(now);
        }
        if enable {
            self.coil_was_on = true;
            self.snap.disabled_since_s = None;
        } else if self.coil_was_on && self.snap.disabled_since_s.is_none() {
            self.snap.disabled_since_s = Some(now);
        }
    }
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panicking holder cannot leave the tables half-written in a way that matters here.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The Modbus service of one connection.
#[derive(Debug, Clone)]
struct Service {
    shared: Arc<Mutex<Shared>>,
    map: RegisterMap,
    faults: FaultInjection,
    /// Accept any unit id (TCP clients often send 0 or 255).
    any_unit: bool,
}

type Reply = Result<Option<Response>, ExceptionCode>;

fn bits(v: &[bool], a: u16, n: u16) -> Result<Vec<bool>, ExceptionCode> {
    let (a, n) = (a as usize, n as usize);
    if n == 0 || a + n > v.len() {
        return Err(ExceptionCode::IllegalDataAddress);
    }
    Ok(v[a..a + n].to_vec())
}

fn words(v: &[u16], a: u16, n: u16) -> Result<Vec<u16>, ExceptionCode> {
    let (a, n) = (a as usize, n as usize);
    if n == 0 || a + n > v.len() {
        return Err(ExceptionCode::IllegalDataAddress);
    }
    Ok(v[a..a + n].to_vec())
}

impl Service {
    fn handle(&self, slave: u8, req: Request<'static>) -> Reply {
        let mut s = lock(&self.shared);
        if !self.any_unit && slave != self.map.unit_id {
            // RTU: a request for another unit is not ours to answer.
            s.snap.unanswered += 1;
            return Ok(None);
        }
        if let Some(t) = self.faults.silent_after_s
            && s.snap.t >= t
        {
            s.snap.unanswered += 1;
            return Ok(None);
        }
        s.snap.requests += 1;
        if self.faults.exception_every > 0 && s.snap.requests % self.faults.exception_every == 0 {
            s.snap.exceptions += 1;
            let code = match self.faults.exception_code {
                0 => ExceptionCode::ServerDeviceFailure,
                c => ExceptionCode::new(c),
            };
            return Err(code);
        }
        let r = match req {
            Request::ReadCoils(a, n) => bits(&s.bank.coils, a, n).map(Response::ReadCoils),
            Request::ReadDiscreteInputs(a, n) => {
                bits(&s.bank.discrete, a, n).map(Response::ReadDiscreteInputs)
            }
            Request::ReadHoldingRegisters(a, n) => {
                words(&s.bank.holding, a, n).map(Response::ReadHoldingRegisters)
            }
            Request::ReadInputRegisters(a, n) => {
                words(&s.bank.input, a, n).map(Response::ReadInputRegisters)
            }
            Request::WriteSingleCoil(a, v) => {
                s.bank.coils[a as usize] = v;
                Ok(Response::WriteSingleCoil(a, v))
            }
            Request::WriteSingleRegister(a, v) => {
                s.bank.holding[a as usize] = v;
                Ok(Response::WriteSingleRegister(a, v))
            }
            Request::WriteMultipleRegisters(a, ref v) => {
                if a as usize + v.len() > 65_536 || v.is_empty() {
                    Err(ExceptionCode::IllegalDataAddress)
                } else {
                    for (i, w) in v.iter().enumerate() {
                        s.bank.holding[a as usize + i] = *w;
                    }
                    Ok(Response::WriteMultipleRegisters(a, v.len() as u16))
                }
            }
            Request::WriteMultipleCoils(a, ref v) => {
                if a as usize + v.len() > 65_536 || v.is_empty() {
                    Err(ExceptionCode::IllegalDataAddress)
                } else {
                    for (i, c) in v.iter().enumerate() {
                        s.bank.coils[a as usize + i] = *c;
                    }
                    Ok(Response::WriteMultipleCoils(a, v.len() as u16))
                }
            }
            _ => Err(ExceptionCode::IllegalFunction),
        };
        if r.is_err() {
            s.snap.exceptions += 1;
        }
        apply_fault_reset(&mut s, &self.map);
        if matches!(
            r,
            Ok(Response::WriteSingleCoil(..)
                | Response::WriteMultipleCoils(..)
                | Response::WriteSingleRegister(..)
                | Response::WriteMultipleRegisters(..))
        ) {
            s.note_writes(&self.map);
        }
        r.map(Some)
    }
}

impl tokio_modbus::server::Service for Service {
    type Request = SlaveRequest<'static>;
    type Response = Option<Response>;
    type Exception = ExceptionCode;
    type Future = Pin<Box<dyn Future<Output = Reply> + Send>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let reply = self.handle(req.slave, req.request);
        let delay = self.faults.answer_delay_us;
        Box::pin(async move {
            if delay > 0 {
                tokio::time::sleep(Duration::from_micros(delay)).await;
            }
            reply
        })
    }
}

/// A written `fault_reset` clears the drive fault at once (and reads back as 0), so a status
/// read right after the reset already shows it cleared.
fn apply_fault_reset(s: &mut Shared, map: &RegisterMap) {
    if let Some(r) = map.drive.fault_reset
        && s.bank.get_flag(&r)
    {
        s.snap.fault = false;
        s.bank.set_flag(&r, false);
        if let Some(f) = map.drive.fault {
            s.bank.set_flag(&f, false);
        }
    }
}

/// One model step with the drive logic; runs on the physics thread.
fn physics_step<M: BenchModel>(
    shared: &Mutex<Shared>,
    map: &RegisterMap,
    settings: &EmulatorSettings,
    model: &mut M,
    rng: &mut ChaCha8Rng,
) {
    let dt = settings.period_s;
    let mut s = lock(shared);
    let d = map.drive;
    // Fault injection and reset.
    if let Some(t) = settings.faults.drive_fault_at_s
        && !s.fault_injected
        && s.snap.t >= t
    {
        s.fault_injected = true;
        s.snap.fault = true;
    }
    apply_fault_reset(&mut s, map);
    let enable_cmd = s.bank.get_flag(&d.enable);
    let enabled = enable_cmd && !s.snap.fault;
    if enabled && !s.snap.enabled {
        s.snap.enables += 1;
    }
    s.snap.enabled = enabled;
    let torque = if enabled {
        let t = s.bank.get_number(&d.torque_setpoint, map);
        t.clamp(-settings.drive.max_torque, settings.drive.max_torque)
    } else {
        0.0
    };
    s.snap.applied_torque = torque;
    drop(s);
    model.step(torque, dt);
    let angle = model.angle();
    let n: f64 = StandardNormal.sample(rng);
    let (lo, hi) = map.sensor.angle.range();
    let reading = (angle + settings.sensor.noise_std * n).clamp(lo, hi);
    let mut s = lock(shared);
    s.snap.t += dt;
    s.snap.steps += 1;
    s.snap.angle = angle;
    s.snap.reading = reading;
    s.bank.set_number(&map.sensor.angle, map, reading);
    let fault = s.snap.fault;
    if let Some(f) = d.fault {
        s.bank.set_flag(&f, fault);
    }
    if let Some(f) = d.enabled {
        s.bank.set_flag(&f, enabled);
    }
    if let Some(f) = d.fault_code {
        s.bank.set_number(&f, map, if fault { 1.0 } else { 0.0 });
    }
}

/// A running emulator. Dropping it stops everything.
#[derive(Debug)]
pub struct EmulatorHandle {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    tcp_addr: Option<SocketAddr>,
    rtu_path: Option<String>,
    pty_link: Option<String>,
    physics: Option<std::thread::JoinHandle<()>>,
    server: Option<std::thread::JoinHandle<()>>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
}

/// Why the emulator did not start.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// Bad settings or map.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A socket, serial device or pseudo-terminal could not be opened.
    #[error("{what}: {source}")]
    Io {
        /// What was being opened.
        what: String,
        /// The error.
        source: std::io::Error,
    },
}

impl EmulatorHandle {
    /// Starts the servers and the real-time model stepping.
    pub fn start<M: BenchModel>(
        settings: EmulatorSettings,
        map: RegisterMap,
        model: M,
    ) -> Result<Self, EmulatorError> {
        settings.validate("emulator")?;
        map.validate("register_map")?;
        let shared = Arc::new(Mutex::new(Shared {
            bank: Bank::new(),
            snap: EmulatorSnapshot::default(),
            fault_injected: false,
            start: Instant::now(),
            coil_was_on: false,
        }));
        // Initial sensor reading before anyone asks.
        {
            let mut s = lock(&shared);
            let a = model.angle();
            s.snap.angle = a;
            s.snap.reading = a;
            s.bank.set_number(&map.sensor.angle, &map, a);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .thread_name("sbw-emulator-io")
            .build()
            .map_err(|source| EmulatorError::Io {
                what: "tokio runtime".into(),
                source,
            })?;
        let io = |what: String| move |source| EmulatorError::Io { what, source };
        // Open everything first so errors reach the caller.
        let listener = match &settings.tcp {
            Some(a) => {
                let addr: SocketAddr = a.parse().map_err(|e: std::net::AddrParseError| {
                    ConfigError::invalid("emulator.tcp", a, e.to_string())
                })?;
                let l = rt
                    .block_on(tokio::net::TcpListener::bind(addr))
                    .map_err(io(format!("binding {addr}")))?;
                Some(l)
            }
            None => None,
        };
        let tcp_addr = match &listener {
            Some(l) => Some(l.local_addr().map_err(io("local address".into()))?),
            None => None,
        };
        let mut rtu_path = None;
        let mut pty_link = None;
        let serial = match &settings.rtu {
            None => None,
            Some(cfg) => {
                let _guard = rt.enter();
                match &cfg.path {
                    Some(p) => {
                        use tokio_serial::SerialPortBuilderExt as _;
                        let port =
                            tokio_serial::new(p, cfg.baud)
                                .open_native_async()
                                .map_err(|e| EmulatorError::Io {
                                    what: format!("opening {p}"),
                                    source: e.into(),
                                })?;
                        rtu_path = Some(p.clone());
                        Some((port, None))
                    }
                    None => {
                        use tokio_serial::SerialPort as _;
                        let (master, slave) =
                            tokio_serial::SerialStream::pair().map_err(|e| EmulatorError::Io {
                                what: "creating a pseudo-terminal pair".into(),
                                source: e.into(),
                            })?;
                        let name = slave.name().unwrap_or_default();
                        if let Some(link) = &cfg.pty_link {
                            let _ = std::fs::remove_file(link);
                            std::os::unix::fs::symlink(&name, link)
                                .map_err(io(format!("linking {link} to {name}")))?;
                            pty_link = Some(link.clone());
                        }
                        rtu_path = Some(name);
                        // The slave end stays open for the emulator's lifetime: when the last
                        // slave descriptor closes, the master reads fail with EIO and the
                        // server would end each time a bridge disconnects.
                        Some((master, Some(slave)))
                    }
                }
            }
        };
        let map_c = map;
        let faults = settings.faults;
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let shared_io = shared.clone();
        let server = std::thread::Builder::new()
            .name("sbw-emulator-serve".into())
            .spawn(move || {
                rt.block_on(async move {
                    let mut tasks = Vec::new();
                    if let Some(listener) = listener {
                        let svc = Service {
                            shared: shared_io.clone(),
                            map: map_c,
                            faults,
                            any_unit: true,
                        };
                        tasks.push(tokio::spawn(async move {
                            let server = tokio_modbus::server::tcp::Server::new(listener);
                            let on_connected =
                                move |stream: tokio::net::TcpStream, _addr: SocketAddr| {
                                    let svc = svc.clone();
                                    async move {
                                        let _ = stream.set_nodelay(true);
                                        Ok(Some((svc, stream)))
                                    }
                                };
                            let _ = server
                                .serve(&on_connected, |e| {
                                    tracing::debug!("emulator TCP connection: {e}")
                                })
                                .await;
                        }));
                    }
                    let mut keep = None;
                    if let Some((port, slave)) = serial {
                        keep = slave;
                        let svc = Service {
                            shared: shared_io.clone(),
                            map: map_c,
                            faults,
                            any_unit: false,
                        };
                        tasks.push(tokio::spawn(async move {
                            let server = tokio_modbus::server::rtu::Server::new(port);
                            if let Err(e) = server.serve_forever(svc).await {
                                tracing::warn!("emulator RTU server ended: {e}");
                            }
                        }));
                    }
                    let _ = rx.await;
                    for t in tasks {
                        t.abort();
                    }
                    drop(keep);
                });
            })
            .map_err(io("server thread".into()))?;
        let shared_ph = shared.clone();
        let stop_ph = stop.clone();
        let physics = std::thread::Builder::new()
            .name("sbw-emulator-physics".into())
            .spawn(move || {
                let mut model = model;
                let mut rng = ChaCha8Rng::seed_from_u64(settings.sensor.seed);
                let period = Duration::from_secs_f64(settings.period_s);
                let start = Instant::now();
                let mut k: u64 = 0;
                while !stop_ph.load(Ordering::Relaxed) {
                    let due = start + period.mul_f64(k as f64);
                    let now = Instant::now();
                    if due > now {
                        std::thread::sleep(due - now);
                    } else if now - due > period {
                        lock(&shared_ph).snap.late_steps += 1;
                    }
                    physics_step(&shared_ph, &map, &settings, &mut model, &mut rng);
                    k += 1;
                }
            })
            .map_err(io("physics thread".into()))?;
        Ok(Self {
            shared,
            stop,
            tcp_addr,
            rtu_path,
            pty_link,
            physics: Some(physics),
            server: Some(server),
            shutdown: Some(tx),
        })
    }

    /// The bound TCP address (with the port picked by the OS for ":0").
    pub fn tcp_addr(&self) -> Option<SocketAddr> {
        self.tcp_addr
    }

    /// The serial device the RTU server answers on (the pseudo-terminal's slave end when created).
    pub fn rtu_path(&self) -> Option<&str> {
        self.rtu_path.as_deref()
    }

    /// Current state.
    pub fn snapshot(&self) -> EmulatorSnapshot {
        let s = lock(&self.shared);
        EmulatorSnapshot {
            wall_s: s.start.elapsed().as_secs_f64(),
            ..s.snap
        }
    }

    /// Wall time since the start [s]: the clock of the snapshot's `*_s` event times.
    pub fn elapsed_s(&self) -> f64 {
        lock(&self.shared).start.elapsed().as_secs_f64()
    }

    /// Stops the servers and the model and returns the final state.
    pub fn stop(mut self) -> EmulatorSnapshot {
        self.shutdown_now();
        self.snapshot()
    }

    fn shutdown_now(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.physics.take() {
            let _ = t.join();
        }
        if let Some(t) = self.server.take() {
            let _ = t.join();
        }
        if let Some(l) = self.pty_link.take() {
            let _ = std::fs::remove_file(l);
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.shutdown_now();
    }
}
