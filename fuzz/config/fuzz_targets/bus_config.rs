//! Any text as a bus config: parsing and validation never panic; a valid config round-trips.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = sbw_bus::BusConfig::from_toml(text) {
        let again = c.to_toml().expect("a valid config serialises");
        let back = sbw_bus::BusConfig::from_toml(&again).expect("and parses back");
        assert_eq!(back.to_toml().unwrap(), again);
    }
});
