//! The fault layer over the in-process backend, on a manual clock: every fault class, its
//! measured rate against its configured probability (fixed seeds, 4-sigma bounds), burst
//! statistics, reproducibility, E2E detection, value faults behind a valid CRC, run-time
//! switching and the counters.

use std::sync::Arc;
use std::time::{Duration, Instant};

use sbw_bus::{
    ApplySide, Bus, BusConfig, FaultHandle, FaultPlan, FaultTransport, InprocTransport,
    ManualClock, Publisher, Subscriber,
};
use sbw_schemas::{
    ActuatorCommand, Checked, E2eStatus, FrameMeta, SensorSample, Signal, Topic, decode,
};

struct Rig {
    clock: ManualClock,
    handle: FaultHandle,
    bus: Bus,
}

fn rig(plan: &str) -> Rig {
    let plan = FaultPlan::from_toml(plan).expect("plan");
    let clock = ManualClock::new(1_000_000_000);
    let layer = FaultTransport::with_clock(
        Arc::new(InprocTransport::isolated()),
        plan,
        Arc::new(clock.clone()),
    )
    .expect("layer");
    let handle = layer.handle();
    let config = BusConfig {
        queue_depth: 4096,
        ..BusConfig::default()
    };
    let bus = Bus::with_transport(Arc::new(layer), &config, 7).expect("bus");
    Rig { clock, handle, bus }
}

fn sensor() -> Topic {
    Topic::new("f", Signal::Sensor).unwrap()
}

fn command() -> Topic {
    Topic::new("f", Signal::Command).unwrap()
}

fn angle(k: u32) -> f64 {
    f64::from(k) * 1e-3
}

impl Rig {
    fn ports(&self) -> (Publisher<SensorSample>, Subscriber<SensorSample>) {
        let sub = self.bus.subscriber::<SensorSample>(&sensor()).unwrap();
        let publ = self.bus.publisher::<SensorSample>(&sensor()).unwrap();
        (publ, sub)
    }
}

/// Publishes frame `k` (angle k·1e-3, sequence k, mono time = the manual clock).
fn publish(p: &mut Publisher<SensorSample>, clock: &ManualClock, k: u32) {
    let meta = FrameMeta {
        source: 7,
        sequence: k,
        sim_time_ns: u64::from(k),
        mono_time_ns: sbw_bus::FaultClock::now_ns(clock),
    };
    let s = SensorSample {
        steering_angle: angle(k),
        ..Default::default()
    };
    p.publish_with_meta(&s, &meta).unwrap();
}

fn drain(s: &mut Subscriber<SensorSample>) -> Vec<Checked<SensorSample>> {
    let mut out = Vec::new();
    while let Some(c) = s.try_recv_checked().unwrap() {
        out.push(c);
    }
    out
}

/// Runs `n` frames, one per `step_ms` of the manual clock, and returns every verdict with the
/// index of the publish after which it arrived.
fn run(r: &Rig, n: u32, step_ms: u64) -> Vec<(u32, Checked<SensorSample>)> {
    let (mut p, mut s) = r.ports();
    let mut out = Vec::new();
    for k in 0..n {
        publish(&mut p, &r.clock, k);
        out.extend(drain(&mut s).into_iter().map(|c| (k, c)));
        r.clock.advance_ms(step_ms);
    }
    out
}

fn seq(c: &Checked<SensorSample>) -> u32 {
    c.header.expect("intact header").sequence
}

/// |observed − n·p| within 4 standard deviations of a binomial.
fn assert_binomial(observed: u64, n: u64, p: f64, what: &str) {
    let mean = n as f64 * p;
    let sigma = (n as f64 * p * (1.0 - p)).sqrt();
    assert!(
        (observed as f64 - mean).abs() <= 4.0 * sigma,
        "{what}: {observed} of {n}, expected {mean:.1} ± {:.1} (4σ)",
        4.0 * sigma
    );
}

const N: u32 = 20_000;

