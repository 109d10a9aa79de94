//! Any text as a launch manifest: parsing and validation never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = toml::from_str::<sbw_launch::Manifest>(text) {
        let _ = m.validate();
    }
});
