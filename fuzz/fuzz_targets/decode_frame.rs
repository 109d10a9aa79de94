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

/// `data` as a body under a valid header (data id from the first byte, CRC fixed up), so that
/// the postcard decoders are reached (random frames almost never pass the CRC).
fn with_valid_crc(data: &[u8]) -> Vec<u8> {
    let (id, body) = data.split_first().map_or((1, &[][..]), |(a, b)| (*a % 8, b));
    let body = &body[..body.len().min(u16::MAX as usize)];
    let mut f = vec![0u8; HEADER_LEN];
    f[0] = SCHEMA_VERSION;
    f[1] = id;
    f[2..4].copy_from_slice(&(body.len() as u16).to_le_bytes());
    f.extend_from_slice(body);
    let crc = frame_crc(&f[..HEADER_LEN], &f[HEADER_LEN..]);
    f[CRC_OFFSET..HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
    f
}

fuzz_target!(|data: &[u8]| {
    let fixed = with_valid_crc(data);
    for d in [data, &fixed[..]] {
        all(d);
    }
});

fn all(data: &[u8]) {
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
}