#[test]
fn independent_drop_rate_within_four_sigma() {
    let r = rig(
        "seed = 11\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"drop\", probability = 0.05 }]",
    );
    let got = run(&r, N, 1);
    let dropped = u64::from(N) - got.len() as u64;
    assert_binomial(dropped, N.into(), 0.05, "dropped");
    assert!(got.iter().all(|(_, c)| c.status == E2eStatus::Ok));
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!(c.dropped, dropped);
    assert_eq!(
        (c.frames_in, c.frames_out),
        (u64::from(N), got.len() as u64)
    );
    // the receiver sees the gaps as lost frames
    let lost: u64 = got.iter().map(|(_, c)| u64::from(c.lost)).sum();
    let first = seq(&got[0].1);
    let last = seq(&got.last().unwrap().1);
    assert_eq!(lost + u64::from(first) + u64::from(N - 1 - last), dropped);
}

#[test]
fn gilbert_elliott_bursts_have_the_configured_statistics() {
    let (p_gb, p_bg) = (0.02, 0.25);
    let r = rig(&format!(
        "seed = 3\n[[topic]]\nmatch = \"sensor\"\nfault = [{{ kind = \"burst_drop\", p_good_to_bad = {p_gb}, p_bad_to_good = {p_bg} }}]"
    ));
    let n = 50_000u32;
    let got = run(&r, n, 1);
    let mut received = vec![false; n as usize];
    for (_, c) in &got {
        received[seq(c) as usize] = true;
    }
    let mut bursts = Vec::new();
    let mut len = 0u32;
    for &ok in &received {
        if ok {
            if len > 0 {
                bursts.push(len);
            }
            len = 0;
        } else {
            len += 1;
        }
    }
    let lost = received.iter().filter(|&&x| !x).count() as f64;
    // stationary loss π_bad = p_gb / (p_gb + p_bg); the Markov correlation inflates the
    // variance by (1 + λ)/(1 − λ), λ = 1 − p_gb − p_bg
    let pi = p_gb / (p_gb + p_bg);
    let lambda = 1.0 - p_gb - p_bg;
    let sigma = (f64::from(n) * pi * (1.0 - pi) * (1.0 + lambda) / (1.0 - lambda)).sqrt();
    assert!(
        (lost - f64::from(n) * pi).abs() <= 4.0 * sigma,
        "lost {lost}, expected {:.0} ± {:.0}",
        f64::from(n) * pi,
        4.0 * sigma
    );
    // burst lengths are geometric with mean 1/p_bg
    let m = bursts.len() as f64;
    let mean = bursts.iter().map(|&b| f64::from(b)).sum::<f64>() / m;
    let sd = (1.0 - p_bg).sqrt() / p_bg;
    assert!(
        (mean - 1.0 / p_bg).abs() <= 4.0 * sd / m.sqrt(),
        "mean burst {mean:.3} over {m} bursts, expected {}",
        1.0 / p_bg
    );
    let ones = bursts.iter().filter(|&&b| b == 1).count() as u64;
    assert_binomial(ones, bursts.len() as u64, p_bg, "bursts of length 1");
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!(c.burst_dropped, lost as u64);
    assert_eq!(c.dropped, lost as u64);
}

#[test]
fn duplicates_are_repeated_for_the_e2e_check() {
    let r = rig(
        "seed = 5\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"duplicate\", probability = 0.1 }]",
    );
    let got = run(&r, N, 1);
    let dups = got.len() as u64 - u64::from(N);
    assert_binomial(dups, N.into(), 0.1, "duplicated");
    let repeated = got
        .iter()
        .filter(|(_, c)| c.status == E2eStatus::Repeated)
        .count() as u64;
    assert_eq!(repeated, dups);
    assert_eq!(
        r.handle
            .counts_for(&sensor(), ApplySide::Publisher)
            .duplicated,
        dups
    );
}

