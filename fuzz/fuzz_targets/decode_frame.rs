//! Decoding any byte string never panics, for every message type and every topic's checker;
//! whatever decodes re-encodes to a frame that decodes to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sbw_schemas::*;

fn round_trip<M: Message + PartialEq>(data: &[u8]) {
    if let Ok((h, m)) = decode::<M>(data) {
        let meta = FrameMeta {
            source: h.source,
            sequence: h.sequence,
            sim_time_ns: h.sim_time_ns,
            mono_time_ns: h.mono_time_ns,
        };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&m, &meta, &mut buf).expect("a decoded message re-encodes");
        let (h2, m2) = decode::<M>(&buf[..n]).expect("a re-encoded message decodes");
        assert_eq!(h2.source, h.source);
        assert_eq!(h2.sequence, h.sequence);
        // NaN != NaN: compare the encodings instead of the values.
        let mut buf2 = [0u8; MAX_FRAME_LEN];
        let n2 = encode(&m2, &meta, &mut buf2).expect("re-encodes");
        assert_eq!(&buf[..n], &buf2[..n2]);
    }
}

fuzz_target!(|data: &[u8]| {
    round_trip::<SensorSample>(data);
    round_trip::<ActuatorCommand>(data);
    round_trip::<ReferenceSample>(data);
    round_trip::<ControllerTelemetry>(data);
    round_trip::<NodeStatus>(data);
    round_trip::<Control>(data);
    for s in Signal::ALL {
        let mut c = E2eChecker::new(s, E2eConfig::default());
        let _ = c.check_raw(data, 0);
    }
    let _ = Topic::parse(&String::from_utf8_lossy(data));
});
