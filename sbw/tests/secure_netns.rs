//! Issue 9: the secured bench link in two network namespaces joined by a veth pair.
//!
//! - `closed_loop_over_mutual_tls`: the real rig side in netns A — `sbw emulator` (Modbus TCP
//!   on A's loopback) and `sbw node bridge` with the bridge's identity, listening on
//!   `tls/10.232.S.1:7447` — and `sbw node controller` (AIT2FLSC) with the controller's
//!   identity in netns B close the loop at 1 kHz over Zenoh with mutual TLS, user/password
//!   authentication and the access control of deploy/zenoh/secure-*.json5 as rendered by
//!   `sbw certs`, on a 4 s cut of hil-sine. Started as a lab engineer would: the shipped
//!   node configs (deploy/systemd/bridge-tls.toml, deploy/nodes/controller-tls.toml,
//!   deploy/systemd/operator-tls.toml) with the test's addresses, the bridge waiting for
//!   `Control::Start` (with `enable_on_start`), and `sbw control start` issued from netns B with
//!   the OPERATOR's identity; the controller is stopped by SIGTERM (`systemctl stop`). The
//!   bridge's result must show every period run, the measured-angle error of a closed loop,
//!   commands for more than 90 % of the periods and no corrupt frame. A node killed by SIGILL is
//!   Zenoh 1.10's TLS link racing on its rustls connection (eclipse-zenoh/zenoh#2557; seen in
//!   7 of 29 runs, deploy/README.md "Known defect"); the test then fails, as it should.
//! - `simulated_plant_over_mutual_tls_equals_sbw_sim`: the lockstep simulated plant with the
//!   bridge's identity instead (deploy/nodes/plant-tls.toml's role): its metrics equal
//!   `sbw sim`'s exactly, so nothing on the secured path alters a single frame.
//! - `publishers_without_valid_credentials_are_refused`: publishers without a client
//!   certificate, with a certificate of another CA, with a wrong or no password, or over plain
//!   TCP never get a command to the rig side, while the real controller, publishing at the same
//!   time, does (so the listener demonstrably hears commands).
//! - `authenticated_but_unauthorised_publishers_are_refused`: the recorder's identity, the
//!   bridge's own identity and a certificate/user mismatch connect (the test checks that their
//!   Zenoh session has a peer) but the access control drops every command they publish.
//! - `router_topology_carries_the_authorised_identities_only`: `sbw router` with the
//!   router.json5 that `sbw certs` rendered (unchanged: it listens on tls/0.0.0.0:7447 inside
//!   netns A), the rig side and every publisher its clients (router-client.json5): the
//!   controller's commands reach the rig side through the router; the recorder's and the
//!   operator's (authenticated, not authorised for commands), and clients without a valid
//!   certificate or password (never connected) do not.
//!
//! The rig-side listener, the publishers and the port probe are this test binary re-executed
//! inside a namespace (`ip netns exec NS <this exe> --exact helper --ignored`) with the role in
//! the environment. Certificates are generated at test time with `sbw_secure::generate`, the
//! library function behind `sbw certs`. Needs root and `ip netns`: skipped with a message
//! elsewhere. Namespaces (with the veth pair) and processes are removed by guards, also when
//! a test fails.

#[path = "bench_support.rs"]
mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig, ZenohTransport, recv_with};
use sbw_schemas::{ActuatorCommand, HEADER_LEN, Header, Signal, Topic};
use sbw_secure::{Bundle, render, templates};
use support::*;

#[path = "support/secure.rs"]
mod secure;
use secure::*;

