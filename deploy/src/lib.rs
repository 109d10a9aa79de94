//! The `sbw` library behind the `sbw` command: scenarios, the in-process simulation loop, the
//! paper reproduction, parameter studies, CSV/JSON/plot output.

pub mod bench_loop;
pub mod certs;
pub mod cli;
pub mod control;
pub mod emulator;
pub mod faults;
pub mod fuzzy_bridge;
pub mod hil;
pub mod launch;
pub mod netns;
pub mod node;
pub mod output;
pub mod paper;
pub mod plot;
pub mod presets;
pub mod progress;
pub mod reproduce;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod toml_loc;
