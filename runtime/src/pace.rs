//! Pacing on the monotonic clock.

use std::time::{Duration, Instant};

/// Sleeps until `spin` before `at`, then spins to `at` (a sleep wakes late by the scheduler's
/// latency; the spin takes the last stretch exactly).
#[inline]
pub fn sleep_until(at: Instant, spin: Duration) {
    let now = Instant::now();
    if at > now + spin {
        std::thread::sleep(at - now - spin);
    }
    while Instant::now() < at {
        std::hint::spin_loop();
    }
}