/// Not a test of its own: the listener and publisher processes of the tests below.
#[test]
#[ignore = "helper process of the secure_netns tests (they start it inside a namespace)"]
fn helper() {
    let role = std::env::var(ROLE).expect("SBW_SECURE_ROLE: run only by the secure_netns tests");
    let env = |k: &str| std::env::var(k).unwrap_or_else(|_| panic!("{k} not set"));
    if role == "probe" {
        probe_role();
        return;
    }
    let bus_cfg = BusConfig::from_toml(&std::fs::read_to_string(env(BUS)).unwrap()).unwrap();
    let rig = env(RIG);
    let out = PathBuf::from(env(OUT));
    let topic = Topic::new(&rig, Signal::Command).unwrap();
    match role.as_str() {
        // The rig side: counts the command frames per header source id until the stop file
        // appears (bounded: 120 s), then writes "source count" lines.
        "rig" => {
            let stop = PathBuf::from(env(STOP));
            let bus = Bus::new(&bus_cfg, 1).expect("rig bus");
            let mut sub = bus.raw_subscriber(&topic).unwrap();
            std::fs::write(out.with_extension("ready"), "ready").unwrap();
            let mut seen: BTreeMap<u32, u64> = BTreeMap::new();
            let mut buf = vec![0u8; 512];
            let end = Instant::now() + Duration::from_secs(120);
            while !stop.exists() && Instant::now() < end {
                let deadline = Instant::now() + Duration::from_millis(20);
                if let Some(n) = recv_with(sub.as_mut(), &mut buf, bus_cfg.wait, deadline).unwrap()
                    && n >= HEADER_LEN
                {
                    let h = Header::read(buf[..HEADER_LEN].try_into().unwrap());
                    *seen.entry(h.source).or_default() += 1;
                }
            }
            let text: String = seen.iter().map(|(s, n)| format!("{s} {n}\n")).collect();
            std::fs::write(&out, text).unwrap();
        }
        // A publisher: opens its session (which may be refused: a client whose router refuses
        // it fails to open, a peer opens alone), waits up to 5 s for a peer or router,
        // publishes a command every 5 ms for 3 s, writes "connected published opened".
        "pub" => {
            let source: u32 = env(SOURCE).parse().unwrap();
            let transport = match ZenohTransport::new(&bus_cfg) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("pub {source}: session not opened: {e}");
                    std::fs::write(&out, "false 0 false\n").unwrap();
                    return;
                }
            };
            let session = transport.session().clone();
            let bus = Bus::with_transport(Arc::new(transport), &bus_cfg, source).unwrap();
            let mut publisher = bus.publisher::<ActuatorCommand>(&topic).unwrap();
            let peers = || {
                use zenoh::Wait as _;
                let info = session.info();
                info.peers_zid().wait().count() + info.routers_zid().wait().count()
            };
            let until = Instant::now() + Duration::from_secs(5);
            while peers() == 0 && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            // A legitimate publisher also waits for the rig's subscription to arrive.
            let _ = publisher.wait_for_subscribers(Instant::now() + Duration::from_secs(3));
            let connected = peers() > 0;
            let mut published = 0u64;
            let end = Instant::now() + Duration::from_secs(3);
            while Instant::now() < end {
                let cmd = ActuatorCommand {
                    torque: 0.5,
                    answers: published as u32,
                    ..ActuatorCommand::default()
                };
                if publisher.publish(&cmd, published * 5_000_000).is_ok() {
                    published += 1;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            std::fs::write(&out, format!("{connected} {published} true\n")).unwrap();
        }
        other => panic!("unknown helper role {other:?}"),
    }
}

/// One publisher to start: what it is, its source id and its bus config.
struct Attempt {
    what: &'static str,
    source: u32,
    bus: BusConfig,
    /// Must its session reach the rig side (authenticated), or must it be refused before?
    authenticated: bool,
}

struct Outcome {
    /// Frames the rig side received per source.
    seen: BTreeMap<u32, u64>,
    /// Per attempt: (connected, published, session opened).
    publishers: Vec<(bool, u64, bool)>,
}

/// The rig side of the peer-to-peer topology: bridge identity, TLS listener on A's address.
fn rig_listener_bus(ns: &Netns, b: &Bundle) -> BusConfig {
    zenoh_bus(
        Some(&b.identity("bridge").unwrap().zenoh_peer),
        &[],
        &[format!("tls/{}:{PORT}", ns.addr_a)],
    )
}

