#![no_main]
//! Node config files: parse, validate, and build what a node builds from a valid file (its start,
//! its rig loop, its heartbeat): none of it may panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(mut c) = toml::from_str::<sbw_nodes::NodeConfig>(text) {
        c.resolve_paths(std::path::Path::new("/fuzz"));
        if c.validate().is_ok() {
            let _ = c.start();
            let _ = c.header().heartbeat();
            for ts in [1e-6, 1e-3, 1.0] {
                let _ = sbw_nodes::plant::loop_config(&c.plant, ts, u64::MAX);
            }
        }
    }
});
