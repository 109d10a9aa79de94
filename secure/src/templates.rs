//! The Zenoh templates of `deploy/zenoh/`, compiled in so that `sbw certs` works anywhere, and
//! how they are filled for one rig and identity.

use std::path::Path;

use anyhow::{Result, bail};

/// Rig side, peer-to-peer, listener.
pub const BRIDGE: &str = include_str!("../../deploy/zenoh/secure-bridge.json5");
/// Controller, peer-to-peer, dials the rig side.
pub const CONTROLLER: &str = include_str!("../../deploy/zenoh/secure-controller.json5");
/// Any other identity, peer-to-peer, dials the rig side.
pub const PEER: &str = include_str!("../../deploy/zenoh/secure-peer.json5");
/// Router of the bench network.
pub const ROUTER: &str = include_str!("../../deploy/zenoh/router.json5");
/// A node as a client of the router.
pub const ROUTER_CLIENT: &str = include_str!("../../deploy/zenoh/router-client.json5");

/// Fills `{{rig}}`, `{{dir}}`, `{{identity}}`, `{{user}}`, `{{password}}` in a template;
/// fails on any placeholder left over.
pub fn render(
    template: &str,
    rig: &str,
    dir: &Path,
    identity: &str,
    user: &str,
    password: &str,
) -> Result<String> {
    let dir = dir.to_string_lossy();
    let dir = dir.trim_end_matches('/');
    let out = template
        .replace("{{rig}}", rig)
        .replace("{{dir}}", dir)
        .replace("{{identity}}", identity)
        .replace("{{user}}", user)
        .replace("{{password}}", password);
    if let Some(i) = out.find("{{") {
        let end = out[i..].find("}}").map_or(out.len(), |j| i + j + 2);
        bail!("template placeholder {} not filled", &out[i..end]);
    }
    Ok(out)
}

/// Checks that Zenoh parses a rendered config (syntax, field names and types).
pub fn check_zenoh_config(path: &Path) -> Result<()> {
    let z = sbw_bus::ZenohConfig {
        config_file: Some(path.to_owned()),
        ..sbw_bus::ZenohConfig::default()
    };
    sbw_bus::zenoh_config(&z)
        .map(|_| ())
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::templates;

    #[test]
    fn every_template_that_dials_sends_its_certificate() {
        // zenoh-link-tls dials without the client certificate unless enable_mtls is set, and a
        // listener with mutual TLS then refuses the link (router-client.json5 once lacked it).
        for (name, t) in [
            ("secure-bridge", templates::BRIDGE),
            ("secure-controller", templates::CONTROLLER),
            ("secure-peer", templates::PEER),
            ("router", templates::ROUTER),
            ("router-client", templates::ROUTER_CLIENT),
        ] {
            assert!(t.contains("connect_certificate"), "{name}");
            assert!(t.contains("enable_mtls: true"), "{name}.json5: enable_mtls");
        }
    }

    #[test]
    fn render_fills_every_placeholder() {
        let out = render(
            templates::BRIDGE,
            "r1",
            Path::new("/etc/sbw/certs/"),
            "bridge",
            "r1-bridge",
            "pw",
        )
        .unwrap();
        assert!(out.contains("\"/etc/sbw/certs/ca.pem\""));
        assert!(out.contains("sbw/r1/command"));
        assert!(!out.contains("{{"));
        let e = render("{{nope}}", "r", Path::new("/d"), "i", "u", "p").unwrap_err();
        assert!(e.to_string().contains("{{nope}}"), "{e}");
    }
}
