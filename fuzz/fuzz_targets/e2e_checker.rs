//! The checker never panics on any sequence of (source, counter, time) and counts every frame
//! exactly once.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sbw_schemas::*;

fuzz_target!(|data: &[u8]| {
    let cfg = E2eConfig {
        max_delta_counter: 1 + u32::from(data.first().copied().unwrap_or(0)),
        resync_after: 1 + u32::from(data.get(1).copied().unwrap_or(0) % 8),
        max_age_ns: data.get(2).map(|b| 1 + u64::from(*b) * 1000),
    };
    let mut c = E2eChecker::new(Signal::Sensor, cfg);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut n = 0u64;
    for chunk in data.get(3..).unwrap_or(&[]).chunks_exact(9) {
        let meta = FrameMeta {
            source: u32::from(chunk[0] % 12),
            sequence: u32::from_le_bytes([chunk[1], chunk[2], chunk[3], chunk[4]]),
            sim_time_ns: 0,
            mono_time_ns: u64::from(u32::from_le_bytes([chunk[5], chunk[6], chunk[7], chunk[8]])),
        };
        let len = encode(&SensorSample::default(), &meta, &mut buf).expect("fits");
        let _ = c.check::<SensorSample>(&buf[..len], u64::from(chunk[8]) << 24);
        n += 1;
    }
    let k = c.counters();
    assert_eq!(k.ok + k.rejected(), n);
});