#[test]
fn corruption_is_always_caught_as_corrupt() {
    for bits in [1u32, 3, 8] {
        let r = rig(&format!(
            "seed = {bits}\n[[topic]]\nmatch = \"sensor\"\nfault = [{{ kind = \"corrupt\", probability = 0.1, bits = {bits} }}]"
        ));
        let got = run(&r, N, 1);
        assert_eq!(got.len() as u32, N);
        let corrupt = got
            .iter()
            .filter(|(_, c)| c.status == E2eStatus::Corrupt)
            .count() as u64;
        assert_binomial(corrupt, N.into(), 0.1, "corrupted");
        assert_eq!(
            r.handle
                .counts_for(&sensor(), ApplySide::Publisher)
                .corrupted,
            corrupt
        );
        // every frame that passed is exactly what was published
        for (k, c) in &got {
            if c.status == E2eStatus::Ok {
                assert_eq!(c.message.as_ref().unwrap().steering_angle, angle(*k));
            } else {
                // a corrupted frame may shadow the next one's counter step, never OK
                assert!(
                    matches!(c.status, E2eStatus::Corrupt | E2eStatus::WrongVersion),
                    "{:?}",
                    c.status
                );
            }
        }
    }
}

#[test]
fn truncation_never_panics_a_decoder_and_is_corrupt() {
    let r = rig(
        "seed = 9\n[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"truncate\", probability = 0.3 }]",
    );
    let got = run(&r, N, 1);
    let corrupt = got
        .iter()
        .filter(|(_, c)| c.status == E2eStatus::Corrupt)
        .count() as u64;
    assert_binomial(corrupt, N.into(), 0.3, "truncated");
    assert_eq!(
        r.handle
            .counts_for(&sensor(), ApplySide::Publisher)
            .truncated,
        corrupt
    );
    // and on another message type, every cut of a frame through every decoder
    let mut raw = r.bus.raw_subscriber(&command()).unwrap();
    let mut p = r.bus.publisher::<ActuatorCommand>(&command()).unwrap();
    let mut buf = vec![0u8; 256];
    for k in 0..2000 {
        p.publish(&ActuatorCommand::default(), k).unwrap();
        while let Some(n) = raw.try_recv(&mut buf).unwrap() {
            let f = &buf[..n];
            let _ = decode::<ActuatorCommand>(f);
            let _ = decode::<SensorSample>(f);
            let _ = decode::<sbw_schemas::ControllerTelemetry>(f);
            let _ = decode::<sbw_schemas::NodeStatus>(f);
        }
    }
}

fn outcome_trace(
    seed: u64,
    other_traffic: bool,
) -> Vec<(u32, E2eStatus, Option<u32>, Option<f64>)> {
    let r = rig(&format!(
        r#"seed = {seed}
[[topic]]
match = "sensor"
fault = [
  {{ kind = "drop", probability = 0.05 }},
  {{ kind = "burst_drop", p_good_to_bad = 0.01, p_bad_to_good = 0.3 }},
  {{ kind = "spike", probability = 0.05, amplitude = 0.3 }},
  {{ kind = "corrupt", probability = 0.05, bits = 2 }},
  {{ kind = "duplicate", probability = 0.05 }},
  {{ kind = "reorder", probability = 0.05, window = 2 }},
  {{ kind = "delay", delay_ms = 2, jitter_ms = 3, keep_order = false }},
]
[[topic]]
match = "command"
fault = [{{ kind = "drop", probability = 0.5 }}, {{ kind = "duplicate", probability = 0.5 }}]
"#
    ));
    let (mut p, mut s) = r.ports();
    let mut cp = r.bus.publisher::<ActuatorCommand>(&command()).unwrap();
    let mut cs = r.bus.subscriber::<ActuatorCommand>(&command()).unwrap();
    let mut trace = Vec::new();
    for k in 0..3000 {
        publish(&mut p, &r.clock, k);
        if other_traffic {
            for _ in 0..(k % 3) {
                cp.publish(&ActuatorCommand::default(), 0).unwrap();
                while cs.try_recv_checked().unwrap().is_some() {}
            }
        }
        for c in drain(&mut s) {
            trace.push((
                k,
                c.status,
                c.header.map(|h| h.sequence),
                c.message.map(|m| m.steering_angle),
            ));
        }
        r.clock.advance_ms(1);
    }
    trace
}

