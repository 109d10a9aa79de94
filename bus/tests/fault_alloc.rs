//! The fault layer does not allocate per frame: neither as a pass-through nor with delays,
//! reordering, duplication, corruption and value faults active (a counting global allocator
//! that counts on the test's own thread only).

// A `GlobalAlloc` implementation is `unsafe` by definition; this test binary needs it.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;

use sbw_bus::{
    FaultPlan, FaultTransport, InprocTransport, ManualClock, PublisherOptions, RawPublisher,
    RawSubscriber, SubscriberOptions, Transport, WaitStrategy,
};
use sbw_schemas::{FrameMeta, MAX_FRAME_LEN, SensorSample, Signal, Topic, encode};

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

struct Counting;

// SAFETY: every call is delegated unchanged to the system allocator; only a thread-local
// counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> u64 {
    ALLOCS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.with(Cell::get)
}

fn ports(plan: &str, clock: &ManualClock) -> (Box<dyn RawPublisher>, Box<dyn RawSubscriber>) {
    let layer = FaultTransport::with_clock(
        Arc::new(InprocTransport::isolated()),
        FaultPlan::from_toml(plan).unwrap(),
        Arc::new(clock.clone()),
    )
    .unwrap();
    let topic = Topic::new("a", Signal::Sensor).unwrap();
    let sub = layer
        .subscriber(
            &topic,
            &SubscriberOptions {
                max_message_len: 512,
                queue_depth: 64,
                wait: WaitStrategy::Block,
                lossless: false,
            },
        )
        .unwrap();
    let publ = layer
        .publisher(
            &topic,
            &PublisherOptions {
                max_message_len: 512,
                control_path: true,
                never_block: false,
            },
        )
        .unwrap();
    (publ, sub)
}

fn exercise(plan: &str) -> u64 {
    let clock = ManualClock::new(0);
    let (mut p, mut s) = ports(plan, &clock);
    let mut frame = [0u8; MAX_FRAME_LEN];
    let mut buf = [0u8; 256];
    let mut step = |k: u32, p: &mut Box<dyn RawPublisher>, s: &mut Box<dyn RawSubscriber>| {
        let sample = SensorSample {
            steering_angle: f64::from(k) * 1e-3,
            ..Default::default()
        };
        let meta = FrameMeta {
            sequence: k,
            ..Default::default()
        };
        let n = encode(&sample, &meta, &mut frame).unwrap();
        p.publish(&frame[..n]).unwrap();
        while s.try_recv(&mut buf).unwrap().is_some() {}
        clock.advance_ms(1);
    };
    // warm-up: the plan is compiled and the rings are touched
    for k in 0..100 {
        step(k, &mut p, &mut s);
    }
    allocations_in(|| {
        for k in 100..5100 {
            step(k, &mut p, &mut s);
        }
    })
}

#[test]
fn pass_through_does_not_allocate() {
    // the counter sees allocations at all
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 10]))) >= 1);
    assert_eq!(exercise("seed = 1"), 0);
    // a plan for other topics only is a pass-through on this one
    assert_eq!(
        exercise(
            "[[topic]]\nmatch = \"command\"\nfault = [{ kind = \"drop\", probability = 0.5 }]"
        ),
        0
    );
}

#[test]
fn active_faults_do_not_allocate() {
    for apply in ["publisher", "subscriber"] {
        let plan = format!(
            r#"seed = 2
[[topic]]
match = "sensor"
apply = "{apply}"
fault = [
  {{ kind = "drop", probability = 0.05 }},
  {{ kind = "burst_drop", p_good_to_bad = 0.01, p_bad_to_good = 0.3 }},
  {{ kind = "bias", offset = 0.01 }},
  {{ kind = "stuck", start_ms = 1000, end_ms = 1500 }},
  {{ kind = "spike", probability = 0.05, amplitude = 0.1 }},
  {{ kind = "truncate", probability = 0.02 }},
  {{ kind = "corrupt", probability = 0.05, bits = 3 }},
  {{ kind = "duplicate", probability = 0.05 }},
  {{ kind = "reorder", probability = 0.05, window = 2 }},
  {{ kind = "delay", delay_ms = 3, jitter_ms = 4 }},
  {{ kind = "stall", start_ms = 2000, end_ms = 2200 }},
]
[[partition]]
topics = ["sensor"]
start_ms = 3000
end_ms = 3100
"#
        );
        assert_eq!(exercise(&plan), 0, "{apply} side");
    }
}
