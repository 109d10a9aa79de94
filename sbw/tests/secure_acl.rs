//! Least privilege on the secured link: every topic × identity × (put, receive), for the
//! peer-to-peer and the router topology, with the Zenoh configs `sbw certs` rendered.
//!
//! Each identity (bridge, controller, recorder, operator, and a second process holding the
//! bridge's certificate) is this test binary re-executed in a network namespace: it subscribes
//! to the whole rig (`sbw/<rig>/**`), puts a frame on every topic every 5 ms for 3 s, and
//! writes what it received, per topic and sender. The expectation is the table below
//! ([`may_put`], [`may_receive`]): only the operator puts `control`, only the controller
//! `command`, only the rig side `sensor`; each identity its own status; the recorder receives
//! the whole rig through the router. Every allowed pair must arrive (so the test hears what it
//! should), every other must not. Needs root and `ip netns`: skipped with a message elsewhere.

#[path = "bench_support.rs"]
mod support;

#[path = "support/secure.rs"]
mod secure;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sbw_bus::{BusConfig, ZenohTransport};
use sbw_schemas::{Signal, Topic};
use secure::*;
use support::*;

/// The topics of a rig, after `sbw/<rig>/`.
const TOPICS: [&str; 10] = [
    "sensor",
    "command",
    "reference",
    "telemetry",
    "control",
    "status/bridge",
    "status/plant",
    "status/controller",
    "status/recorder",
    "status/operator",
];

/// The identities; `bridge2` is a second process holding the bridge's certificate and
/// password (a copied bench PC), which the access control knows no policy for.
const IDS: [&str; 5] = ["bridge", "controller", "recorder", "operator", "bridge2"];

/// What `id` may put on the rig (both topologies).
fn may_put(id: &str, topic: &str) -> bool {
    match id {
        "bridge" => matches!(
            topic,
            "sensor" | "reference" | "status/bridge" | "status/plant"
        ),
        "controller" => matches!(topic, "command" | "telemetry" | "status/controller"),
        "recorder" => topic == "status/recorder",
        "operator" => matches!(topic, "control" | "status/operator"),
        _ => false,
    }
}

/// What the router delivers to `id`.
fn may_receive(id: &str, topic: &str) -> bool {
    let status = topic.starts_with("status/");
    match id {
        "bridge" => status || matches!(topic, "command" | "control"),
        "controller" => status || matches!(topic, "sensor" | "reference" | "control"),
        "recorder" => true,
        "operator" => status,
        _ => false,
    }
}

/// Peer-to-peer: the rig side (bridge) listens and every other identity dials it; peers do
/// not forward, so a dialling identity hears the rig side only.
fn peer_expected(sender: &str, receiver: &str, topic: &str) -> bool {
    match (sender, receiver) {
        ("bridge", r) => r != "bridge2" && may_put("bridge", topic),
        (s, "bridge") => may_put(s, topic),
        _ => false,
    }
}

/// Router: `sender`'s put reaches `receiver` when both ends are allowed.
fn router_expected(sender: &str, receiver: &str, topic: &str) -> bool {
    may_put(sender, topic) && may_receive(receiver, topic)
}

fn key(rig: &str, topic: &str) -> String {
    match topic.strip_prefix("status/") {
        Some(node) => Topic::status(rig, node).unwrap().as_str().to_owned(),
        None => {
            let signal = match topic {
                "sensor" => Signal::Sensor,
                "command" => Signal::Command,
                "reference" => Signal::Reference,
                "telemetry" => Signal::Telemetry,
                _ => Signal::Control,
            };
            Topic::new(rig, signal).unwrap().as_str().to_owned()
        }
    }
}

/// Not a test of its own: the identity processes of the tests below.
#[test]
#[ignore = "helper process of the secure_acl tests (they start it inside a namespace)"]
fn helper() {
    let role = std::env::var(ROLE).expect("SBW_SECURE_ROLE: run only by the secure_acl tests");
    if role == "probe" {
        probe_role();
        return;
    }
    let env = |k: &str| std::env::var(k).unwrap_or_else(|_| panic!("{k} not set"));
    let bus = BusConfig::from_toml(&std::fs::read_to_string(env(BUS)).unwrap()).unwrap();
    let sender: u32 = env(SOURCE).parse().unwrap();
    identity_role(
        &bus,
        &env(RIG),
        sender,
        Path::new(&env(STOP)),
        &PathBuf::from(env(OUT)),
    );
}

