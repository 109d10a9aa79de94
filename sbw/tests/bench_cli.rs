//! `sbw bench loop --json` and `sbw bench bus --json` print the documented objects
//! (short runs over iceoryx2; the numbers themselves are benchmark figures, not asserted).

#[path = "alone.rs"]
mod alone;

use alone::alone;
use std::process::Command;

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_sbw"))
        .args(args)
        .output()
        .expect("sbw runs");
    assert!(
        out.status.success(),
        "sbw {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout of sbw {args:?} is not one JSON object ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn positive(v: &serde_json::Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"));
    assert!(x.is_finite() && x > 0.0, "{key} = {x} in {v}");
    x
}

#[test]
fn bench_loop_json_has_the_documented_keys() {
    alone("bench_loop_json_has_the_documented_keys", || {
        let v = run_json(&[
            "bench",
            "loop",
            "--transport",
            "iceoryx2",
            "--steps",
            "500",
            "--samples",
            "500",
            "--json",
        ]);
        let ts = v["transports"].as_array().expect("transports array");
        assert_eq!(ts.len(), 1, "{v}");
        let t = &ts[0];
        assert_eq!(t["transport"], "iceoryx2");
        for k in ["steps_per_s", "rtt_p50_us", "rtt_p99_us", "raw_rtt_p50_us"] {
            positive(t, k);
        }
        assert!(t["rtt_p99_us"].as_f64() >= t["rtt_p50_us"].as_f64(), "{t}");
        let rt = t["realtime"].as_array().expect("realtime array");
        let rates: Vec<f64> = rt.iter().filter_map(|r| r["rate_hz"].as_f64()).collect();
        assert_eq!(rates, vec![1000.0, 10000.0], "{t}");
        for r in rt {
            let misses = r["deadline_misses"].as_u64().expect("deadline_misses");
            let steps = r["steps"].as_u64().expect("steps");
            assert!(misses <= steps, "{r}");
            assert!(r["jitter_p99_us"].as_f64().is_some_and(|j| j >= 0.0), "{r}");
        }
        // The lockstep loop under each wait strategy, next to 1 / raw round trip.
        let waits = t["waits"].as_array().expect("waits array");
        let names: Vec<&str> = waits.iter().filter_map(|w| w["wait"].as_str()).collect();
        assert_eq!(names, ["block", "spin", "spin_then_block(1000)"], "{t}");
        for w in waits {
            for k in [
                "steps_per_s",
                "rtt_p50_us",
                "raw_rtt_p50_us",
                "raw_steps_per_s",
            ] {
                positive(w, k);
            }
        }
    });
}

#[test]
fn bench_bus_json_has_the_documented_keys() {
    alone("bench_bus_json_has_the_documented_keys", || {
        let v = run_json(&[
            "bench",
            "bus",
            "--transport",
            "iceoryx2",
            "--samples",
            "300",
            "--wait",
            "block",
            "--json",
        ]);
        let ts = v["transports"].as_array().expect("transports array");
        assert_eq!(ts.len(), 1, "{v}");
        let t = &ts[0];
        assert_eq!(t["name"], "iceoryx2");
        assert_eq!(t["wait"], "block");
        assert_eq!(t["samples"], 300);
        for k in ["p50_us", "p99_us", "raw_p50_us", "raw_p99_us"] {
            positive(t, k);
        }
    });
}
