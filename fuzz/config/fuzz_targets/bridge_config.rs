#![no_main]
//! Bridge config files: parse, validate, and build what the bridge builds from a valid file (its
//! rig loop, safety envelope and angle filter): none of it may panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = toml::from_str::<sbw_nodes::bridge::BridgeNodeConfig>(text) {
        if c.validate().is_ok() {
            let _ = sbw_nodes::bridge::loop_config(&c);
            let _ = c.header().heartbeat();
            let _ = sbw_bridge::SafetyEnvelope::new(c.bench.safety);
        }
    }
});
