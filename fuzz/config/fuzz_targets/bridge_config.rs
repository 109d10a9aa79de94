//! Any text as a bridge node config: parsing and validation never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = toml::from_str::<sbw_nodes::bridge::BridgeNodeConfig>(text) {
        let _ = c.validate();
    }
});