#[test]
fn same_seed_same_outcomes_independent_of_other_topics() {
    let a = outcome_trace(42, false);
    assert_eq!(a, outcome_trace(42, false));
    assert_eq!(
        a,
        outcome_trace(42, true),
        "another topic's traffic changed this topic's faults"
    );
    assert_ne!(a, outcome_trace(43, false));
    // every class showed up in the trace
    for st in [
        E2eStatus::Ok,
        E2eStatus::Repeated,
        E2eStatus::Corrupt,
        E2eStatus::WrongSequence,
    ] {
        assert!(a.iter().any(|t| t.1 == st), "{st} never seen");
    }
}

#[test]
fn delays_with_jitter_keep_order_and_release_on_later_publishes() {
    let r = rig(
        "seed = 1\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"delay\", delay_ms = 5, jitter_ms = 2 }]",
    );
    let got = run(&r, 2000, 1);
    // publisher side: released by the first publish at or after the due time
    let mut last = None;
    let mut max_lag = 0;
    for (k, c) in &got {
        assert_eq!(c.status, E2eStatus::Ok);
        let s = seq(c);
        let lag = k - s;
        assert!((5..=7).contains(&lag), "frame {s} out after publish {k}");
        max_lag = max_lag.max(lag);
        assert!(last < Some(s), "order broken at {s}");
        last = Some(s);
    }
    assert!(max_lag >= 6, "jitter never showed");
    // the tail stays held until something else is published
    assert!(got.len() >= 1990 && got.len() < 2000);
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!(c.delayed, 2000);
    assert_eq!(c.frames_out, got.len() as u64);
}

#[test]
fn jitter_without_keep_order_reorders() {
    let r = rig(
        "seed = 2\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"delay\", delay_ms = 0, jitter_ms = 5, keep_order = false }]",
    );
    let got = run(&r, 2000, 1);
    let wrong = got
        .iter()
        .filter(|(_, c)| c.status == E2eStatus::WrongSequence)
        .count();
    assert!(wrong > 100, "{wrong}");
}

#[test]
fn subscriber_side_delay_is_released_by_the_receive_path_at_its_due_time() {
    let r = rig(
        "[[topic]]\nmatch = \"sensor\"\napply = \"subscriber\"\nfault = [{ kind = \"delay\", delay_ms = 10 }]",
    );
    let (mut p, mut s) = r.ports();
    publish(&mut p, &r.clock, 0);
    // subscriber side: the delay starts when the receive path pulls the frame
    assert!(s.try_recv().unwrap().is_none());
    r.clock.advance_ms(9);
    assert!(s.try_recv().unwrap().is_none());
    r.clock.advance_ms(1);
    assert_eq!(s.try_recv().unwrap().unwrap().header.sequence, 0);
    // the receiving side counts, the publisher side passed it through
    let sub = r.handle.counts_for(&sensor(), ApplySide::Subscriber);
    assert_eq!((sub.delayed, sub.frames_out), (1, 1));
    let publ = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!((publ.delayed, publ.frames_out), (0, 1));
}

#[test]
fn recv_deadline_honours_its_deadline_with_frames_held() {
    // real monotonic clock: the held frame is due in 200 ms, the deadline is in 20 ms
    let plan = FaultPlan::from_toml(
        "[[topic]]\nmatch = \"sensor\"\napply = \"subscriber\"\nfault = [{ kind = \"delay\", delay_ms = 200 }]",
    )
    .unwrap();
    let layer = FaultTransport::new(Arc::new(InprocTransport::isolated()), plan).unwrap();
    let bus = Bus::with_transport(Arc::new(layer), &BusConfig::default(), 1).unwrap();
    let mut s = bus.subscriber::<SensorSample>(&sensor()).unwrap();
    let mut p = bus.publisher::<SensorSample>(&sensor()).unwrap();
    let t0 = sbw_bus::monotonic_ns();
    p.publish(&SensorSample::default(), 0).unwrap();
    let deadline = Instant::now() + Duration::from_millis(20);
    assert!(s.recv_deadline(deadline).unwrap().is_none());
    assert!(Instant::now() >= deadline);
    // with a later deadline the same call wakes up for the due frame, not before it is due
    let got = s
        .recv_deadline(Instant::now() + Duration::from_secs(30))
        .unwrap()
        .expect("released at its due time");
    assert!(sbw_bus::monotonic_ns() >= t0 + 200_000_000);
    assert_eq!(got.header.sequence, 0);
}

