//! A progress bar on stderr that appears only when stderr is a terminal and the work takes more
//! than a moment. Shared between threads (parallel runs add to one bar).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How long work runs before the bar shows.
const DELAY: Duration = Duration::from_millis(400);

#[derive(Debug)]
struct Inner {
    total: u64,
    done: AtomicU64,
    start: Instant,
    label: String,
    bar: Mutex<Option<ProgressBar>>,
}

/// A lazily shown progress bar over `total` units (control steps).
#[derive(Debug, Clone)]
pub struct Progress {
    inner: Option<Arc<Inner>>,
}

impl Progress {
    /// A bar over `total` units, shown only if `enabled` and stderr is a terminal.
    pub fn new(total: u64, label: &str, enabled: bool) -> Self {
        let on = enabled && std::io::stderr().is_terminal();
        Self {
            inner: on.then(|| {
                Arc::new(Inner {
                    total,
                    done: AtomicU64::new(0),
                    start: Instant::now(),
                    label: label.to_owned(),
                    bar: Mutex::new(None),
                })
            }),
        }
    }

    /// A bar that never shows.
    pub fn hidden() -> Self {
        Self { inner: None }
    }

    /// Adds `delta` finished units.
    pub fn inc(&self, delta: u64) {
        let Some(inner) = &self.inner else {
            return;
        };
        let done = inner.done.fetch_add(delta, Ordering::Relaxed) + delta;
        if inner.start.elapsed() < DELAY {
            return;
        }
        let Ok(mut guard) = inner.bar.lock() else {
            return;
        };
        let bar = guard.get_or_insert_with(|| {
            let bar =
                ProgressBar::with_draw_target(Some(inner.total), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template(
                "{msg} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_message(inner.label.clone());
            bar
        });
        bar.set_position(done.min(inner.total));
    }

    /// A callback for [`sbw_sim::run`] that reports the increments of one run.
    pub fn run_callback(&self) -> impl FnMut(u64) + '_ {
        let mut last = 0;
        move |done| {
            self.inc(done.saturating_sub(last));
            last = done;
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(inner) = &self.inner
            && let Ok(guard) = inner.bar.lock()
            && let Some(bar) = guard.as_ref()
        {
            bar.finish_and_clear();
        }
    }
}
