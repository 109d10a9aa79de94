//! Studies on the in-process loop of [`sbw_sim`]: the paper's reproduction (Tables 2-6),
//! parameter sweeps and their presets, the figures, and the progress bar of long runs.

pub mod figures;
pub mod paper;
pub mod plot;
pub mod presets;
pub mod progress;
pub mod reproduce;
pub mod sweep;