/// Subscribes to the rig, waits for a peer or router (30 s) and a moment for the
/// declarations, puts on every topic every 5 ms for 3 s (payload: the sender's index), keeps
/// receiving until `stop` exists (120 s at most), then writes "topic sender count" lines.
fn identity_role(bus: &BusConfig, rig: &str, sender: u32, stop: &Path, out: &Path) {
    use zenoh::Wait as _;
    let transport = ZenohTransport::new(bus).expect("session");
    let session = transport.session().clone();
    let sensor = key(rig, "sensor");
    let prefix = sensor.strip_suffix("sensor").unwrap().to_owned();
    let sub = session
        .declare_subscriber(format!("{prefix}**"))
        .wait()
        .expect("subscriber");
    let peers = || {
        let info = session.info();
        info.peers_zid().wait().count() + info.routers_zid().wait().count()
    };
    let until = Instant::now() + Duration::from_secs(30);
    while peers() == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::fs::write(out.with_extension("ready"), "ready").unwrap();
    let mut seen: BTreeMap<(String, u32), u64> = BTreeMap::new();
    let drain = |seen: &mut BTreeMap<(String, u32), u64>| {
        while let Ok(Some(s)) = sub.try_recv() {
            let bytes = s.payload().to_bytes();
            let Ok(b) = <[u8; 4]>::try_from(&bytes[..]) else {
                continue;
            };
            let topic = s.key_expr().as_str().trim_start_matches(&prefix).to_owned();
            *seen.entry((topic, u32::from_le_bytes(b))).or_default() += 1;
        }
    };
    // Every identity's subscription has to reach every other before the puts count.
    let start = Instant::now() + Duration::from_secs(2);
    while Instant::now() < start {
        drain(&mut seen);
        std::thread::sleep(Duration::from_millis(5));
    }
    let end = Instant::now() + Duration::from_secs(3);
    while Instant::now() < end {
        for t in TOPICS {
            let _ = session
                .put(key(rig, t), sender.to_le_bytes().to_vec())
                .wait();
        }
        drain(&mut seen);
        std::thread::sleep(Duration::from_millis(5));
    }
    let bound = Instant::now() + Duration::from_secs(120);
    while !stop.exists() && Instant::now() < bound {
        drain(&mut seen);
        std::thread::sleep(Duration::from_millis(5));
    }
    drain(&mut seen);
    let text: String = seen
        .iter()
        .map(|((t, s), n)| format!("{t} {s} {n}\n"))
        .collect();
    std::fs::write(out, text).unwrap();
}

/// One identity to start: its name, namespace and bus config.
struct Party {
    id: &'static str,
    netns: String,
    bus: BusConfig,
}