/// Starts the rig side in A with `rig_bus`, then every attempt in B at the same time, and
/// collects what the rig side saw.
fn run_attempts(
    ns: &Netns,
    dir: &Path,
    rig: &str,
    rig_bus: &BusConfig,
    attempts: &[Attempt],
) -> Outcome {
    let rig_bus_path = write_text(&dir.join("rig-bus.toml"), &rig_bus.to_toml().unwrap());
    let rig_out = dir.join("rig.txt");
    let stop = dir.join("rig.stop");
    let mut c = helper_command(ns, &ns.a, "rig", &rig_bus_path, rig, &rig_out);
    c.env(STOP, &stop);
    let rig_side = Guard::spawn(c, "rig-side listener in netns A");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !rig_out.with_extension("ready").exists() {
        assert!(
            Instant::now() < deadline,
            "the rig side was not ready within 60 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut pubs = Vec::new();
    for a in attempts {
        let bus_path = write_text(
            &dir.join(format!("pub-{}.toml", a.source)),
            &a.bus.to_toml().unwrap(),
        );
        let out = dir.join(format!("pub-{}.txt", a.source));
        let mut c = helper_command(ns, &ns.b, "pub", &bus_path, rig, &out);
        c.env(SOURCE, a.source.to_string());
        pubs.push((Guard::spawn(c, a.what), out));
    }
    let mut publishers = Vec::new();
    for ((g, out), a) in pubs.into_iter().zip(attempts) {
        let st = g.wait(Duration::from_secs(120)).status;
        assert!(st.success(), "publisher {:?} failed: {st}", a.what);
        let text = std::fs::read_to_string(&out).unwrap();
        let mut it = text.split_whitespace();
        let connected = it.next() == Some("true");
        let published: u64 = it.next().unwrap().parse().unwrap();
        let opened = it.next() == Some("true");
        publishers.push((connected, published, opened));
    }
    // Frames in flight when the publishers stopped get half a second to arrive.
    std::thread::sleep(Duration::from_millis(500));
    std::fs::write(&stop, "stop").unwrap();
    let st = rig_side.wait(Duration::from_secs(60)).status;
    assert!(st.success(), "the rig side failed: {st}");
    let seen = std::fs::read_to_string(&rig_out)
        .unwrap()
        .lines()
        .map(|l| {
            let (s, n) = l.split_once(' ').unwrap();
            (s.parse().unwrap(), n.parse().unwrap())
        })
        .collect();
    Outcome { seen, publishers }
}

fn check(outcome: &Outcome, attempts: &[Attempt]) {
    eprintln!("rig side saw (source: frames): {:?}", outcome.seen);
    for (a, (connected, published, opened)) in attempts.iter().zip(&outcome.publishers) {
        eprintln!(
            "  {:<60} source {:>2}: session opened {opened}, connected {connected}, published {published}, seen by the rig {}",
            a.what,
            a.source,
            outcome.seen.get(&a.source).copied().unwrap_or(0)
        );
    }
    // The positive control: the real controller is heard.
    let ctrl = outcome.seen.get(&CONTROLLER_SOURCE).copied().unwrap_or(0);
    assert!(
        ctrl > 100,
        "the rig side heard only {ctrl} commands of the real controller: the test setup is broken"
    );
    for (a, (connected, published, opened)) in attempts.iter().zip(&outcome.publishers) {
        if a.source == CONTROLLER_SOURCE {
            continue;
        }
        // A session that opened must have tried (a refused router client cannot open one).
        assert!(
            !*opened || *published > 100,
            "{}: published only {published}",
            a.what
        );
        assert!(
            *opened || !a.authenticated,
            "{}: an authenticated session failed to open",
            a.what
        );
        assert_eq!(
            *connected, a.authenticated,
            "{}: session connected = {connected}, expected {}",
            a.what, a.authenticated
        );
        assert_eq!(
            outcome.seen.get(&a.source).copied().unwrap_or(0),
            0,
            "{}: the rig side received its commands",
            a.what
        );
    }
}

const CONTROLLER_SOURCE: u32 = 2;

fn controller_attempt(b: &Bundle, ep: &str) -> Attempt {
    Attempt {
        what: "the controller (valid certificate, password, authorised)",
        source: CONTROLLER_SOURCE,
        bus: zenoh_bus(
            Some(&b.identity("controller").unwrap().zenoh_peer),
            &[ep.to_owned()],
            &[],
        ),
        authenticated: true,
    }
}

#[test]
fn publishers_without_valid_credentials_are_refused() {
    alone("publishers_without_valid_credentials_are_refused", || {
        let Some(ns) = namespaces_or_skip("publishers_without_valid_credentials_are_refused")
        else {
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let rig = unique("sec");
        let b = bundle(dir, "certs", &rig, &ns.addr_a);
        // Another CA issuing the same names: what an attacker can make without our CA key.
        let rogue = bundle(dir, "rogue", &rig, &ns.addr_a);
        let ep = format!("tls/{}:{PORT}", ns.addr_a);
        let ctrl = b.identity("controller").unwrap();
        let ctrl_text = std::fs::read_to_string(&ctrl.zenoh_peer).unwrap();
        let file = |name: &str, text: &str| write_text(&dir.join(name), text);
        let no_cert = file(
            "no-cert.json5",
            &without_lines(&ctrl_text, &["connect_private_key", "connect_certificate"]),
        );
        let rogue_cert = file(
            "rogue-cert.json5",
            &ctrl_text
                .replace(
                    &format!("{}/controller.pem", b.dir.display()),
                    &format!("{}/controller.pem", rogue.dir.display()),
                )
                .replace(
                    &format!("{}/controller-key.pem", b.dir.display()),
                    &format!("{}/controller-key.pem", rogue.dir.display()),
                ),
        );
        let wrong_pw = file(
            "wrong-password.json5",
            &ctrl_text.replace(&ctrl.password, "not-the-password"),
        );
        let no_pw = file(
            "no-password.json5",
            &without_lines(&ctrl_text, &["user:", "password:"]),
        );
        let attempts = vec![
            controller_attempt(&b, &ep),
            Attempt {
                what: "no client certificate",
                source: 11,
                bus: zenoh_bus(Some(&no_cert), std::slice::from_ref(&ep), &[]),
                authenticated: false,
            },
            Attempt {
                what: "controller CN signed by another CA",
                source: 12,
                bus: zenoh_bus(Some(&rogue_cert), std::slice::from_ref(&ep), &[]),
                authenticated: false,
            },
            Attempt {
                what: "valid controller certificate, wrong password",
                source: 13,
                bus: zenoh_bus(Some(&wrong_pw), std::slice::from_ref(&ep), &[]),
                authenticated: false,
            },
            Attempt {
                what: "valid controller certificate, no user/password",
                source: 14,
                bus: zenoh_bus(Some(&no_pw), std::slice::from_ref(&ep), &[]),
                authenticated: false,
            },
            Attempt {
                what: "plain TCP to the TLS port",
                source: 15,
                bus: zenoh_bus(None, &[format!("tcp/{}:{PORT}", ns.addr_a)], &[]),
                authenticated: false,
            },
        ];
        let outcome = run_attempts(&ns, dir, &rig, &rig_listener_bus(&ns, &b), &attempts);
        check(&outcome, &attempts);
        drop(ns);
    });
}

#[test]
fn authenticated_but_unauthorised_publishers_are_refused() {
    alone(
        "authenticated_but_unauthorised_publishers_are_refused",
        || {
            let Some(ns) =
                namespaces_or_skip("authenticated_but_unauthorised_publishers_are_refused")
            else {
                return;
            };
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path();
            let rig = unique("sea");
            let b = bundle(dir, "certs", &rig, &ns.addr_a);
            let ep = format!("tls/{}:{PORT}", ns.addr_a);
            // Configs of the generic peer template (no access control of their own, so that nothing
            // but the rig side's access control can stop them).
            let peer = |identity: &str, creds_of: &str, name: &str| {
                let c = b.identity(creds_of).unwrap();
                let text = render(
                    templates::PEER,
                    &rig,
                    &b.dir,
                    identity,
                    &c.user,
                    &c.password,
                )
                .unwrap();
                write_text(&dir.join(name), &text)
            };
            let recorder = b.identity("recorder").unwrap().zenoh_peer.clone();
            let attempts = vec![
                controller_attempt(&b, &ep),
                Attempt {
                    what: "the recorder's identity (may only listen)",
                    source: 21,
                    bus: zenoh_bus(Some(&recorder), std::slice::from_ref(&ep), &[]),
                    authenticated: true,
                },
                Attempt {
                    what: "the bridge's own identity dialling in",
                    source: 22,
                    bus: zenoh_bus(
                        Some(&peer("bridge", "bridge", "as-bridge.json5")),
                        std::slice::from_ref(&ep),
                        &[],
                    ),
                    authenticated: true,
                },
                Attempt {
                    what: "controller certificate with the recorder's user/password",
                    source: 23,
                    bus: zenoh_bus(
                        Some(&peer("controller", "recorder", "mixed.json5")),
                        std::slice::from_ref(&ep),
                        &[],
                    ),
                    authenticated: true,
                },
            ];
            let outcome = run_attempts(&ns, dir, &rig, &rig_listener_bus(&ns, &b), &attempts);
            check(&outcome, &attempts);
            drop(ns);
        },
    );
}

// ---------------------------------------------------------------------------------------------
// Router topology

/// `text` with the client's endless connect retry cut to 3 s: a client that its router refuses
/// would otherwise retry forever inside `zenoh::open` (right for a deployed node, which systemd
/// does not restart while it keeps trying; a test must end).
fn give_up_after_3_s(text: &str) -> String {
    assert!(
        text.contains("timeout_ms: -1"),
        "router-client.json5 changed"
    );
    text.replace("timeout_ms: -1", "timeout_ms: 3000")
}

#[test]
fn router_topology_carries_the_authorised_identities_only() {
    alone(
        "router_topology_carries_the_authorised_identities_only",
        || {
            let Some(ns) =
                namespaces_or_skip("router_topology_carries_the_authorised_identities_only")
            else {
                return;
            };
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path();
            let rig = unique("ser");
            let b = bundle(dir, "certs", &rig, &ns.addr_a);
            // The router as shipped: `sbw router` with the router.json5 `sbw certs` rendered, unchanged
            // (its listener tls/0.0.0.0:7447 is netns A's own).
            let shipped_router = std::fs::read_to_string(&b.zenoh_router).unwrap();
            assert!(shipped_router.contains("tls/0.0.0.0:7447"));
            let (router, ep) = start_router(&ns, &b, dir);
            let client = |id: &str| b.identity(id).unwrap().zenoh_client.clone();
            let file = |name: &str, text: &str| write_text(&dir.join(name), text);
            let ctrl_text = std::fs::read_to_string(client("controller")).unwrap();
            let no_cert = file(
                "client-no-cert.json5",
                &give_up_after_3_s(&without_lines(
                    &ctrl_text,
                    &["connect_private_key", "connect_certificate"],
                )),
            );
            let wrong_pw = file(
                "client-wrong-password.json5",
                &give_up_after_3_s(
                    &ctrl_text.replace(&b.identity("controller").unwrap().password, "not-it"),
                ),
            );
            let attempts = vec![
                Attempt {
                    what: "the controller (router client, authorised)",
                    source: CONTROLLER_SOURCE,
                    bus: client_bus(&client("controller"), &ep),
                    authenticated: true,
                },
                Attempt {
                    what: "the recorder via the router (may only listen)",
                    source: 31,
                    bus: client_bus(&client("recorder"), &ep),
                    authenticated: true,
                },
                Attempt {
                    what: "the operator via the router (control, never torque)",
                    source: 32,
                    bus: client_bus(&client("operator"), &ep),
                    authenticated: true,
                },
                Attempt {
                    what: "router client without a client certificate",
                    source: 33,
                    bus: client_bus(&no_cert, &ep),
                    authenticated: false,
                },
                Attempt {
                    what: "router client with a wrong password",
                    source: 34,
                    bus: client_bus(&wrong_pw, &ep),
                    authenticated: false,
                },
            ];
            let rig_bus = client_bus(&client("bridge"), &ep);
            let outcome = run_attempts(&ns, dir, &rig, &rig_bus, &attempts);
            check(&outcome, &attempts);
            stop_router(router);
            drop(ns);
        },
    );
}

// ---------------------------------------------------------------------------------------------
// The closed loop

fn node_config(
    name: &str,
    id: u32,
    rig: &str,
    scenario: &Path,
    bus: &BusConfig,
    extra: &str,
) -> String {
    #[derive(serde::Serialize)]
    struct Head<'a> {
        name: &'a str,
        rig: &'a str,
        node_id: u32,
        scenario: &'a Path,
        bus: &'a BusConfig,
    }
    let head = toml::to_string(&Head {
        name,
        rig,
        node_id: id,
        scenario,
        bus,
    })
    .unwrap();
    // The rig side is the plant (1) or the bridge (10), the controller is 2.
    let sources = "[sources]\nsensor = [1, 10]\ncommand = [2]\n";
    format!("{head}\n{sources}{extra}")
}

/// What a node killed by SIGILL / SIGSEGV most likely hit.
fn crash_note(st: std::process::ExitStatus) -> &'static str {
    use std::os::unix::process::ExitStatusExt as _;
    match st.signal() {
        Some(4 | 11) => {
            " (SIGILL/SIGSEGV: most likely zenoh-link-tls 1.10's data race on the rustls \
             connection, eclipse-zenoh/zenoh#2557; see deploy/README.md, \"Known defect\")"
        }
        _ => "",
    }
}

/// Forwards the child's stderr to ours and signals once a line contains `needle`.
fn log_line(g: &mut Guard, needle: &'static str) -> std::sync::mpsc::Receiver<()> {
    use std::io::BufRead as _;
    let err = g
        .child
        .as_mut()
        .unwrap()
        .stderr
        .take()
        .expect("stderr piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(err).lines() {
            let Ok(line) = line else { break };
            eprintln!("{line}");
            if line.contains(needle) {
                let _ = tx.send(());
            }
        }
    });
    rx
}

