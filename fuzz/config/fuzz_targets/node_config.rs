//! Any text as a node config file: parsing and validation never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(mut c) = toml::from_str::<sbw_nodes::NodeConfig>(text) {
        c.resolve_paths(std::path::Path::new("/fuzz"));
        let _ = c.validate();
    }
});
