#![no_main]
//! Scenario files: parse, validate, and build what a run builds from a valid file (the plant,
//! every controller, the scorer), then run a few steps: none of it may panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = sbw_sim::Scenario::from_toml_str(text, "fuzz.toml") {
        let _ = s.steps();
        for kind in sbw_sim::ControllerKind::ALL {
            if let Ok(mut core) = sbw_sim::LoopCore::new(&s, kind) {
                let _ = sbw_sim::Scorer::new(&s, 0, false);
                for k in 0..s.steps().min(20) {
                    let (m, r) = core.sample(k);
                    let out = core.control(&m, &r);
                    if core.apply(k, out.tau_sm).is_err() {
                        break;
                    }
                }
            }
        }
    }
});
