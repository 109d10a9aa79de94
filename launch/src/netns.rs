//! Linux network namespaces joined by a veth pair: the multi-host tests (deploy/tests/*netns*)
//! and the `link-partition` case of `sbw faults`. Needs root and iproute2's `ip`.

use anyhow::{Context, Result, bail};
use std::process::{Command, Stdio};

/// `ip ARGS...`; its stderr in the error.
pub fn ip(args: &[&str]) -> Result<()> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .context("running `ip` (iproute2)")?;
    if out.status.success() {
        Ok(())
    } else {
        bail!(
            "`ip {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )
    }
}

/// One end of a veth pair.
#[derive(Clone, Debug)]
pub struct End {
    /// Its network namespace, made by [`VethLink::create`] (None: this process's namespace).
    pub netns: Option<String>,
    /// Device name.
    pub dev: String,
    /// IPv4 address (a /24 is assigned).
    pub addr: String,
}

/// A veth pair between two ends, with the namespaces it made; they are deleted on drop (and the
/// pair with them), also when a test fails.
#[derive(Debug)]
pub struct VethLink {
    /// End a.
    pub a: End,
    /// End b (must be in a namespace).
    pub b: End,
    made: Vec<String>,
}

impl VethLink {
    /// Makes the namespaces of both ends, the pair, the addresses, and brings the pair and each
    /// namespace's loopback up. On failure whatever was made is removed.
    pub fn create(a: End, b: End) -> Result<VethLink> {
        if b.netns.is_none() {
            bail!(
                "veth end {}: needs a namespace (its deletion removes the pair)",
                b.dev
            );
        }
        let mut link = VethLink {
            a,
            b,
            made: Vec::new(),
        };
        for ns in [&link.a.netns, &link.b.netns].into_iter().flatten() {
            ip(&["netns", "add", ns])?;
            link.made.push(ns.clone());
        }
        let (a, b) = (link.a.clone(), link.b.clone());
        ip(&[
            "link", "add", &a.dev, "type", "veth", "peer", "name", &b.dev,
        ])?;
        for end in [&a, &b] {
            let cidr = format!("{}/24", end.addr);
            match &end.netns {
                Some(ns) => {
                    ip(&["link", "set", &end.dev, "netns", ns])?;
                    ip(&["-n", ns, "addr", "add", &cidr, "dev", &end.dev])?;
                    ip(&["-n", ns, "link", "set", &end.dev, "up"])?;
                    ip(&["-n", ns, "link", "set", "lo", "up"])?;
                }
                None => {
                    ip(&["addr", "add", &cidr, "dev", &end.dev])?;
                    ip(&["link", "set", &end.dev, "up"])?;
                }
            }
        }
        Ok(link)
    }

    /// Takes end b's device down (a cut link: both directions) or up again.
    pub fn set_b_up(&self, up: bool) -> Result<()> {
        let ns = self.b.netns.as_deref().unwrap_or_default();
        ip(&[
            "-n",
            ns,
            "link",
            "set",
            &self.b.dev,
            if up { "up" } else { "down" },
        ])
    }
}

impl Drop for VethLink {
    fn drop(&mut self) {
        for ns in &self.made {
            let _ = ip(&["netns", "del", ns]);
        }
        // A pair whose ends were both left in this namespace (creation failed half-way).
        let _ = Command::new("ip")
            .args(["link", "del", &self.a.dev])
            .stderr(Stdio::null())
            .status();
    }
}