#[test]
fn reorder_swaps_with_the_next_frame() {
    let r =
        rig("[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"reorder\", probability = 1.0 }]");
    let got = run(&r, 9, 1);
    let order: Vec<u32> = got.iter().map(|(_, c)| seq(c)).collect();
    // frame 8 waits for a successor or its max hold
    assert_eq!(order, [1, 0, 3, 2, 5, 4, 7, 6]);
    assert_eq!(
        r.handle
            .counts_for(&sensor(), ApplySide::Publisher)
            .reordered,
        5
    );
    // the E2E check rejects the late ones
    assert!(
        got.iter()
            .all(|(_, c)| (seq(c) % 2 == 1) == (c.status == E2eStatus::Ok))
    );
}

#[test]
fn reorder_window_and_max_hold() {
    let r = rig(
        "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"reorder\", probability = 1.0, window = 3, max_hold_ms = 50, end_ms = 4 }]",
    );
    let got = run(&r, 6, 1);
    let order: Vec<u32> = got.iter().map(|(_, c)| seq(c)).collect();
    assert_eq!(order, [1, 2, 3, 0, 4, 5]);
    let r = rig(
        "[[topic]]\nmatch = \"sensor\"\napply = \"subscriber\"\nfault = [{ kind = \"reorder\", probability = 1.0, max_hold_ms = 50 }]",
    );
    let (mut p, mut s) = r.ports();
    publish(&mut p, &r.clock, 0);
    // subscriber side: the hold starts when the receive path pulls the frame
    assert!(s.try_recv().unwrap().is_none());
    r.clock.advance_ms(49);
    assert!(s.try_recv().unwrap().is_none());
    r.clock.advance_ms(1);
    assert!(s.try_recv().unwrap().is_some(), "released by its max hold");
}

#[test]
fn stall_window_passes_nothing() {
    let r = rig(
        "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"stall\", start_ms = 100, end_ms = 300 }]",
    );
    let got = run(&r, 500, 1);
    let seqs: Vec<u32> = got.iter().map(|(_, c)| seq(c)).collect();
    let want: Vec<u32> = (0..100).chain(300..500).collect();
    assert_eq!(seqs, want);
    assert_eq!(
        r.handle.counts_for(&sensor(), ApplySide::Publisher).stalled,
        200
    );
}

#[test]
fn fail_window_makes_every_port_return_disconnected() {
    let r = rig("[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"fail\", start_ms = 10 }]");
    let sub_rule = "[[topic]]\nmatch = \"*\"\napply = \"subscriber\"\nfault = [{ kind = \"fail\", start_ms = 10 }]";
    let (mut p, mut s) = r.ports();
    let meta = |k: u32| FrameMeta {
        source: 7,
        sequence: k,
        ..FrameMeta::default()
    };
    for k in 0..10 {
        p.publish_with_meta(&SensorSample::default(), &meta(k))
            .unwrap();
        r.clock.advance_ms(1);
    }
    assert_eq!(
        drain(&mut s).len(),
        10,
        "before the window everything passes"
    );
    let err = p
        .publish_with_meta(&SensorSample::default(), &meta(10))
        .unwrap_err();
    assert!(
        matches!(err, sbw_bus::BusError::Disconnected { .. }),
        "{err}"
    );
    assert_eq!(
        r.handle.counts_for(&sensor(), ApplySide::Publisher).failed,
        1
    );
    // Subscriber side: the receive fails, also with nothing queued.
    r.handle
        .set_plan(FaultPlan::from_toml(sub_rule).unwrap())
        .unwrap();
    let err = s.try_recv_checked().unwrap_err();
    assert!(
        matches!(err, sbw_bus::BusError::Disconnected { .. }),
        "{err}"
    );
    // The plan's text names the kind in its errors.
    let e = FaultPlan::from_toml(
        "[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"fail\", start_ms = 5, end_ms = 1 }]",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("end_ms"), "{e}");
}