/// hil-sine cut to this long for the bridge loop (as bench_loop.rs).
const SECONDS: f64 = 4.0;
/// The bounds of bench_loop.rs on the measured-angle error over the 4 s (open loop: MAE 0.3,
/// RMSE 0.21 rad; the closed loop over iceoryx2 measured 0.07 / 0.05 rad).
const MAE_BOUND: f64 = 0.15;
const RMSE_BOUND: f64 = 0.10;

/// A shipped node config (`NodeConfig` format) loaded, changed by `edit`, written to `out`.
fn shipped_node(rel: &str, out: &Path, edit: impl FnOnce(&mut sbw_nodes::NodeConfig)) -> PathBuf {
    let mut c =
        sbw_nodes::NodeConfig::load(&shipped(rel)).unwrap_or_else(|e| panic!("{rel}: {e:#}"));
    edit(&mut c);
    write_text(out, &toml::to_string(&c).unwrap())
}

#[test]
fn closed_loop_over_mutual_tls() {
    alone("closed_loop_over_mutual_tls", || {
        let Some(ns) = namespaces_or_skip("closed_loop_over_mutual_tls") else {
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let rig = unique("sel");
        let b = bundle(dir, "certs", &rig, &ns.addr_a);
        let scenario = short_hil_sine(dir, SECONDS);
        let ep = format!("tls/{}:{PORT}", ns.addr_a);
        let result = dir.join("bridge-result.json");
        let exe = PathBuf::from(env!("CARGO_BIN_EXE_sbw"));
        let spawn = |which: &str, args: &[&str], cfg: &Path, what: &str| {
            let mut c = ns.command(which, &exe);
            c.args(args).arg("--config").arg(cfg);
            c.env("RUST_LOG", "warn").stdout(Stdio::null());
            Guard::spawn(c, what)
        };

        // Netns A, its own loopback: the emulated drive and angle sensor (Modbus TCP).
        let modbus_port = free_ports(1);
        let modbus = format!("127.0.0.1:{modbus_port}");
        let emulator_cfg = emulator_config(dir, &scenario, &Link::Tcp(modbus_port));
        let emulator = spawn(
            &ns.a,
            &["emulator"],
            &emulator_cfg,
            "sbw emulator in netns A",
        );
        probe(&ns, &ns.a, &modbus, dir);

        // Netns A: the bridge, from the shipped bench-PC config, listening on A's veth address.
        let zenoh = b.identity("bridge").unwrap().zenoh_peer.clone();
        let bridge_cfg = bridge_tls_config(dir, &rig, modbus, &ep, zenoh, &scenario, &result);
        let bridge = spawn(
            &ns.a,
            &["node", "bridge"],
            &bridge_cfg,
            "sbw node bridge in netns A",
        );
        // The bridge's TLS listener is up (seen from the control machine's side).
        probe(&ns, &ns.b, &format!("{}:{PORT}", ns.addr_a), dir);

        // Netns B: the controller and the operator's console, from the shipped control-machine
        // configs, dialling the bridge.
        let ctrl_cfg = shipped_node(
            "deploy/nodes/controller-tls.toml",
            &dir.join("controller.toml"),
            |c| {
                c.rig = rig.clone();
                c.scenario = scenario.clone();
                c.controller_kind = Some(sbw_sim::ControllerKind::Ait2fls);
                c.bus.zenoh.connect = vec![ep.clone()];
                c.bus.zenoh.config_file =
                    Some(b.identity("controller").unwrap().zenoh_peer.clone());
            },
        );
        // The operator starts the loop once the controller says "controller ready" (deploy/README.md:
        // `journalctl -u sbw-controller`). Earlier, the bridge would arm the drive at the Start and
        // then wait for the controller's subscription with the command watchdog already running:
        // more than watchdog_disable_ms (200 ms) of that and the drive is disabled from sample 0.
        let mut c = ns.command(&ns.b, &exe);
        c.args(["node", "controller", "--config"]).arg(&ctrl_cfg);
        c.env("RUST_LOG", "warn,sbw=info")
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut controller = Guard::spawn(c, "sbw node controller in netns B");
        let ready = log_line(&mut controller, "controller ready");
        assert!(
            ready.recv_timeout(Duration::from_secs(120)).is_ok(),
            "the controller did not log \"controller ready\" within 120 s"
        );
        let operator_cfg = shipped_node(
            "deploy/systemd/operator-tls.toml",
            &dir.join("operator.toml"),
            |c| {
                c.rig = rig.clone();
                c.bus.zenoh.connect = vec![ep.clone()];
                c.bus.zenoh.config_file = Some(b.identity("operator").unwrap().zenoh_peer.clone());
            },
        );
        let mut start = ns.command(&ns.b, &exe);
        start
            .args(["control", "start", "--wait-s", "60", "--config"])
            .arg(&operator_cfg);
        let (st, _) = run_to_end(
            start,
            "sbw control start (operator, netns B)",
            Duration::from_secs(120),
        );
        assert!(st.success(), "sbw control start failed: {st}");

        let out = bridge.wait(Duration::from_secs(300));
        assert!(
            out.status.success(),
            "bridge failed: {:?}{}",
            out.status,
            crash_note(out.status)
        );
        // The bridge stopped after the scenario's periods; the controller runs until stopped, as
        // `systemctl stop sbw-controller` does: SIGTERM, exit 0.
        controller.signal("TERM");
        let out = controller.wait(Duration::from_secs(60));
        assert!(
            out.status.success(),
            "controller failed: {:?}{}",
            out.status,
            crash_note(out.status)
        );
        drop(emulator);

        check_closed_loop(&result);
        drop(ns);
    });
}

#[test]
fn simulated_plant_over_mutual_tls_equals_sbw_sim() {
    alone("simulated_plant_over_mutual_tls_equals_sbw_sim", || {
        let Some(ns) = namespaces_or_skip("simulated_plant_over_mutual_tls_equals_sbw_sim") else {
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let rig = unique("sep");
        let b = bundle(dir, "certs", &rig, &ns.addr_a);
        let scenario = short_scenario(dir);
        let sim = sim_json(&scenario);
        let ep = format!("tls/{}:{PORT}", ns.addr_a);
        let result = dir.join("result.json");

        // Rig side: the simulated plant with the bridge's identity and config.
        let plant_bus = zenoh_bus(
            Some(&b.identity("bridge").unwrap().zenoh_peer),
            &[],
            std::slice::from_ref(&ep),
        );
        let plant_cfg = write_text(
            &dir.join("plant.toml"),
            &node_config(
                "plant",
                1,
                &rig,
                &scenario,
                &plant_bus,
                &format!(
                    "[plant]\nmode = \"lockstep\"\nstart = \"ready\"\nwait_for = [\"controller\"]\nsettle_ms = 500\nresult = \"{}\"\n",
                    result.display()
                ),
            ),
        );
        let ctrl_bus = zenoh_bus(
            Some(&b.identity("controller").unwrap().zenoh_peer),
            &[ep],
            &[],
        );
        let ctrl_cfg = write_text(
            &dir.join("controller.toml"),
            // Lockstep: no SafeStop on a late sample (a SafeStop command would answer no sample).
            &node_config(
                "controller",
                2,
                &rig,
                &scenario,
                &ctrl_bus,
                "[controller]\nsafe_after_missed = 0\n",
            ),
        );
        let exe = PathBuf::from(env!("CARGO_BIN_EXE_sbw"));
        let mut p = ns.command(&ns.a, &exe);
        p.args(["node", "plant", "--config"]).arg(&plant_cfg);
        p.stdout(Stdio::null());
        let plant = Guard::spawn(p, "plant (bridge identity) in netns A");
        let mut c = ns.command(&ns.b, &exe);
        c.args(["node", "controller", "--config"]).arg(&ctrl_cfg);
        c.stdout(Stdio::null());
        let controller = Guard::spawn(c, "controller in netns B");

        let out = plant.wait(Duration::from_secs(600));
        assert!(out.status.success(), "plant failed: {:?}", out.status);
        // The plant's Stop does not pass the access control (only the operator may put
        // `control`): the controller is stopped as `systemctl stop` would.
        controller.signal("TERM");
        let out = controller.wait(Duration::from_secs(60));
        assert!(out.status.success(), "controller failed: {:?}", out.status);

        let text = std::fs::read_to_string(&result).expect("plant result");
        let r: sbw_nodes::result::PlantResult = serde_json::from_str(&text).unwrap();
        eprintln!(
            "lockstep plant over mTLS across namespaces: {} steps, {:.0} steps/s, round trip p50 {:.0} µs, p99 {:.0} µs",
            r.steps,
            r.steps_per_s(),
            r.rtt.p50_us,
            r.rtt.p99_us
        );
        let mut got =
            serde_json::to_value(sbw_sim::output::SimJson::of(&r.to_run_result())).unwrap();
        got.as_object_mut().unwrap().remove("wall_s");
        assert_eq!(got, sim, "the loop over TLS differs from sbw sim");
        drop(ns);
    });
}

/// The shipped bench-PC bridge config (deploy/systemd/bridge-tls.toml) for this rig: the drive
/// at `modbus`, listening on `ep` with the bridge's Zenoh identity, scored against `scenario`.
fn bridge_tls_config(
    dir: &Path,
    rig: &str,
    modbus: String,
    ep: &str,
    zenoh: PathBuf,
    scenario: &Path,
    result: &Path,
) -> PathBuf {
    use sbw_bridge::modbus::Endpoint;
    use sbw_nodes::bridge::BridgeNodeConfig;
    use sbw_runtime::StartPolicy;
    let (mut bc, _map) = BridgeNodeConfig::load(&shipped("deploy/systemd/bridge-tls.toml"))
        .unwrap_or_else(|e| panic!("deploy/systemd/bridge-tls.toml: {e}"));
    bc.rig = rig.to_owned();
    bc.drive.endpoint = Endpoint::Tcp { address: modbus };
    bc.bus.zenoh.listen = vec![ep.to_owned()];
    bc.bus.zenoh.config_file = Some(zenoh);
    // Started by the operator's Control::Start, which also arms the drive: the run is scored
    // from sample 0 with the drive enabled (with start = "immediately" the periods before the
    // operator's Enable would be scored with the drive off).
    bc.start = StartPolicy::Control;
    bc.enable_on_start = true;
    bc.start_timeout_s = 120.0;
    bc.scenario = Some(scenario.to_owned());
    bc.controller = Some("ait2fls".into());
    bc.result = Some(result.to_owned());
    write_text(&dir.join("bridge.toml"), &toml::to_string(&bc).unwrap())
}

/// The bridge's result of the closed loop over mTLS: every period, within the bounds.
fn check_closed_loop(result: &Path) {
    let text = std::fs::read_to_string(result).expect("bridge result");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let f = |path: &[&str]| {
        path.iter()
            .fold(&v, |x, p| &x[*p])
            .as_f64()
            .unwrap_or_else(|| panic!("{path:?} missing: {text}"))
    };
    let steps = f(&["steps"]);
    let (mae, rmse) = (
        f(&["metrics", "overall", "mae"]),
        f(&["metrics", "overall", "rmse"]),
    );
    let commands = f(&["bridge", "commands"]);
    eprintln!(
        "bridge + emulator (netns A) and controller (netns B) over mTLS, {SECONDS} s of hil-sine at 1 kHz: \
         {steps} periods, MAE {mae:.4} rad, RMSE {rmse:.4} rad (measured angle); {commands} commands received, \
         {} late, {} deadline misses; command round trip over TLS p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; \
         Modbus read_angle p50 {:.0} µs; final state {}",
        f(&["bridge", "late_commands"]),
        f(&["bridge", "deadline_misses"]),
        f(&["bridge", "command_rtt", "p50_us"]),
        f(&["bridge", "command_rtt", "p99_us"]),
        f(&["bridge", "command_rtt", "max_us"]),
        f(&["bridge", "drive_modbus", "read_angle", "p50_us"]),
        v["bridge"]["final_state"]
    );
    assert_eq!(v["scenario"], "hil-sine");
    assert_eq!(v["controller"], "ait2fls");
    assert_eq!(
        steps,
        SECONDS / 1e-3,
        "every period of the scenario: {text}"
    );
    assert_eq!(v["interrupted"], false, "{text}");
    assert!(
        commands > 0.9 * steps,
        "the bridge received {commands} commands in {steps} periods: {text}"
    );
    assert_eq!(f(&["bridge", "e2e", "corrupt"]), 0.0, "{text}");
    assert!(mae < MAE_BOUND, "MAE {mae} rad (bound {MAE_BOUND}): {text}");
    assert!(
        rmse < RMSE_BOUND,
        "RMSE {rmse} rad (bound {RMSE_BOUND}): {text}"
    );
    assert!(rmse > 0.0 && rmse <= mae);
}
