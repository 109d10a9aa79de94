//! Any text as a fault plan: parsing and validation never panic; a plan that validates
//! serialises and parses back to the same plan, and compiles into a layer.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(plan) = sbw_bus::FaultPlan::from_toml(text) {
        let again = plan.to_toml().expect("a valid plan serialises");
        let back = sbw_bus::FaultPlan::from_toml(&again).expect("and parses back");
        assert_eq!(back.to_toml().unwrap(), again);
        let inner: std::sync::Arc<dyn sbw_bus::Transport> =
            std::sync::Arc::new(sbw_bus::InprocTransport::isolated());
        sbw_bus::FaultTransport::new(inner, plan).expect("a valid plan builds a layer");
    }
});