#[test]
fn partition_blocks_every_listed_topic() {
    let r =
        rig("[[partition]]\ntopics = [\"sensor\", \"sbw/f/command\"]\nstart_ms = 10\nend_ms = 20");
    let (mut p, mut s) = r.ports();
    let mut cp = r.bus.publisher::<ActuatorCommand>(&command()).unwrap();
    let mut cs = r.bus.subscriber::<ActuatorCommand>(&command()).unwrap();
    let telemetry = Topic::new("f", Signal::Telemetry).unwrap();
    let mut tp = r.bus.raw_publisher(&telemetry).unwrap();
    let mut ts = r.bus.raw_subscriber(&telemetry).unwrap();
    let (mut sensors, mut commands, mut other) = (0, 0, 0);
    let mut buf = [0u8; 256];
    for k in 0..30 {
        publish(&mut p, &r.clock, k);
        cp.publish(&ActuatorCommand::default(), 0).unwrap();
        tp.publish(&[1, 2, 3]).unwrap();
        sensors += drain(&mut s).len();
        while cs.try_recv().unwrap().is_some() {
            commands += 1;
        }
        while ts.try_recv(&mut buf).unwrap().is_some() {
            other += 1;
        }
        r.clock.advance_ms(1);
    }
    assert_eq!((sensors, commands, other), (20, 20, 30));
    assert_eq!(
        r.handle
            .counts_for(&sensor(), ApplySide::Publisher)
            .partitioned,
        10
    );
    assert_eq!(
        r.handle
            .counts_for(&command(), ApplySide::Publisher)
            .partitioned,
        10
    );
}

