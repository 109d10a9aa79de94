//! `cargo run --release -p sbw-bus --example bench_bus -- [--transport T]... [--wait W]...
//! [--samples N] [--json]`: the ping-pong benchmark of `sbw_bus::bench` (what `sbw bench bus` runs).

use sbw_bus::bench::{BenchOptions, run};

fn main() {
    let mut opts = BenchOptions::default();
    let (mut transports, mut waits, mut json) = (Vec::new(), Vec::new(), false);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("{name} needs a value");
                std::process::exit(2)
            })
        };
        let parsed = match a.as_str() {
            "--transport" => value("--transport").parse().map(|t| transports.push(t)),
            "--wait" => value("--wait").parse().map(|w| waits.push(w)),
            "--samples" => {
                let v = value("--samples");
                v.parse().map(|n| opts.samples = n).map_err(|_| {
                    sbw_bus::BusError::ConfigParse(format!("--samples {v}: not a number"))
                })
            }
            "--json" => {
                json = true;
                Ok(())
            }
            other => Err(sbw_bus::BusError::ConfigParse(format!(
                "unknown argument {other}"
            ))),
        };
        if let Err(e) = parsed {
            eprintln!("{e}");
            std::process::exit(2);
        }
    }
    if !transports.is_empty() {
        opts.transports = transports;
    }
    if !waits.is_empty() {
        opts.waits = waits;
    }
    match run(&opts) {
        Ok(r) if json => println!("{}", serde_json::to_string(&r).unwrap_or_default()),
        Ok(r) => print!("{}", r.table()),
        Err(e) => {
            eprintln!("bench failed: {e}");
            std::process::exit(1);
        }
    }
}
