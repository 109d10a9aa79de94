//! What `sbw certs` is asked to issue, and the names it gives: certificate CN, Zenoh user.

use std::net::IpAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rcgen::SanType;

/// The identities issued by default.
pub const DEFAULT_IDENTITIES: [&str; 5] =
    ["bridge", "controller", "recorder", "operator", "router"];

/// Where the files are installed on a machine by default (the rendered configs point there).
pub const DEFAULT_INSTALL_DIR: &str = "/etc/sbw/certs";

/// What to issue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertOptions {
    /// Rig name.
    pub rig: String,
    /// Validity (days).
    pub days: u32,
    /// Identities (each issued once, in this order).
    pub identities: Vec<String>,
    /// Extra SANs: (identity or None for all, name).
    pub sans: Vec<(Option<String>, String)>,
    /// Path written into the rendered configs.
    pub install_dir: PathBuf,
    /// Overwrite existing files.
    pub force: bool,
}

impl CertOptions {
    /// The default identities for `rig`, installed in `install_dir`.
    pub fn new(rig: &str, install_dir: &Path) -> Self {
        Self {
            rig: rig.to_owned(),
            days: 365,
            identities: DEFAULT_IDENTITIES.iter().map(|s| (*s).to_owned()).collect(),
            sans: Vec::new(),
            install_dir: install_dir.to_owned(),
            force: false,
        }
    }

    /// Rejects what cannot be issued, naming the option and the value.
    pub fn validate(&self) -> Result<()> {
        sbw_schemas::validate_name("rig", &self.rig)
            .map_err(|e| anyhow::anyhow!("--rig {:?}: {e}", self.rig))?;
        if !is_dns_label(&self.rig) {
            bail!(
                "--rig {:?}: must be lowercase letters, digits and '-' (it becomes part of the certificate names <identity>.<rig>.sbw)",
                self.rig
            );
        }
        if !(1..=36_500).contains(&self.days) {
            bail!("--days {}: must be in 1..=36500", self.days);
        }
        for id in &self.identities {
            if !is_dns_label(id) {
                bail!("--identity {id:?}: must be lowercase letters, digits and '-'");
            }
            if id == "ca" {
                bail!("--identity \"ca\": reserved for the certificate authority");
            }
        }
        for (i, id) in self.identities.iter().enumerate() {
            if self.identities[..i].contains(id) {
                bail!("--identity {id:?}: given twice");
            }
        }
        for (who, name) in &self.sans {
            if let Some(w) = who
                && !self.identities.contains(w)
            {
                bail!(
                    "--san {w}={name}: no identity {w:?} (issued: {})",
                    self.identities.join(", ")
                );
            }
            san_of(name).with_context(|| format!("--san {name:?}"))?;
        }
        let dir = self.install_dir.to_string_lossy();
        if dir.contains(['"', '\\', '\n', '\r']) || dir.contains("{{") {
            bail!(
                "--install-dir {dir:?}: must not contain quotes, backslashes, newlines or '{{{{'"
            );
        }
        if !self.install_dir.is_absolute() {
            bail!("--install-dir {dir:?}: must be an absolute path (the services read it)");
        }
        Ok(())
    }
}

fn is_dns_label(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 63
        && !s.starts_with('-')
        && !s.ends_with('-')
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
}

/// A SAN from `--san`: an IP address, else a DNS name.
pub(crate) fn san_of(name: &str) -> Result<SanType> {
    if let Ok(ip) = name.parse::<IpAddr>() {
        return Ok(SanType::IpAddress(ip));
    }
    let valid = !name.is_empty()
        && name.len() <= 253
        && name.split('.').all(|l| {
            !l.is_empty()
                && l.len() <= 63
                && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
        });
    if !valid {
        bail!("not an IP address nor a DNS name");
    }
    Ok(SanType::DnsName(name.try_into()?))
}

/// The certificate CN (and DNS SAN) of an identity: `<identity>.<rig>.sbw`.
pub fn common_name(identity: &str, rig: &str) -> String {
    format!("{identity}.{rig}.sbw")
}

/// The Zenoh user name of an identity: `<rig>-<identity>`.
pub fn user_name(identity: &str, rig: &str) -> String {
    format!("{rig}-{identity}")
}

/// A `--san` argument: `IDENTITY=NAME` for one identity, or `NAME` for every leaf.
pub fn parse_san(s: &str) -> (Option<String>, String) {
    match s.split_once('=') {
        Some((who, name)) => (Some(who.to_owned()), name.to_owned()),
        None => (None, s.to_owned()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::templates;

    #[test]
    fn names_follow_the_acl() {
        assert_eq!(common_name("controller", "bench1"), "controller.bench1.sbw");
        assert_eq!(user_name("bridge", "bench1"), "bench1-bridge");
        for t in [templates::BRIDGE, templates::CONTROLLER, templates::ROUTER] {
            assert!(t.contains("controller.{{rig}}.sbw") || t.contains("bridge.{{rig}}.sbw"));
        }
    }

    #[test]
    fn options_are_validated_by_name() {
        let mut o = CertOptions::new("bench1", Path::new("/etc/sbw/certs"));
        o.validate().unwrap();
        o.rig = "Bench_1".into();
        assert!(o.validate().unwrap_err().to_string().contains("--rig"));
        let mut o = CertOptions::new("bench1", Path::new("/etc/sbw/certs"));
        o.days = 0;
        assert!(o.validate().unwrap_err().to_string().contains("--days 0"));
        let mut o = CertOptions::new("bench1", Path::new("/etc/sbw/certs"));
        o.sans = vec![(Some("nobody".into()), "1.2.3.4".into())];
        assert!(o.validate().unwrap_err().to_string().contains("nobody"));
        let mut o = CertOptions::new("bench1", Path::new("/etc/sbw/certs"));
        o.sans = vec![(None, "bad name!".into())];
        assert!(o.validate().unwrap_err().to_string().contains("bad name!"));
        let mut o = CertOptions::new("bench1", Path::new("relative"));
        assert!(o.validate().unwrap_err().to_string().contains("absolute"));
        o.install_dir = PathBuf::from("/a\"b");
        assert!(o.validate().unwrap_err().to_string().contains("quotes"));
        let mut o = CertOptions::new("bench1", Path::new("/x"));
        o.identities.push("bridge".into());
        assert!(o.validate().unwrap_err().to_string().contains("twice"));
    }
}
