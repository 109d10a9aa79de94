//! `sbw run --live`: a client of the Foxglove WebSocket protocol (`foxglove.sdk.v1`, formerly
//! `foxglove.websocket.v1`; spoken here from its specification: JSON `serverInfo` /
//! `advertise` / `subscribe`, binary message data) connects during a lockstep run, subscribes to the loop's topics and decodes
//! their messages through the schemas the server advertises. The run's recording stays
//! complete: the viewer is not on the control path.

#[path = "run_support.rs"]
mod support;

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use base64::Engine as _;
use sbw_nodes::recorder::{Envelope, decode_message, message_descriptor};
use sbw_schemas::{ReferenceSample, SensorSample};
use support::*;
use tungstenite::client::IntoClientRequest as _;
use tungstenite::{Message, WebSocket};

const LONG: Duration = Duration::from_secs(600);
const STEPS: u64 = 200_000;

/// One advertised channel: id, schema name, descriptor set.
#[derive(Debug, Clone)]
struct Advertised {
    id: u64,
    schema_name: String,
    schema: Vec<u8>,
}

/// Connects to `addr` with the protocol's subprotocol, retrying until the server is up.
fn connect(addr: &str, timeout: Duration) -> WebSocket<TcpStream> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(stream) = TcpStream::connect(addr) {
            stream
                .set_read_timeout(Some(Duration::from_secs(120)))
                .unwrap();
            let mut request = format!("ws://{addr}").into_client_request().unwrap();
            request
                .headers_mut()
                .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
            let (ws, response) = tungstenite::client(request, stream).expect("handshake");
            assert_eq!(
                response.headers()["Sec-WebSocket-Protocol"],
                "foxglove.sdk.v1"
            );
            return ws;
        }
        assert!(
            Instant::now() < deadline,
            "no live view on {addr} within {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Reads `serverInfo` and the `advertise` messages until every topic of `wanted` is known.
fn advertised(ws: &mut WebSocket<TcpStream>, wanted: &[String]) -> BTreeMap<String, Advertised> {
    let mut channels = BTreeMap::new();
    let mut server_info = false;
    while !wanted.iter().all(|t| channels.contains_key(t)) {
        let Message::Text(text) = ws.read().expect("a control message") else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        match v["op"].as_str() {
            Some("serverInfo") => server_info = true,
            Some("advertise") => {
                for c in v["channels"].as_array().expect("channels") {
                    assert_eq!(c["encoding"], "protobuf", "{c}");
                    assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
                    let schema = base64::engine::general_purpose::STANDARD
                        .decode(c["schema"].as_str().expect("schema"))
                        .expect("base64 schema");
                    channels.insert(
                        c["topic"].as_str().expect("topic").to_owned(),
                        Advertised {
                            id: c["id"].as_u64().expect("id"),
                            schema_name: c["schemaName"].as_str().expect("name").to_owned(),
                            schema,
                        },
                    );
                }
            }
            _ => {}
        }
    }
    assert!(server_info, "no serverInfo before the channels");
    channels
}

#[test]
fn a_foxglove_client_sees_the_run_live_and_the_recording_stays_complete() {
    alone(
        "a_foxglove_client_sees_the_run_live_and_the_recording_stays_complete",
        || {
            let dir = tempfile::tempdir().unwrap();
            // 20 s of the paper's loop at 10 kHz: seconds of wall time, long enough to watch.
            let scenario = sbw_bench::short_scenario(dir.path(), 1e-4, STEPS).unwrap();
            let rig = unique("lv");
            let addr = format!("127.0.0.1:{}", free_ports(1));
            let mut c = sbw();
            c.arg("run")
                .arg("deploy/launch/local.toml")
                .arg("--scenario")
                .arg(&scenario)
                .arg("--rig")
                .arg(&rig)
                .arg("--out")
                .arg(dir.path().join("out"))
                .arg("--json")
                .arg("--live")
                .arg(&addr)
                .stdout(std::process::Stdio::piped());
            let run = Guard::spawn(c, "sbw run --live");

            let mut ws = connect(&addr, LONG);
            let (sensor, reference) = (format!("sbw/{rig}/sensor"), format!("sbw/{rig}/reference"));
            let channels = advertised(&mut ws, &[sensor.clone(), reference.clone()]);
            let subscribe = serde_json::json!({
                "op": "subscribe",
                "subscriptions": [
                    {"id": 1, "channelId": channels[&sensor].id},
                    {"id": 2, "channelId": channels[&reference].id},
                ],
            });
            ws.send(Message::text(subscribe.to_string())).unwrap();
            let desc = |topic: &str| {
                let a = &channels[topic];
                message_descriptor(&a.schema_name, &a.schema).expect("advertised schema")
            };
            let (sensor_desc, reference_desc) = (desc(&sensor), desc(&reference));

            // Binary message data: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
            let mut samples: Vec<Envelope<SensorSample>> = Vec::new();
            let mut references: Vec<Envelope<ReferenceSample>> = Vec::new();
            while samples.len() < 10 || references.len() < 10 {
                let Ok(msg) = ws.read() else {
                    break; // the run ended and the server closed the connection
                };
                let Message::Binary(data) = msg else {
                    continue;
                };
                assert_eq!(data[0], 1, "opcode of message data");
                let sub = u32::from_le_bytes(data[1..5].try_into().unwrap());
                let payload = &data[13..];
                match sub {
                    1 => samples
                        .push(decode_message(&sensor_desc, &sensor, payload).expect("decodes")),
                    2 => references.push(
                        decode_message(&reference_desc, &reference, payload).expect("decodes"),
                    ),
                    other => panic!("message for subscription {other}"),
                }
            }
            drop(ws);
            let out = run.wait(LONG);
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "sbw run --live failed: {}",
                out.status
            );

            assert!(
                samples.len() >= 10,
                "{} sensor messages seen live",
                samples.len()
            );
            assert!(
                references.len() >= 10,
                "{} references seen live",
                references.len()
            );
            // Real samples of this run, thinned: the sequence counter moves on, by more than one.
            let seq: Vec<u32> = samples.iter().map(|s| s.header.sequence).collect();
            assert!(seq.windows(2).all(|w| w[1] > w[0]), "{seq:?}");
            assert!(
                (seq[seq.len() - 1] - seq[0]) as usize > 5 * seq.len(),
                "not thinned: {seq:?}"
            );
            assert!(samples.iter().all(|s| s.message.steering_angle.abs() < 1.0));
            // δ_d of the paper's sine, 0.3 rad at most.
            assert!(
                references
                    .iter()
                    .all(|r| r.message.delta_d.abs() <= 0.3 + 1e-12)
            );

            // Meanwhile the recording kept every sample.
            let recording = recording_json(&stdout);
            assert_eq!(recording["complete"], true, "{recording}");
            assert_eq!(
                recording["topics"]["sensor"]["written"],
                STEPS + 1,
                "{recording}"
            );
            assert_eq!(recording["topics"]["sensor"]["lost"], 0, "{recording}");
        },
    );
}