/// (topic, sender index, receiver) → frames received.
type Seen = BTreeMap<(String, usize, &'static str), u64>;

/// Starts every party at once, lets them run, stops them, and reads what each received.
fn run_parties(ns: &Netns, dir: &Path, rig: &str, parties: &[Party]) -> Seen {
    let stop = dir.join("parties.stop");
    let mut running = Vec::new();
    for p in parties {
        let sender = IDS.iter().position(|i| *i == p.id).unwrap();
        let bus_path = write_text(
            &dir.join(format!("{}-bus.toml", p.id)),
            &p.bus.to_toml().unwrap(),
        );
        let out = dir.join(format!("{}-seen.txt", p.id));
        let mut c = helper_command(ns, &p.netns, "identity", &bus_path, rig, &out);
        c.env(SOURCE, sender.to_string()).env(STOP, &stop);
        running.push((Guard::spawn(c, p.id), out, p.id));
    }
    // Puts end 35 s after the start at the latest (30 s for a link, 2 s, 3 s of puts).
    let deadline = Instant::now() + Duration::from_secs(90);
    for (_, out, id) in &running {
        while !out.with_extension("ready").exists() {
            assert!(Instant::now() < deadline, "{id} was not up within 90 s");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    std::thread::sleep(Duration::from_secs(6));
    std::fs::write(&stop, "stop").unwrap();
    let mut seen = Seen::new();
    for (g, out, id) in running {
        let st = g.wait(Duration::from_secs(120)).status;
        assert!(st.success(), "{id} failed: {st}");
        for line in std::fs::read_to_string(&out).unwrap().lines() {
            let mut it = line.split_whitespace();
            let (t, s, n) = (it.next().unwrap(), it.next().unwrap(), it.next().unwrap());
            seen.insert((t.to_owned(), s.parse().unwrap(), id), n.parse().unwrap());
        }
    }
    seen
}

/// Every (sender, receiver, topic) of two different parties against `expected`: allowed pairs carry > 100 of the ~600
/// frames, every other pair none. Prints the whole matrix first.
fn check_matrix(seen: &Seen, parties: &[Party], expected: impl Fn(&str, &str, &str) -> bool) {
    let mut wrong = Vec::new();
    for (si, sender) in IDS.iter().enumerate() {
        // (a session hears its own puts locally, past any access control)
        for r in parties.iter().filter(|r| r.id != *sender) {
            for t in TOPICS {
                let n = seen.get(&(t.to_owned(), si, r.id)).copied().unwrap_or(0);
                let want = expected(sender, r.id, t);
                eprintln!(
                    "  {sender:>10} -> {:<10} {t:<18} {n:>5} (allowed {want})",
                    r.id
                );
                if want && n <= 100 || !want && n > 0 {
                    wrong.push(format!(
                        "{sender} put {t}: {} received {n}, allowed {want}",
                        r.id
                    ));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "access control differs from the table:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn peer_topology_grants_each_identity_its_job_only() {
    let Some(ns) = namespaces_or_skip("peer_topology_grants_each_identity_its_job_only") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let rig = unique("sap");
    let b = bundle(dir, "certs", &rig, &ns.addr_a);
    let ep = format!("tls/{}:{PORT}", ns.addr_a);
    let peer = |id: &str| b.identity(id).unwrap().zenoh_peer.clone();
    let dial = |id: &'static str, file: PathBuf| Party {
        id,
        netns: ns.b.clone(),
        bus: zenoh_bus(Some(&file), std::slice::from_ref(&ep), &[]),
    };
    let mut parties = vec![Party {
        id: "bridge",
        netns: ns.a.clone(),
        bus: zenoh_bus(Some(&peer("bridge")), &[], std::slice::from_ref(&ep)),
    }];
    for id in ["controller", "recorder", "operator"] {
        parties.push(dial(id, peer(id)));
    }
    parties.push(dial("bridge2", peer("bridge")));
    let seen = run_parties(&ns, dir, &rig, &parties);
    check_matrix(&seen, &parties, peer_expected);
    drop(ns);
}

#[test]
fn router_topology_grants_each_identity_its_job_only() {
    let Some(ns) = namespaces_or_skip("router_topology_grants_each_identity_its_job_only") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let rig = unique("sar");
    let b = bundle(dir, "certs", &rig, &ns.addr_a);
    let (router, ep) = start_router(&ns, &b, dir);
    let client = |id: &str| b.identity(id).unwrap().zenoh_client.clone();
    let mut parties: Vec<Party> = ["bridge", "controller", "recorder", "operator"]
        .into_iter()
        .map(|id| Party {
            id,
            netns: ns.b.clone(),
            bus: client_bus(&client(id), &ep),
        })
        .collect();
    parties.push(Party {
        id: "bridge2",
        netns: ns.b.clone(),
        bus: client_bus(&client("bridge"), &ep),
    });
    let seen = run_parties(&ns, dir, &rig, &parties);
    stop_router(router);
    // Two clients with one identity: the router cannot tell them apart, so both get the
    // bridge's rights; what matters is that neither gets more.
    let expected = |s: &str, r: &str, t: &str| {
        router_expected(s.trim_end_matches('2'), r.trim_end_matches('2'), t)
    };
    check_matrix(&seen, &parties, expected);
    drop(ns);
}
