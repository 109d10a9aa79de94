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
//!
//! Modules: `settings` ([`EmulatorSettings`]), `snapshot` ([`EmulatorSnapshot`]), `registers` (the
//! four Modbus tables and the lock around them), `service` (the Modbus service of a connection),
//! `physics` ([`BenchModel`] and one model step with the drive's logic). This file opens the ports
//! and runs the server and physics threads behind an [`EmulatorHandle`].

mod physics;
mod registers;
mod service;
mod settings;
mod snapshot;

pub use physics::BenchModel;
pub use settings::{
    DriveEmulation, EmulatorSettings, FaultInjection, RtuServerConfig, SensorEmulation,
};
pub use snapshot::EmulatorSnapshot;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::ConfigError;
use crate::regmap::RegisterMap;
use registers::{Bank, Shared, lock};
use service::Service;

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

/// `what` failed to open: the I/O error with what was being opened.
fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> EmulatorError {
    let what = what.into();
    move |source| EmulatorError::Io { what, source }
}

/// The serial side once opened: the port the RTU server reads, and the slave end of a
/// pseudo-terminal pair, which must stay open (see [`open_rtu`]).
type SerialPorts = (
    tokio_serial::SerialStream,
    Option<tokio_serial::SerialStream>,
);

/// The serial port of the RTU server, with the device path it answers on and the symbolic link
/// made to it, if any.
#[derive(Debug)]
struct OpenedRtu {
    ports: SerialPorts,
    path: String,
    link: Option<String>,
}

/// Binds the TCP listener, when there is a TCP server.
fn bind_tcp(
    rt: &tokio::runtime::Runtime,
    settings: &EmulatorSettings,
) -> Result<Option<tokio::net::TcpListener>, EmulatorError> {
    let Some(a) = &settings.tcp else {
        return Ok(None);
    };
    let addr: SocketAddr = a.parse().map_err(|e: std::net::AddrParseError| {
        ConfigError::invalid("emulator.tcp", a, e.to_string())
    })?;
    let l = rt
        .block_on(tokio::net::TcpListener::bind(addr))
        .map_err(io(format!("binding {addr}")))?;
    Ok(Some(l))
}

/// Opens the serial device, or creates a pseudo-terminal pair (and links `pty_link` to it).
fn open_rtu(
    rt: &tokio::runtime::Runtime,
    cfg: &RtuServerConfig,
) -> Result<OpenedRtu, EmulatorError> {
    let _guard = rt.enter();
    if let Some(p) = &cfg.path {
        use tokio_serial::SerialPortBuilderExt as _;
        let port = tokio_serial::new(p, cfg.baud)
            .open_native_async()
            .map_err(|e| EmulatorError::Io {
                what: format!("opening {p}"),
                source: e.into(),
            })?;
        return Ok(OpenedRtu {
            ports: (port, None),
            path: p.clone(),
            link: None,
        });
    }
    use tokio_serial::SerialPort as _;
    let (master, slave) = tokio_serial::SerialStream::pair().map_err(|e| EmulatorError::Io {
        what: "creating a pseudo-terminal pair".into(),
        source: e.into(),
    })?;
    let name = slave.name().unwrap_or_default();
    let mut link = None;
    if let Some(l) = &cfg.pty_link {
        let _ = std::fs::remove_file(l);
        std::os::unix::fs::symlink(&name, l).map_err(io(format!("linking {l} to {name}")))?;
        link = Some(l.clone());
    }
    // The slave end stays open for the emulator's lifetime: when the last slave descriptor
    // closes, the master reads fail with EIO and the server would end each time a bridge
    // disconnects.
    Ok(OpenedRtu {
        ports: (master, Some(slave)),
        path: name,
        link,
    })
}

/// Runs the TCP and RTU servers on `rt` in a thread of their own until `shutdown` fires.
fn spawn_server(
    rt: tokio::runtime::Runtime,
    listener: Option<tokio::net::TcpListener>,
    serial: Option<SerialPorts>,
    service: Service,
    shutdown: tokio::sync::oneshot::Receiver<()>,
) -> Result<std::thread::JoinHandle<()>, EmulatorError> {
    std::thread::Builder::new()
        .name("sbw-emulator-serve".into())
        .spawn(move || {
            rt.block_on(async move {
                let mut tasks = Vec::new();
                if let Some(listener) = listener {
                    let svc = Service {
                        any_unit: true,
                        ..service.clone()
                    };
                    tasks.push(tokio::spawn(serve_tcp(listener, svc)));
                }
                let mut keep = None;
                if let Some((port, slave)) = serial {
                    keep = slave;
                    let svc = Service {
                        any_unit: false,
                        ..service
                    };
                    tasks.push(tokio::spawn(async move {
                        let server = tokio_modbus::server::rtu::Server::new(port);
                        if let Err(e) = server.serve_forever(svc).await {
                            tracing::warn!("emulator RTU server ended: {e}");
                        }
                    }));
                }
                let _ = shutdown.await;
                for t in tasks {
                    t.abort();
                }
                drop(keep);
            });
        })
        .map_err(io("server thread"))
}

/// The Modbus TCP server: every connection gets its own copy of the service.
async fn serve_tcp(listener: tokio::net::TcpListener, svc: Service) {
    let server = tokio_modbus::server::tcp::Server::new(listener);
    let on_connected = move |stream: tokio::net::TcpStream, _addr: SocketAddr| {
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
}

/// Steps the model in real time in a thread of its own until `stop` is set.
fn spawn_physics<M: BenchModel>(
    settings: EmulatorSettings,
    map: RegisterMap,
    model: M,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<()>, EmulatorError> {
    std::thread::Builder::new()
        .name("sbw-emulator-physics".into())
        .spawn(move || {
            let mut model = model;
            let mut rng = ChaCha8Rng::seed_from_u64(settings.sensor.seed);
            // Validated: at most MAX_PERIOD_S, so the Duration and the deadlines are safe.
            let period = Duration::from_secs_f64(settings.period_s);
            let start = Instant::now();
            let mut k: u64 = 0;
            while !stop.load(Ordering::Relaxed) {
                let due = start + period.mul_f64(k as f64);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                } else if now - due > period {
                    lock(&shared).snap.late_steps += 1;
                }
                physics::physics_step(&shared, &map, &settings, &mut model, &mut rng);
                k += 1;
            }
        })
        .map_err(io("physics thread"))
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
            .map_err(io("tokio runtime"))?;
        // Open everything first so errors reach the caller.
        let listener = bind_tcp(&rt, &settings)?;
        let tcp_addr = match &listener {
            Some(l) => Some(l.local_addr().map_err(io("local address"))?),
            None => None,
        };
        let rtu = match &settings.rtu {
            Some(cfg) => Some(open_rtu(&rt, cfg)?),
            None => None,
        };
        let (serial, rtu_path, pty_link) = match rtu {
            Some(r) => (Some(r.ports), Some(r.path), r.link),
            None => (None, None, None),
        };
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let service = Service {
            shared: shared.clone(),
            map,
            faults: settings.faults,
            any_unit: true,
        };
        let server = spawn_server(rt, listener, serial, service, rx)?;
        let physics = spawn_physics(settings, map, model, shared.clone(), stop.clone())?;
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
