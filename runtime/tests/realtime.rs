//! The `[realtime]` table reaches the loop: the node's steps run under SCHED_FIFO at the
//! configured priority with locked memory and the configured affinity, and the thread that
//! opened the runtime keeps its policy until the start. Needs the privileges of CI (root).

use sbw_bus::{BusConfig, TransportKind};
use sbw_runtime::realtime::thread_policy;
use sbw_runtime::{
    Ctx, Exit, Flow, Node, NodeError, NodeHeader, RealtimeConfig, Runtime, Start, StopFlag,
};
use sbw_schemas::NodeRole;

/// Records the scheduling of the thread its steps run on, then finishes.
struct Probe {
    seen: Option<(i32, i32)>,
}

impl Node for Probe {
    type Report = (i32, i32);

    fn step(&mut self, _ctx: &mut Ctx<'_>) -> Result<Flow, NodeError> {
        self.seen = Some(thread_policy());
        Ok(Flow::Finish)
    }

    fn finish(&mut self, _ctx: &mut Ctx<'_>, _exit: Exit) -> Result<Self::Report, NodeError> {
        self.seen.ok_or_else(|| NodeError::node("no step ran"))
    }
}

/// Locked pages of this process (kB), from /proc/self/status.
fn locked_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmLck:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap()
}

/// A node header on an in-process bus of its own.
fn header(domain: &str, realtime: RealtimeConfig) -> NodeHeader {
    let mut bus = BusConfig {
        transport: TransportKind::Inproc,
        ..BusConfig::default()
    };
    bus.inproc.domain = format!("{domain}-{}", std::process::id());
    NodeHeader {
        name: "probe".into(),
        rig: "rt".into(),
        node_id: 7,
        heartbeat_ms: 100,
        bus,
        sources: Default::default(),
        realtime,
    }
}

#[test]
fn the_loop_runs_under_sched_fifo_with_locked_memory_on_its_cpu() {
    let header = header(
        "rt",
        RealtimeConfig {
            priority: Some(10),
            lock_memory: true,
            cpus: vec![0],
            nice: None,
            required: true,
        },
    );
    // A thread of its own: the test harness's threads keep their scheduling.
    let run = std::thread::spawn(move || {
        let mut rt = Runtime::open(&header, NodeRole::Controller, StopFlag::manual())
            .expect("permitted (CI runs as root)");
        let before = thread_policy();
        let affinity = rustix::thread::sched_getaffinity(None).unwrap();
        let mut probe = Probe { seen: None };
        let (during, exit) = rt.run(&mut probe, &Start::immediately()).unwrap();
        (
            before,
            during,
            exit,
            affinity.count(),
            affinity.is_set(0),
            locked_kb(),
        )
    });
    let (before, during, exit, cpus, on_0, locked) = run.join().unwrap();
    assert_eq!(exit, Exit::Finished);
    assert_eq!(before, (libc::SCHED_OTHER, 0), "normal until the start");
    assert_eq!(during, (libc::SCHED_FIFO, 10));
    assert_eq!((cpus, on_0), (1, true));
    assert!(locked >= 256, "locked {locked} kB");
}

#[test]
fn a_refused_setting_is_an_error_when_required() {
    // CPU 1023 exists on no test machine: the kernel refuses the affinity.
    let header = header(
        "rt-bad",
        RealtimeConfig {
            cpus: vec![1023],
            required: true,
            ..RealtimeConfig::default()
        },
    );
    let Err(e) = Runtime::open(&header, NodeRole::Controller, StopFlag::manual()) else {
        panic!("an affinity to CPU 1023 was accepted");
    };
    assert!(e.to_string().starts_with("realtime.cpus"), "{e}");
}