#[test]
fn value_faults_pass_the_crc_and_change_the_angle() {
    let r = rig(r#"seed = 4
[[topic]]
match = "sensor"
fault = [
  { kind = "bias", offset = 0.5, start_ms = 100, end_ms = 200 },
  { kind = "stuck", start_ms = 300, end_ms = 400 },
  { kind = "stuck", value = -1.0, start_ms = 500, end_ms = 600 },
  { kind = "spike", probability = 0.1, amplitude = 2.0, start_ms = 1000 },
]"#);
    let got = run(&r, 20_000, 1);
    assert_eq!(got.len(), 20_000);
    let mut spikes = 0u64;
    for (k, c) in &got {
        assert_eq!(c.status, E2eStatus::Ok, "frame {k}: the CRC was recomputed");
        let a = c.message.as_ref().unwrap().steering_angle;
        let want = match k {
            100..200 => angle(*k) + 0.5,
            300..400 => angle(299),
            500..600 => -1.0,
            1000.. => {
                if (a - angle(*k)).abs() > 1.0 {
                    assert!((a - angle(*k)).abs() - 2.0 < 1e-9);
                    spikes += 1;
                    a
                } else {
                    angle(*k)
                }
            }
            _ => angle(*k),
        };
        assert_eq!(a, want, "frame {k}");
        assert_eq!(c.header.unwrap().sequence, *k, "header kept");
    }
    assert_binomial(spikes, 19_000, 0.1, "spikes");
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!(c.value_faulted, 100 + 100 + 100 + spikes);
}

#[test]
fn value_faults_under_a_star_rule_leave_other_topics_alone() {
    let r = rig("[[topic]]\nmatch = \"*\"\nfault = [{ kind = \"bias\", offset = 1.0 }]");
    let mut cp = r.bus.publisher::<ActuatorCommand>(&command()).unwrap();
    let mut cs = r.bus.subscriber::<ActuatorCommand>(&command()).unwrap();
    let cmd = ActuatorCommand {
        torque: 0.25,
        ..Default::default()
    };
    cp.publish(&cmd, 0).unwrap();
    assert_eq!(cs.try_recv().unwrap().unwrap().message, cmd);
    let got = run(&r, 3, 1);
    assert!(
        got.iter()
            .all(|(k, c)| c.message.unwrap().steering_angle == angle(*k) + 1.0)
    );
}

#[test]
fn run_time_switching() {
    let r = rig("seed = 1");
    let (mut p, mut s) = r.ports();
    let mut k = 0;
    let mut step = |p: &mut Publisher<SensorSample>, s: &mut Subscriber<SensorSample>| {
        publish(p, &r.clock, k);
        k += 1;
        r.clock.advance_ms(1);
        drain(s).len()
    };
    assert_eq!(step(&mut p, &mut s), 1, "no faults");
    r.handle
        .set_plan(
            FaultPlan::from_toml(
                "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"drop\", probability = 1 }]",
            )
            .unwrap(),
        )
        .unwrap();
    assert_eq!(step(&mut p, &mut s), 0, "new plan active at the next frame");
    r.handle.set_enabled(false);
    assert!(!r.handle.is_enabled());
    assert_eq!(step(&mut p, &mut s), 1, "disabled: pass-through");
    r.handle.set_enabled(true);
    assert_eq!(step(&mut p, &mut s), 0);
    // a bad plan is refused and the running one stays
    let mut bad = (*r.handle.plan()).clone();
    bad.hold_capacity = 0;
    assert!(r.handle.set_plan(bad).is_err());
    assert_eq!(step(&mut p, &mut s), 0);
    // windows count from the schedule's origin, which can be restarted
    r.handle
        .set_plan(
            FaultPlan::from_toml(
                "[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"stall\", end_ms = 10 }]",
            )
            .unwrap(),
        )
        .unwrap();
    r.clock.advance_ms(20);
    assert_eq!(step(&mut p, &mut s), 1, "past the window");
    r.handle.restart_schedule();
    assert_eq!(r.handle.schedule_time_ns(), 0);
    assert_eq!(step(&mut p, &mut s), 0, "window again");
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!((c.frames_in, c.dropped, c.stalled), (7, 3, 1));
    r.handle.reset_counts();
    assert_eq!(
        r.handle
            .counts_for(&sensor(), ApplySide::Publisher)
            .frames_in,
        0
    );
}

#[test]
fn clock_origin_uses_absolute_clock_readings() {
    // the manual clock starts at 1 s: a window [1000, 1005) ms is hit on the first frames
    let r = rig(
        "origin = \"clock\"\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"stall\", start_ms = 1000, end_ms = 1005 }]",
    );
    let got = run(&r, 10, 1);
    assert_eq!(
        got.iter().map(|(_, c)| seq(c)).collect::<Vec<_>>(),
        [5, 6, 7, 8, 9]
    );
}

#[test]
fn subscriber_side_faults_are_the_same_in_every_subscriber_of_a_process() {
    let r = rig(
        "seed = 8\n[[topic]]\nmatch = \"sensor\"\napply = \"subscriber\"\nfault = [{ kind = \"drop\", probability = 0.3 }]",
    );
    let (mut p, mut a) = r.ports();
    let mut b = r.bus.subscriber::<SensorSample>(&sensor()).unwrap();
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    for k in 0..1000 {
        publish(&mut p, &r.clock, k);
        sa.extend(drain(&mut a).iter().map(seq));
        sb.extend(drain(&mut b).iter().map(seq));
    }
    assert_eq!(sa, sb);
    assert_binomial(1000 - sa.len() as u64, 1000, 0.3, "dropped");
    let counts = r.handle.counts();
    let sub = counts
        .iter()
        .find(|c| c.side == ApplySide::Subscriber)
        .unwrap();
    assert_eq!(sub.topic, "sbw/f/sensor");
    assert_eq!(sub.counts.dropped, 2 * (1000 - sa.len() as u64));
}

#[test]
fn full_hold_ring_drops_and_counts() {
    let r = rig(
        "hold_capacity = 4\n[[topic]]\nmatch = \"sensor\"\nfault = [{ kind = \"delay\", delay_ms = 100 }]",
    );
    let got = run(&r, 10, 1);
    assert!(got.is_empty());
    let c = r.handle.counts_for(&sensor(), ApplySide::Publisher);
    assert_eq!((c.delayed, c.hold_overflow), (10, 6));
}
