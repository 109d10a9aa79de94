//! Tests that start graphs of real processes run one at a time and get one retry, under plain
//! `cargo test` as under cargo-nextest (included with `#[path]` by those tests).
//!
//! `cargo test` runs the test binaries one after another and a binary's tests on parallel
//! threads: a lock held for the whole test keeps the process-heavy tests of one binary apart.
//! A failure is retried once, saying so on stderr (`RETRY`), as nextest's `retries = 1` does for
//! these tests (.config/nextest.toml); under nextest, which retries them itself and runs them
//! alone, neither applies.
#![allow(dead_code)]

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;

static ALONE: Mutex<()> = Mutex::new(());

/// Whether cargo-nextest runs this test (it sets `NEXTEST_RUN_ID` for every test process).
fn under_nextest() -> bool {
    std::env::var_os("NEXTEST_RUN_ID").is_some() || std::env::var_os("NEXTEST").is_some()
}

/// Runs `body` with no other process-heavy test of this binary running; once more if it fails.
pub fn alone(name: &str, body: impl Fn()) {
    let _only = ALONE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if under_nextest() {
        return body();
    }
    retry_once(name, body);
}

/// Runs `body`; once more if it panics, saying so on stderr; the second panic goes on.
fn retry_once(name: &str, body: impl Fn()) {
    let Err(first) = catch_unwind(AssertUnwindSafe(&body)) else {
        return;
    };
    let why = first
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| first.downcast_ref::<&str>().copied())
        .unwrap_or("a panic");
    eprintln!("RETRY {name}: the first run failed ({why}); running it again");
    if let Err(second) = catch_unwind(AssertUnwindSafe(&body)) {
        eprintln!("RETRY {name}: failed again");
        resume_unwind(second);
    }
    eprintln!("RETRY {name}: passed on the retry");
}

#[test]
fn a_failure_is_retried_once_and_a_second_one_fails_the_test() {
    use std::sync::atomic::{AtomicU32, Ordering};
    let runs = AtomicU32::new(0);
    retry_once("flaky once", || {
        assert!(runs.fetch_add(1, Ordering::Relaxed) > 0, "first run fails");
    });
    assert_eq!(runs.load(Ordering::Relaxed), 2);
    let runs = AtomicU32::new(0);
    let twice = catch_unwind(AssertUnwindSafe(|| {
        retry_once("always", || {
            runs.fetch_add(1, Ordering::Relaxed);
            panic!("always fails");
        })
    }));
    assert!(twice.is_err(), "a test that fails twice passed");
    assert_eq!(runs.load(Ordering::Relaxed), 2);
}
