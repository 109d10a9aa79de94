#![no_main]
//! Launch manifests: parse and validate; a valid one's times build durations without panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = toml::from_str::<sbw_launch::Manifest>(text) {
        if m.validate().is_ok() {
            let _ = std::time::Duration::from_secs_f64(m.start_timeout_s);
            let _ = std::time::Duration::from_secs_f64(m.stop_timeout_s);
        }
    }
});
