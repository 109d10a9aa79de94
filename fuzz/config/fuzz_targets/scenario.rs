//! Any text as a scenario file: parsing, defaults, presets and validation never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = sbw_sim::Scenario::from_toml_str(text, "fuzz.toml") {
        let _ = s.steps();
    }
});
