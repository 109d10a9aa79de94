//! Golden byte vectors: the wire format cannot drift silently. The vectors were produced by the
//! independent Python implementation `schemas/python/sbw_wire` (written from WIRE.md alone);
//! if a change here is intended, bump `SCHEMA_VERSION`, update WIRE.md, the Python module and these.

use sbw_schemas::*;

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn check<M: Message + PartialEq>(msg: M, meta: FrameMeta, golden: &str) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(&msg, &meta, &mut buf).unwrap();
    let want = hex(golden);
    assert_eq!(
        &buf[..n],
        &want[..],
        "encoding of {msg:?} drifted from the golden vector"
    );
    let (h, back) = decode::<M>(&want).unwrap();
    assert_eq!(back, msg);
    assert_eq!(
        (h.source, h.sequence, h.sim_time_ns, h.mono_time_ns),
        (
            meta.source,
            meta.sequence,
            meta.sim_time_ns,
            meta.mono_time_ns
        )
    );
    assert_eq!(h.schema_version, SCHEMA_VERSION);
    assert_eq!(h.data_id, M::SIGNAL.data_id());
}

fn meta(source: u32, sequence: u32, sim_time_ns: u64, mono_time_ns: u64) -> FrameMeta {
    FrameMeta {
        source,
        sequence,
        sim_time_ns,
        mono_time_ns,
    }
}

#[test]
fn golden_sensor_sample() {
    check(
        SensorSample {
            steering_angle: 0.3,
            motor_angle: Some(5.25),
            motor_velocity: None,
            status: SensorStatus::Ok,
            friction_torque: Some(-1.5),
        },
        meta(1, 42, 4_200_000, 123_456_789_012),
        "03011c00010000002a0000004016400000000000141a99be1c0000001edafd8e333333333333d33f010000000000001540000001000000000000f8bf",
    );
}

#[test]
fn golden_actuator_command() {
    check(
        ActuatorCommand {
            torque: -12.5,
            mode: CommandMode::Run,
            answers: 42,
        },
        meta(2, 300, 4_200_000, 123_456_799_999),
        "03020a00020000002c0100004016400000000000ff4499be1c0000001d76fc6b00000000000029c0002a",
    );
}

#[test]
fn golden_reference_sample() {
    check(
        ReferenceSample {
            delta_d: 0.125,
            delta_d_dot: 0.05,
            delta_d_ddot: -0.02,
        },
        meta(3, 0, 0, 1),
        "03031800030000000000000000000000000000000100000000000000e0d9b387000000000000c03f9a9999999999a93f7b14ae47e17a94bf",
    );
}

#[test]
fn golden_controller_telemetry() {
    check(
        ControllerTelemetry {
            answers: 70_000,
            e: -0.001,
            y_tilde: 0.0005,
            e_hat: [-0.0012, 0.03],
            tau_c: 1.5,
            tau_r: -0.25,
            tau_sm: 1.25,
            theta: Theta::from_slice(&[-420.0, -210.0, 0.0, 210.0, 420.0]).unwrap(),
            zeta: 0.0,
            varpi_hat: 0.0,
            sigma: 0.001,
            compute_time_ns: 1500,
        },
        meta(2, 70_000, 7_000_000_000, 1 << 40),
        "03047e00020000007011010000863ba101000000000000000001000026668f41f0a204fca9f1d24d6250bffca9f1d24d62403f613255302aa953bfb81e85eb51b89e3f000000000000f83f000000000000d0bf000000000000f43f050000000000407ac00000000000406ac000000000000000000000000000406a400000000000407a4000000000000000000000000000000000fca9f1d24d62503fdc0b",
    );
}

#[test]
fn golden_node_status() {
    check(
        NodeStatus {
            role: NodeRole::Controller,
            state: NodeState::Running,
            heartbeat: 7,
            uptime_ms: 1234,
            published: 5000,
            e2e: E2eCounters {
                ok: 4999,
                repeated: 0,
                wrong_sequence: 0,
                corrupt: 3,
                stale: 0,
                wrong_version: 0,
                lost: 1,
                foreign: 2,
            },
            deadline_misses: 0,
            late: 2,
            timeouts: 4,
            interventions: Interventions {
                torque_limited: 0,
                slew_limited: 1,
                soft_limit_blocked: 2,
                no_angle: 0,
                watchdog_zero: 4,
                watchdog_disable: 5,
                estops: 0,
                drive_faults: 7,
                enable_refused: 8,
                rejected_non_finite: 0,
                rejected_stale: 10,
                ignored_not_armed: 11,
                controller_safe_requests: 0,
            },
        },
        meta(2, 6, 0, 99),
        "030620000200000006000000000000000000000063000000000000002030266d010207d2098827872700000300000102000204000102000405000708000a0b00",
    );
}

#[test]
fn golden_control() {
    check(
        Control {
            command: ControlCommand::EStop,
            target: Some(2),
        },
        meta(100, u32::MAX, 0, 5),
        "0305030064000000ffffffff00000000000000000500000000000000dbc3af74040102",
    );
}

#[test]
fn worked_example_of_wire_md() {
    // WIRE.md section 5 prints this frame byte by byte, CRC included.
    let f = hex(
        "03011c00010000002a0000004016400000000000141a99be1c0000001edafd8e333333333333d33f010000000000001540000001000000000000f8bf",
    );
    assert_eq!(&f[28..32], &[0x1e, 0xda, 0xfd, 0x8e]);
    assert_eq!(frame_crc(&f[..HEADER_LEN], &f[HEADER_LEN..]), 0x8efd_da1e);
}

/// `python3 -m ARGS` in schemas/python (CI installs python3: a missing one fails).
fn python(args: &[&str]) -> std::process::Output {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/python");
    let out = std::process::Command::new("python3")
        .args(["-m"])
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| panic!("python3 not runnable ({e}): install python3"));
    assert!(
        out.status.success(),
        "python3 -m {}: {}{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The Python package's own tests pass.
#[test]
fn python_package_tests_pass() {
    let out = python(&["unittest", "discover", "-s", "tests"]);
    let report = String::from_utf8_lossy(&out.stderr);
    assert!(report.contains("OK"), "{report}");
}

/// The Python reference module still prints exactly these vectors.
#[test]
fn python_reference_module_agrees() {
    let out = python(&["sbw_wire"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let this = include_str!("golden.rs");
    let mut n = 0;
    for line in text.lines() {
        let (_, hex) = line.split_once(": ").unwrap();
        assert!(
            this.contains(&format!("\"{hex}\"")),
            "python vector {line} not in golden.rs"
        );
        n += 1;
    }
    assert_eq!(n, 6);
}

/// WIRE.md and the Python module state the version the crate writes, everywhere they state one.
#[test]
fn wire_md_and_python_state_the_crates_version() {
    let doc = include_str!("../WIRE.md");
    let v = SCHEMA_VERSION;
    for needle in [
        format!("# sbw wire format (schema version {v})"),
        format!("| schema_version | {v} for this document |"),
        format!("`schema_version` ≠ {v} → **WRONG_VERSION**"),
        format!("{v:02x} 01 1c 00"),
    ] {
        assert!(doc.contains(&needle), "WIRE.md does not say {needle:?}");
    }
    let python = include_str!("../python/sbw_wire/__init__.py");
    assert!(
        python.contains(&format!("\nSCHEMA_VERSION = {v}\n")),
        "sbw_wire's SCHEMA_VERSION is not {v}"
    );
}
