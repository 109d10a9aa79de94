//! The two network namespaces, certificates and helper processes of the secured-link tests
//! (`secure_netns`, `secure_acl`; included with `#[path]`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::Guard;
use sbw_bus::{BusConfig, TransportKind, ZenohMode};
use sbw_launch::netns::{End, VethLink};
use sbw_secure::{Bundle, CertOptions, generate};

// ---------------------------------------------------------------------------------------------
// Namespaces

/// Two namespaces and a veth pair (A = 10.232.S.1, B = 10.232.S.2); deleted on drop.
pub struct Netns {
    pub a: String,
    pub b: String,
    pub addr_a: String,
    _link: VethLink,
}

impl Netns {
    pub fn create() -> Result<Netns, String> {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let tag = format!("{}{n}", std::process::id() % 100_000);
        let subnet = (std::process::id().wrapping_mul(7).wrapping_add(n * 31)) % 250 + 1;
        let end = |side: &str, host: u8| End {
            netns: Some(format!("sbwS{}{tag}", side.to_uppercase())),
            dev: format!("vs{side}{tag}"),
            addr: format!("10.232.{subnet}.{host}"),
        };
        // On failure the link guard removes what was made.
        let link = VethLink::create(end("a", 1), end("b", 2)).map_err(|e| format!("{e:#}"))?;
        Ok(Netns {
            a: link.a.netns.clone().unwrap_or_default(),
            b: link.b.netns.clone().unwrap_or_default(),
            addr_a: link.a.addr.clone(),
            _link: link,
        })
    }

    /// `ip netns exec NS program args...`
    pub fn command(&self, which: &str, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", which]).arg(program);
        c.stdin(Stdio::null());
        c
    }
}

/// The namespaces, or None (and a SKIPPED message) where they cannot be made.
pub fn namespaces_or_skip(test: &str) -> Option<Netns> {
    match Netns::create() {
        Ok(ns) => Some(ns),
        Err(e) => {
            eprintln!(
                "SKIPPED {test}: network namespaces unavailable here ({e}; needs root and iproute2)"
            );
            None
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Certificates and configs

pub const PORT: u16 = 7447;

/// A bundle for `rig` in `dir/name`, the bridge's and the router's certificates valid for
/// `bridge_addr` (both run in netns A).
pub fn bundle(dir: &Path, name: &str, rig: &str, bridge_addr: &str) -> Bundle {
    let d = dir.join(name);
    let mut o = CertOptions::new(rig, &d);
    o.days = 2;
    o.sans = vec![
        (Some("bridge".into()), bridge_addr.into()),
        (Some("router".into()), bridge_addr.into()),
    ];
    generate(&d, &o).expect("sbw certs")
}

/// A bus TOML section for Zenoh with a config file and endpoints.
pub fn zenoh_bus(config_file: Option<&Path>, connect: &[String], listen: &[String]) -> BusConfig {
    let mut b = BusConfig {
        transport: TransportKind::Zenoh,
        queue_depth: 4096,
        ..BusConfig::default()
    };
    b.zenoh.config_file = config_file.map(Path::to_owned);
    b.zenoh.connect = connect.to_vec();
    b.zenoh.listen = listen.to_vec();
    b
}

pub fn write_text(path: &Path, text: &str) -> PathBuf {
    std::fs::write(path, text).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
    path.to_owned()
}

/// `text` without the lines that contain any of `needles`.
pub fn without_lines(text: &str, needles: &[&str]) -> String {
    text.lines()
        .filter(|l| !needles.iter().any(|n| l.contains(n)))
        .collect::<Vec<_>>()
        .join("\n")
}

// ---------------------------------------------------------------------------------------------
// Helper processes (this binary re-executed in a namespace)

pub const ROLE: &str = "SBW_SECURE_ROLE";
pub const BUS: &str = "SBW_SECURE_BUS";
pub const RIG: &str = "SBW_SECURE_RIG";
pub const OUT: &str = "SBW_SECURE_OUT";
pub const SOURCE: &str = "SBW_SECURE_SOURCE";
pub const STOP: &str = "SBW_SECURE_STOP";
pub const ADDR: &str = "SBW_SECURE_ADDR";

pub fn helper_command(
    ns: &Netns,
    which: &str,
    role: &str,
    bus: &Path,
    rig: &str,
    out: &Path,
) -> Command {
    let exe = std::env::current_exe().expect("test executable");
    let mut c = ns.command(which, &exe);
    c.args([
        "--exact",
        "helper",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ]);
    c.env(ROLE, role)
        .env(BUS, bus)
        .env(RIG, rig)
        .env(OUT, out)
        .env("RUST_LOG", "warn");
    c.stdout(Stdio::null());
    c
}

/// A client of the router at `ep` with `file`.
pub fn client_bus(file: &Path, ep: &str) -> BusConfig {
    let mut b = zenoh_bus(Some(file), &[ep.to_owned()], &[]);
    b.zenoh.mode = ZenohMode::Client;
    b
}

/// Waits (60 s) until `addr` accepts TCP connections, seen from namespace `which`.
pub fn probe(ns: &Netns, which: &str, addr: &str, dir: &Path) {
    let exe = std::env::current_exe().expect("test executable");
    let mut c = ns.command(which, &exe);
    c.args(["--exact", "helper", "--ignored", "--test-threads=1"]);
    c.env(ROLE, "probe").env(ADDR, addr).current_dir(dir);
    c.stdout(Stdio::null());
    let st = Guard::spawn(c, "port probe")
        .wait(Duration::from_secs(90))
        .status;
    assert!(
        st.success(),
        "{addr} (netns {which}) never accepted a connection"
    );
}

/// The `probe` helper role: exits 0 once ADDR accepts a TCP connection (60 s).
pub fn probe_role() {
    let addr: std::net::SocketAddr = std::env::var(ADDR)
        .expect("SBW_SECURE_ADDR not set")
        .parse()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(Instant::now() < end, "{addr} not reachable within 60 s");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `sbw router` in netns A with the router.json5 `b` rendered, unchanged (its listener
/// tls/0.0.0.0:7447 is netns A's own), reachable from B; the guard and its endpoint.
pub fn start_router(ns: &Netns, b: &Bundle, dir: &Path) -> (Guard, String) {
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_sbw"));
    let mut r = ns.command(&ns.a, &exe);
    r.args(["router", "--config"]).arg(&b.zenoh_router);
    r.env("RUST_LOG", "warn").stdout(Stdio::null());
    let router = Guard::spawn(r, "sbw router in netns A");
    let router_addr = format!("{}:{PORT}", ns.addr_a);
    probe(ns, &ns.b, &router_addr, dir);
    (router, format!("tls/{router_addr}"))
}

/// The router ran throughout (its exit would have cut every link) and stops cleanly on SIGTERM.
pub fn stop_router(mut router: Guard) {
    assert!(
        router.child.as_mut().unwrap().try_wait().unwrap().is_none(),
        "sbw router exited during the test"
    );
    router.signal("TERM");
    let st = router.wait(Duration::from_secs(30)).status;
    assert!(
        st.success(),
        "sbw router did not stop cleanly on SIGTERM: {st}"
    );
}
