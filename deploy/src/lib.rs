//! The `sbw` library behind the `sbw` command: scenarios, the in-process simulation loop, the
//! paper reproduction, parameter studies, CSV/JSON/plot output.

pub mod toml_loc;
pub mod scenario;
pub mod sim;
pub mod fuzzy_bridge;
pub mod output;
pub mod plot;
pub mod cli;
pub mod presets;
pub mod progress;
pub mod reproduce;
pub mod sweep;
pub mod node;
pub mod launch;
pub mod bench_loop;
pub mod paper;
