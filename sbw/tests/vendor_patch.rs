//! The TLS link Zenoh uses must be the patched one (vendor/README.md, eclipse-zenoh/zenoh#2557):
//! without the patch, nodes crash with SIGILL on the secured bench link.

use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

#[test]
fn zenoh_link_tls_is_the_patched_vendored_copy() {
    let lock = std::fs::read_to_string(root().join("Cargo.lock")).unwrap();
    let entry = lock
        .split("[[package]]")
        .find(|p| p.contains("name = \"zenoh-link-tls\""))
        .expect("zenoh-link-tls in Cargo.lock");
    // A path dependency has no `source` (a crates.io one has `source = "registry+..."`).
    assert!(
        !entry.contains("source ="),
        "zenoh-link-tls comes from the registry, not vendor/: {entry}"
    );
    let src = std::fs::read_to_string(root().join("vendor/zenoh-link-tls/src/unicast.rs")).unwrap();
    assert!(
        src.contains("PATCH (sbw)"),
        "vendor/zenoh-link-tls is not patched"
    );
    assert!(
        !src.contains("inner: UnsafeCell<TlsStream"),
        "the racy UnsafeCell is back"
    );
    // The vendored version moves with the zenoh the workspace uses.
    let zenoh = lock
        .split("[[package]]")
        .find(|p| p.contains("name = \"zenoh\"\n"))
        .expect("zenoh in Cargo.lock");
    let version = |p: &str| {
        p.lines()
            .find_map(|l| l.strip_prefix("version = "))
            .map(str::to_owned)
    };
    assert_eq!(version(entry), version(zenoh));
}
