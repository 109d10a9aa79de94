#![no_main]
//! Fault matrices: parse and validate; a valid one's times build durations without panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = sbw_faults::Matrix::from_toml(text) {
        let d = &m.defaults;
        for s in [d.duration_s, d.timeout_s] {
            let _ = std::time::Duration::from_secs_f64(s);
        }
        for c in &m.cases {
            for at in [c.kill.as_ref().map(|k| k.at_s), c.garbage.as_ref().map(|g| g.at_s)] {
                if let Some(at) = at {
                    let _ = std::time::Duration::from_secs_f64(at);
                }
            }
        }
    }
});
