//! Round trips, worst-case sizes, decode robustness and E2E classification.

use proptest::prelude::*;
use sbw_schemas::*;

fn meta(source: u32, sequence: u32) -> FrameMeta {
    FrameMeta {
        source,
        sequence,
        sim_time_ns: 1_000_000,
        mono_time_ns: 5_000_000_000,
    }
}

fn frame<M: Message>(msg: &M, m: &FrameMeta) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(msg, m, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn finite() -> impl Strategy<Value = f64> {
    prop::num::f64::NORMAL | prop::num::f64::ZERO | prop::num::f64::SUBNORMAL
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop::num::f64::ANY
}

fn sensor() -> impl Strategy<Value = SensorSample> {
    (
        finite(),
        prop::option::of(finite()),
        prop::option::of(finite()),
        0..3u8,
        prop::option::of(finite()),
    )
        .prop_map(|(a, m, v, s, f)| SensorSample {
            steering_angle: a,
            motor_angle: m,
            motor_velocity: v,
            status: [
                SensorStatus::Ok,
                SensorStatus::Degraded,
                SensorStatus::Fault,
            ][s as usize],
            friction_torque: f,
        })
}

fn command() -> impl Strategy<Value = ActuatorCommand> {
    (finite(), 0..3u8, any::<u32>()).prop_map(|(t, m, a)| ActuatorCommand {
        torque: t,
        mode: [
            CommandMode::Run,
            CommandMode::SafeStop,
            CommandMode::Disable,
        ][m as usize],
        answers: a,
    })
}

fn telemetry() -> impl Strategy<Value = ControllerTelemetry> {
    (
        any::<u32>(),
        prop::collection::vec(any_f64(), 8),
        prop::collection::vec(any_f64(), 0..=THETA_CAPACITY),
        any::<u32>(),
    )
        .prop_map(|(answers, f, theta, ct)| ControllerTelemetry {
            answers,
            e: f[0],
            y_tilde: f[1],
            e_hat: [f[2], f[3]],
            tau_c: f[4],
            tau_r: f[5],
            tau_sm: f[6],
            theta: Theta::from_slice(&theta).unwrap(),
            zeta: f[7],
            varpi_hat: -f[7],
            sigma: 0.001,
            compute_time_ns: ct,
        })
}

fn status() -> impl Strategy<Value = NodeStatus> {
    (
        0..6u8,
        0..8u8,
        any::<u32>(),
        prop::collection::vec(any::<u64>(), 12),
    )
        .prop_map(|(r, s, hb, c)| NodeStatus {
            role: [
                NodeRole::Plant,
                NodeRole::Controller,
                NodeRole::Recorder,
                NodeRole::Bridge,
                NodeRole::Launcher,
                NodeRole::Other,
            ][r as usize],
            state: [
                NodeState::Starting,
                NodeState::Ready,
                NodeState::Running,
                NodeState::Degraded,
                NodeState::SafeState,
                NodeState::Stopping,
                NodeState::Stopped,
                NodeState::Fault,
            ][s as usize],
            heartbeat: hb,
            uptime_ms: c[0],
            published: c[1],
            e2e: E2eCounters {
                ok: c[2],
                repeated: c[3],
                wrong_sequence: c[4],
                corrupt: c[5],
                stale: c[6],
                wrong_version: c[7],
                lost: c[8],
                foreign: c[11],
            },
            deadline_misses: c[9],
            late: c[10],
            timeouts: 0,
            interventions: Default::default(),
        })
}

fn bits_eq(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

#[test]
fn worst_case_sizes_fit_max_body_len() {
    let big = f64::MAX;
    let t = ControllerTelemetry {
        answers: u32::MAX,
        theta: Theta::from_slice(&[big; THETA_CAPACITY]).unwrap(),
        compute_time_ns: u32::MAX,
        ..Default::default()
    };
    let n = frame(&t, &meta(u32::MAX, u32::MAX)).len();
    assert_eq!(n, HEADER_LEN + ControllerTelemetry::MAX_BODY_LEN);
    let s = SensorSample {
        motor_angle: Some(1.0),
        friction_torque: Some(1.0),
        motor_velocity: Some(1.0),
        status: SensorStatus::Fault,
        ..Default::default()
    };
    assert_eq!(
        frame(&s, &meta(0, 0)).len(),
        HEADER_LEN + SensorSample::MAX_BODY_LEN
    );
    let c = ActuatorCommand {
        answers: u32::MAX,
        mode: CommandMode::Disable,
        ..Default::default()
    };
    assert_eq!(
        frame(&c, &meta(0, 0)).len(),
        HEADER_LEN + ActuatorCommand::MAX_BODY_LEN
    );
    let st = NodeStatus {
        heartbeat: u32::MAX,
        uptime_ms: u64::MAX,
        published: u64::MAX,
        e2e: E2eCounters {
            ok: u64::MAX,
            repeated: u64::MAX,
            wrong_sequence: u64::MAX,
            corrupt: u64::MAX,
            stale: u64::MAX,
            wrong_version: u64::MAX,
            lost: u64::MAX,
            foreign: u64::MAX,
        },
        deadline_misses: u64::MAX,
        late: u64::MAX,
        role: NodeRole::Other,
        state: NodeState::Fault,
        timeouts: u64::MAX,
        interventions: Interventions {
            torque_limited: u64::MAX,
            slew_limited: u64::MAX,
            soft_limit_blocked: u64::MAX,
            no_angle: u64::MAX,
            watchdog_zero: u64::MAX,
            watchdog_disable: u64::MAX,
            estops: u64::MAX,
            drive_faults: u64::MAX,
            enable_refused: u64::MAX,
            rejected_non_finite: u64::MAX,
            rejected_stale: u64::MAX,
            ignored_not_armed: u64::MAX,
            controller_safe_requests: u64::MAX,
        },
    };
    assert_eq!(
        frame(&st, &meta(0, 0)).len(),
        HEADER_LEN + NodeStatus::MAX_BODY_LEN
    );
    let ctl = Control {
        command: ControlCommand::EStop,
        target: Some(u32::MAX),
    };
    assert_eq!(
        frame(&ctl, &meta(0, 0)).len(),
        HEADER_LEN + Control::MAX_BODY_LEN
    );
    // The bus default `max_message_len` (512) must hold every frame.
    const { assert!(MAX_FRAME_LEN <= 512) };
}

#[test]
fn encode_rejects_small_buffer() {
    let mut buf = [0u8; 40];
    let e = encode(&SensorSample::default(), &meta(1, 1), &mut buf).unwrap_err();
    assert_eq!(
        e,
        EncodeError::BufferTooSmall {
            capacity: 40,
            needed: HEADER_LEN + SensorSample::MAX_BODY_LEN
        }
    );
}

#[test]
fn crc_is_crc32_autosar() {
    assert_eq!(E2E_CRC.checksum(b"123456789"), 0x1697_D06A);
}

#[test]
fn theta_rejects_more_than_capacity() {
    assert!(Theta::from_slice(&[0.0; THETA_CAPACITY + 1]).is_err());
    // A hand-made body claiming 17 values is CORRUPT, not a panic or an overflow.
    let t = ControllerTelemetry::default();
    let mut bytes = frame(&t, &meta(1, 1));
    // Theta length byte is after answers(1) + 7 f64 = 57 bytes of body.
    let at = HEADER_LEN + 1 + 7 * 8;
    assert_eq!(bytes[at], 0);
    bytes[at] = 17;
    bytes.extend(std::iter::repeat_n(0u8, 17 * 8));
    let body_len = (bytes.len() - HEADER_LEN) as u16;
    bytes[2..4].copy_from_slice(&body_len.to_le_bytes());
    let crc = frame_crc(&bytes[..HEADER_LEN], &bytes[HEADER_LEN..]);
    bytes[CRC_OFFSET..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    assert!(matches!(
        decode::<ControllerTelemetry>(&bytes),
        Err(DecodeError::Body(_))
    ));
}

#[test]
fn non_finite_control_values_are_corrupt() {
    let bad = ActuatorCommand {
        torque: f64::NAN,
        ..Default::default()
    };
    let bytes = frame(&bad, &meta(1, 1));
    assert_eq!(
        decode::<ActuatorCommand>(&bytes),
        Err(DecodeError::Invalid(InvalidValue { field: "torque" }))
    );
    let mut c = E2eChecker::new(Signal::Command, E2eConfig::default());
    assert_eq!(
        c.check::<ActuatorCommand>(&bytes, 0).status,
        E2eStatus::Corrupt
    );
    // Telemetry is not validated: a diverging controller must still be recorded.
    let t = ControllerTelemetry {
        e: f64::INFINITY,
        ..Default::default()
    };
    assert!(decode::<ControllerTelemetry>(&frame(&t, &meta(1, 1))).is_ok());
}

#[test]
fn trailing_bytes_are_corrupt() {
    let mut bytes = frame(&Control::default(), &meta(1, 1));
    bytes.push(0);
    bytes[2] += 1;
    let crc = frame_crc(&bytes[..HEADER_LEN], &bytes[HEADER_LEN..]);
    bytes[CRC_OFFSET..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    assert!(matches!(
        decode::<Control>(&bytes),
        Err(DecodeError::Body(_))
    ));
}

#[test]
fn wrong_topic_and_version() {
    let bytes = frame(&SensorSample::default(), &meta(1, 1));
    assert_eq!(
        decode::<ActuatorCommand>(&bytes),
        Err(DecodeError::WrongDataId {
            found: 1,
            expected: 2
        })
    );
    let mut v2 = bytes.clone();
    v2[0] = SCHEMA_VERSION + 1;
    let crc = frame_crc(&v2[..HEADER_LEN], &v2[HEADER_LEN..]);
    v2[CRC_OFFSET..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        decode::<SensorSample>(&v2),
        Err(DecodeError::WrongVersion {
            found: SCHEMA_VERSION + 1,
            expected: SCHEMA_VERSION
        })
    );
    let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    let got = c.check::<SensorSample>(&v2, 0);
    assert_eq!(got.status, E2eStatus::WrongVersion);
    assert_eq!(
        got.header.map(|h| h.schema_version),
        Some(SCHEMA_VERSION + 1)
    );
    let mut cc = E2eChecker::new(Signal::Command, E2eConfig::default());
    assert_eq!(
        cc.check::<ActuatorCommand>(&bytes, 0).status,
        E2eStatus::Corrupt
    );
}

/// Feeds sequence numbers through a checker and returns the statuses.
fn run(config: E2eConfig, seqs: &[u32]) -> Vec<E2eStatus> {
    let mut c = E2eChecker::new(Signal::Sensor, config);
    seqs.iter()
        .map(|&s| {
            c.check::<SensorSample>(&frame(&SensorSample::default(), &meta(9, s)), 0)
                .status
        })
        .collect()
}

use E2eStatus::{Ok as OK, Repeated as REP, WrongSequence as WSEQ};

#[test]
fn sequence_classification() {
    let cfg = E2eConfig {
        max_delta_counter: 3,
        resync_after: 3,
        max_age_ns: None,
    };
    // in order, repeat, small loss, too big a jump (followed), back to in order
    assert_eq!(run(cfg, &[5, 6, 6, 8, 20, 21]), [OK, OK, REP, OK, WSEQ, OK]);
    // reordering: the late frame is rejected and does not let a replay through
    assert_eq!(
        run(cfg, &[1, 2, 4, 3, 5, 3, 4]),
        [OK, OK, OK, WSEQ, OK, WSEQ, WSEQ]
    );
    // wrap-around is in order
    assert_eq!(run(cfg, &[u32::MAX - 1, u32::MAX, 0, 1]), [OK, OK, OK, OK]);
    // restarted publisher: adopted on the third consecutive frame
    assert_eq!(
        run(cfg, &[100, 101, 0, 1, 2, 3]),
        [OK, OK, WSEQ, WSEQ, OK, OK]
    );
    // a broken backward chain starts over
    assert_eq!(
        run(cfg, &[100, 0, 1, 50, 51, 52]),
        [OK, WSEQ, WSEQ, WSEQ, WSEQ, OK]
    );
}

fn timed(source: u32, sequence: u32, mono: u64) -> Vec<u8> {
    let m = FrameMeta {
        source,
        sequence,
        sim_time_ns: 0,
        mono_time_ns: mono,
    };
    frame(&SensorSample::default(), &m)
}

#[test]
fn restarted_publisher_is_recognised_by_its_newer_monotonic_time() {
    let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    let mut st = |seq, mono| c.check::<SensorSample>(&timed(4, seq, mono), 0).status;
    assert_eq!(st(100, 1_000), OK);
    assert_eq!(st(101, 1_001), OK);
    // a duplicate and a reordered frame carry the same / an older time: rejected
    assert_eq!(st(101, 1_001), REP);
    assert_eq!(st(100, 1_000), WSEQ);
    // the restarted process counts from 0 again, later in time: accepted at once
    assert_eq!(st(0, 5_000), OK);
    assert_eq!(st(1, 5_001), OK);
    // even when its first counter equals the old last one
    assert_eq!(st(1, 9_000), OK);
    // and frames of the old incarnation arriving late are rejected
    assert_eq!(st(101, 1_001), WSEQ);
    // a rebooted machine: the clock starts again near 0 and so does the counter; three
    // consecutive frames re-adopt the stream
    assert_eq!(st(0, 10), WSEQ);
    assert_eq!(st(1, 11), REP);
    assert_eq!(st(2, 12), OK);
    assert_eq!(st(3, 13), OK);
}

#[test]
fn lost_frames_are_counted() {
    let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    for s in [0u32, 1, 4, 5, 10] {
        let got = c.check::<SensorSample>(&frame(&SensorSample::default(), &meta(1, s)), 0);
        assert_eq!(got.status, OK);
    }
    assert_eq!(c.counters().ok, 5);
    assert_eq!(c.counters().lost, 2 + 4);
}

#[test]
fn sources_are_independent_and_evicted_lru() {
    let mut c = E2eChecker::new(Signal::Status, E2eConfig::default());
    let st = NodeStatus::default();
    for src in 0..MAX_SOURCES as u32 {
        assert_eq!(
            c.check::<NodeStatus>(&frame(&st, &meta(src, 10)), 0).status,
            OK
        );
    }
    for src in 0..MAX_SOURCES as u32 {
        assert_eq!(
            c.check::<NodeStatus>(&frame(&st, &meta(src, 10)), 0).status,
            REP
        );
    }
    // A ninth source evicts source 0 (least recently seen), which then starts afresh.
    assert_eq!(
        c.check::<NodeStatus>(&frame(&st, &meta(99, 0)), 0).status,
        OK
    );
    assert_eq!(
        c.check::<NodeStatus>(&frame(&st, &meta(0, 10)), 0).status,
        OK
    );
    assert_eq!(
        c.check::<NodeStatus>(&frame(&st, &meta(99, 0)), 0).status,
        REP
    );
}

#[test]
fn a_pinned_checker_refuses_other_sources_as_foreign() {
    let sample = |source, seq| frame(&SensorSample::default(), &meta(source, seq));
    let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    c.pin(SourcePin::only(&[7, 9]).unwrap());
    assert_eq!(c.check::<SensorSample>(&sample(7, 0), 0).status, OK);
    let foreign = c.check::<SensorSample>(&sample(8, 1), 0);
    assert_eq!(foreign.status, E2eStatus::Foreign);
    assert!(
        foreign.message.is_none(),
        "a foreign message is never handed out"
    );
    assert_eq!(foreign.header.map(|h| h.source), Some(8));
    // The pinned sources keep their sequence state, untouched by the foreign frame.
    assert_eq!(c.check::<SensorSample>(&sample(7, 1), 0).status, OK);
    assert_eq!(c.check::<SensorSample>(&sample(9, 5), 0).status, OK);
    // A corrupt frame stays CORRUPT whatever its source says.
    let mut bad = sample(8, 2);
    bad[40] ^= 1;
    assert_eq!(c.check::<SensorSample>(&bad, 0).status, E2eStatus::Corrupt);
    assert_eq!((c.counters().ok, c.counters().foreign), (3, 1));
    assert_eq!(c.counters().rejected(), 2);
    assert!(SourcePin::only(&[0; MAX_PINNED + 1]).is_err());
}

#[test]
fn a_checker_locked_on_first_admits_that_source_only() {
    let sample = |source, seq| frame(&SensorSample::default(), &meta(source, seq));
    let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    c.pin(SourcePin::first());
    assert!(c.pinned().sources().is_empty());
    assert_eq!(c.check::<SensorSample>(&sample(3, 0), 0).status, OK);
    assert_eq!(c.pinned().sources(), &[3]);
    assert_eq!(
        c.check::<SensorSample>(&sample(4, 1), 0).status,
        E2eStatus::Foreign
    );
    // A restart of the pinned peer (counter back at 0, later in time) is still admitted.
    let restarted = FrameMeta {
        source: 3,
        sequence: 0,
        sim_time_ns: 0,
        mono_time_ns: 1 << 40,
    };
    let s = frame(&SensorSample::default(), &restarted);
    assert_eq!(c.check::<SensorSample>(&s, 0).status, OK);
}

#[test]
fn stale_frames() {
    let cfg = E2eConfig {
        max_age_ns: Some(1_000),
        ..Default::default()
    };
    let mut c = E2eChecker::new(Signal::Sensor, cfg);
    let mut m = meta(1, 0);
    m.mono_time_ns = 10_000;
    let f0 = frame(&SensorSample::default(), &m);
    assert_eq!(c.check::<SensorSample>(&f0, 11_000).status, OK);
    m.sequence = 1;
    let f1 = frame(&SensorSample::default(), &m);
    assert_eq!(
        c.check::<SensorSample>(&f1, 11_001).status,
        E2eStatus::Stale
    );
    // The stale frame moved the counter: its repeat is REPEATED, the next one OK.
    assert_eq!(c.check::<SensorSample>(&f1, 10_000).status, REP);
    m.sequence = 2;
    assert_eq!(
        c.check::<SensorSample>(&frame(&SensorSample::default(), &m), 10_500)
            .status,
        OK
    );
    assert_eq!(c.counters().stale, 1);
}

#[test]
fn config_validation_names_the_field() {
    let e = E2eConfig {
        max_delta_counter: 0,
        ..Default::default()
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("max_delta_counter = 0"), "{e}");
    assert!(
        E2eConfig {
            resync_after: 0,
            ..Default::default()
        }
        .validate()
        .unwrap_err()
        .to_string()
        .contains("resync_after")
    );
    assert!(
        E2eConfig {
            max_age_ns: Some(0),
            ..Default::default()
        }
        .validate()
        .is_err()
    );
    assert!(E2eConfig::default().validate().is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn sensor_round_trip(s in sensor(), src in any::<u32>(), seq in any::<u32>(), t in any::<u64>(), mt in any::<u64>()) {
        let m = FrameMeta { source: src, sequence: seq, sim_time_ns: t, mono_time_ns: mt };
        let bytes = frame(&s, &m);
        let (h, d) = decode::<SensorSample>(&bytes).unwrap();
        prop_assert_eq!(d, s);
        prop_assert_eq!((h.source, h.sequence, h.sim_time_ns, h.mono_time_ns), (src, seq, t, mt));
        prop_assert_eq!(usize::from(h.body_len) + HEADER_LEN, bytes.len());
    }

    #[test]
    fn command_round_trip(c in command()) {
        let (_, d) = decode::<ActuatorCommand>(&frame(&c, &meta(1, 2))).unwrap();
        prop_assert_eq!(d, c);
    }

    #[test]
    fn reference_round_trip(a in finite(), b in finite(), c in finite()) {
        let r = ReferenceSample { delta_d: a, delta_d_dot: b, delta_d_ddot: c };
        let (_, d) = decode::<ReferenceSample>(&frame(&r, &meta(1, 2))).unwrap();
        prop_assert_eq!(d, r);
    }

    #[test]
    fn telemetry_round_trip_bit_exact(t in telemetry()) {
        let (_, d) = decode::<ControllerTelemetry>(&frame(&t, &meta(1, 2))).unwrap();
        prop_assert!(bits_eq(d.e, t.e) && bits_eq(d.zeta, t.zeta) && bits_eq(d.tau_sm, t.tau_sm));
        prop_assert_eq!(d.theta.len(), t.theta.len());
        for (x, y) in d.theta.as_slice().iter().zip(t.theta.as_slice()) {
            prop_assert!(bits_eq(*x, *y));
        }
        prop_assert_eq!(d.answers, t.answers);
        prop_assert_eq!(d.compute_time_ns, t.compute_time_ns);
    }

    #[test]
    fn status_round_trip(s in status()) {
        let (_, d) = decode::<NodeStatus>(&frame(&s, &meta(1, 2))).unwrap();
        prop_assert_eq!(d, s);
    }

    #[test]
    fn control_round_trip(c in 0..5u8, target in prop::option::of(any::<u32>())) {
        let ctl = Control {
            command: [ControlCommand::Start, ControlCommand::Stop, ControlCommand::Enable,
                      ControlCommand::Disable, ControlCommand::EStop][c as usize],
            target,
        };
        let (_, d) = decode::<Control>(&frame(&ctl, &meta(1, 2))).unwrap();
        prop_assert_eq!(d, ctl);
    }

    /// Decoding arbitrary bytes never panics, for every message type and the raw checks.
    #[test]
    fn decode_arbitrary_bytes_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let _ = decode::<SensorSample>(&bytes);
        let _ = decode::<ActuatorCommand>(&bytes);
        let _ = decode::<ReferenceSample>(&bytes);
        let _ = decode::<ControllerTelemetry>(&bytes);
        let _ = decode::<NodeStatus>(&bytes);
        let _ = decode::<Control>(&bytes);
        let _ = split_frame(&bytes);
        for s in Signal::ALL {
            let mut c = E2eChecker::new(s, E2eConfig::default());
            let _ = c.check_raw(&bytes, 0);
        }
    }

    /// Arbitrary bodies under a valid header (CRC fixed up) never panic either: this reaches
    /// the postcard decoder, which random frames almost never do.
    #[test]
    fn arbitrary_bodies_with_valid_crc_never_panic(body in prop::collection::vec(any::<u8>(), 0..300), id in 1..=6u8) {
        let mut bytes = vec![0u8; HEADER_LEN];
        bytes[0] = SCHEMA_VERSION;
        bytes[1] = id;
        bytes[2..4].copy_from_slice(&(body.len() as u16).to_le_bytes());
        bytes.extend_from_slice(&body);
        let crc = frame_crc(&bytes[..HEADER_LEN], &bytes[HEADER_LEN..]);
        bytes[CRC_OFFSET..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
        let _ = decode::<SensorSample>(&bytes);
        let _ = decode::<ActuatorCommand>(&bytes);
        let _ = decode::<ReferenceSample>(&bytes);
        let _ = decode::<ControllerTelemetry>(&bytes);
        let _ = decode::<NodeStatus>(&bytes);
        let _ = decode::<Control>(&bytes);
    }

    /// Any single-bit flip in a frame is detected (CRC-32 detects all 1- and 2-bit errors at
    /// these lengths): it is CORRUPT, never OK.
    #[test]
    fn single_and_double_bit_flips_are_corrupt(s in sensor(), bit1 in 0usize..(8 * 59), bit2 in 0usize..(8 * 59)) {
        let mut bytes = frame(&s, &meta(3, 4));
        let nbits = 8 * bytes.len();
        let (b1, b2) = (bit1 % nbits, bit2 % nbits);
        bytes[b1 / 8] ^= 1 << (b1 % 8);
        if b2 != b1 {
            bytes[b2 / 8] ^= 1 << (b2 % 8);
        }
        let mut c = E2eChecker::new(Signal::Sensor, E2eConfig::default());
        prop_assert_eq!(c.check::<SensorSample>(&bytes, 0).status, E2eStatus::Corrupt);
    }

    /// Truncation anywhere is CORRUPT.
    #[test]
    fn truncation_is_corrupt(t in telemetry(), cut in 0usize..250) {
        let bytes = frame(&t, &meta(3, 4));
        let cut = cut % bytes.len();
        let mut c = E2eChecker::new(Signal::Telemetry, E2eConfig::default());
        prop_assert_eq!(c.check::<ControllerTelemetry>(&bytes[..cut], 0).status, E2eStatus::Corrupt);
    }

    /// Counters add up: every check lands in exactly one bucket.
    #[test]
    fn every_frame_is_counted_once(seqs in prop::collection::vec(0u32..40, 1..100)) {
        let mut c = E2eChecker::new(Signal::Sensor, E2eConfig { max_delta_counter: 5, ..Default::default() });
        for s in &seqs {
            let _ = c.check::<SensorSample>(&frame(&SensorSample::default(), &meta(1, *s)), 0);
        }
        let k = c.counters();
        prop_assert_eq!(k.ok + k.rejected(), seqs.len() as u64);
    }

    /// One publisher (time increasing with the counter), delivered with duplicates, losses and
    /// reordering in any pattern: accepted frames are strictly newer than every frame accepted
    /// before them, so none is accepted twice.
    #[test]
    fn accepted_frames_of_one_stream_strictly_increase(order in prop::collection::vec(0u32..50, 1..200)) {
        let mut c = E2eChecker::new(Signal::Sensor, E2eConfig { resync_after: 1_000_000, ..Default::default() });
        let mut last: Option<u32> = None;
        for i in &order {
            if c.check::<SensorSample>(&timed(1, *i, 1_000 + u64::from(*i)), 0).status == OK {
                if let Some(l) = last {
                    prop_assert!(*i > l, "accepted {} after {}", i, l);
                }
                last = Some(*i);
            }
        }
    }

    /// No frame is ever accepted twice: the OK counters of one source strictly increase
    /// (modulo 2^32 within half the range), whatever order duplicates and reorders come in.
    #[test]
    fn accepted_counters_strictly_increase(seqs in prop::collection::vec(0u32..60, 1..200)) {
        let mut c = E2eChecker::new(Signal::Sensor, E2eConfig { max_delta_counter: 1000, resync_after: 1_000_000, max_age_ns: None });
        let mut last: Option<u32> = None;
        for s in &seqs {
            if c.check::<SensorSample>(&frame(&SensorSample::default(), &meta(1, *s)), 0).status == OK {
                if let Some(l) = last {
                    prop_assert!(*s > l, "accepted {} after {}", s, l);
                }
                last = Some(*s);
            }
        }
    }
}
