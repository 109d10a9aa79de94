//! Issuing the bench's certificate authority and every identity: keys, certificates, the
//! user/password dictionary and the rendered Zenoh configs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use rcgen::{
    BasicConstraints, Certificate, CertificateParams, DistinguishedName, DnType,
    ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose,
};

use crate::files::{make_dir, random_password, write_file};
use crate::options::{CertOptions, common_name, san_of, user_name};
use crate::templates::{self, check_zenoh_config, render};

/// One issued identity.
#[derive(Clone, PartialEq, Eq)]
pub struct IssuedIdentity {
    /// Identity name.
    pub name: String,
    /// Certificate CN.
    pub common_name: String,
    /// Zenoh user.
    pub user: String,
    /// Zenoh password (random).
    pub password: String,
    /// Certificate (PEM file).
    pub cert: PathBuf,
    /// Private key (PEM file, 0600).
    pub key: PathBuf,
    /// Rendered peer-to-peer Zenoh config.
    pub zenoh_peer: PathBuf,
    /// Rendered router-client Zenoh config.
    pub zenoh_client: PathBuf,
}

impl std::fmt::Debug for IssuedIdentity {
    // The password stays out of logs and panic messages.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IssuedIdentity")
            .field("name", &self.name)
            .field("common_name", &self.common_name)
            .field("user", &self.user)
            .field("cert", &self.cert)
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

/// What `generate` wrote.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// Output directory.
    pub dir: PathBuf,
    /// CA certificate.
    pub ca_cert: PathBuf,
    /// CA key.
    pub ca_key: PathBuf,
    /// User/password dictionary.
    pub dictionary: PathBuf,
    /// Rendered router config.
    pub zenoh_router: PathBuf,
    /// Per identity.
    pub identities: Vec<IssuedIdentity>,
}

impl Bundle {
    /// The identity called `name`.
    pub fn identity(&self, name: &str) -> Option<&IssuedIdentity> {
        self.identities.iter().find(|i| i.name == name)
    }
}

/// From one day ago (clock skew between machines) to `days` from now.
fn validity(params: &mut CertificateParams, days: u32) -> Result<()> {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .context("the system clock is before 1970")?
        .as_secs();
    // rcgen's date type, reached from the epoch (no direct dependency on `time`).
    let epoch = rcgen::date_time_ymd(1970, 1, 1);
    params.not_before = epoch + Duration::from_secs(now.saturating_sub(86_400));
    params.not_after = epoch + Duration::from_secs(now + u64::from(days) * 86_400);
    Ok(())
}

/// Issues the CA and every identity into `dir`, renders the Zenoh configs; see the crate
/// documentation for the files.
pub fn generate(dir: &Path, o: &CertOptions) -> Result<Bundle> {
    o.validate()?;
    make_dir(dir)?;
    let zdir = dir.join("zenoh");
    make_dir(&zdir)?;

    let (ca_key, ca_cert) = issue_ca(o)?;
    let mut issued = Vec::new();
    let mut dictionary = String::new();
    for id in &o.identities {
        let identity = issue_identity(id, o, dir, &zdir, &ca_cert, &ca_key)?;
        let _ = writeln!(dictionary, "{}:{}", identity.user, identity.password);
        issued.push(identity);
    }
    let ca_cert_path = dir.join("ca.pem");
    let ca_key_path = dir.join("ca-key.pem");
    write_file(&ca_cert_path, ca_cert.pem().as_bytes(), 0o644, o.force)?;
    write_file(
        &ca_key_path,
        ca_key.serialize_pem().as_bytes(),
        0o600,
        o.force,
    )?;
    let dict_path = dir.join("usrpwd.txt");
    write_file(&dict_path, dictionary.as_bytes(), 0o600, o.force)?;
    let router_path = zdir.join("router.json5");
    let (ruser, rpass) = issued.iter().find(|i| i.name == "router").map_or_else(
        || (user_name("router", &o.rig), String::from("unused")),
        |i| (i.user.clone(), i.password.clone()),
    );
    let text = render(
        templates::ROUTER,
        &o.rig,
        &o.install_dir,
        "router",
        &ruser,
        &rpass,
    )?;
    write_file(&router_path, text.as_bytes(), 0o600, o.force)?;
    check_zenoh_config(&router_path)?;
    Ok(Bundle {
        dir: dir.to_owned(),
        ca_cert: ca_cert_path,
        ca_key: ca_key_path,
        dictionary: dict_path,
        zenoh_router: router_path,
        identities: issued,
    })
}

/// The CA: constrained to sign end-entity certificates only.
fn issue_ca(o: &CertOptions) -> Result<(KeyPair, Certificate)> {
    let ca_key = KeyPair::generate().context("generating the CA key")?;
    let mut ca = CertificateParams::default();
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, format!("sbw bench CA {}", o.rig));
    dn.push(DnType::OrganizationName, "sbw");
    ca.distinguished_name = dn;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    validity(&mut ca, o.days)?;
    let ca_cert: Certificate = ca.self_signed(&ca_key).context("self-signing the CA")?;

    Ok((ca_key, ca_cert))
}

/// Key, certificate and Zenoh configs of one identity, signed by the CA.
fn issue_identity(
    id: &str,
    o: &CertOptions,
    dir: &Path,
    zdir: &Path,
    ca_cert: &Certificate,
    ca_key: &KeyPair,
) -> Result<IssuedIdentity> {
    let key = KeyPair::generate().with_context(|| format!("generating the {id} key"))?;
    let cn = common_name(id, &o.rig);
    let p = leaf_params(id, &cn, o)?;
    let cert = p
        .signed_by(&key, ca_cert, ca_key)
        .with_context(|| format!("signing the {id} certificate"))?;
    let cert_path = dir.join(format!("{id}.pem"));
    let key_path = dir.join(format!("{id}-key.pem"));
    write_file(&cert_path, cert.pem().as_bytes(), 0o644, o.force)?;
    write_file(&key_path, key.serialize_pem().as_bytes(), 0o600, o.force)?;
    let user = user_name(id, &o.rig);
    let password = random_password()?;
    let (peer_path, client_path) = identity_configs(id, o, zdir, &user, &password)?;
    Ok(IssuedIdentity {
        name: id.to_owned(),
        common_name: cn,
        user,
        password,
        cert: cert_path,
        key: key_path,
        zenoh_peer: peer_path,
        zenoh_client: client_path,
    })
}

/// A leaf certificate for `cn`: TLS server and client, the SANs of `o` for it.
fn leaf_params(id: &str, cn: &str, o: &CertOptions) -> Result<CertificateParams> {
    let mut p = CertificateParams::default();
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, cn.to_owned());
    dn.push(DnType::OrganizationName, "sbw");
    p.distinguished_name = dn;
    p.is_ca = IsCa::ExplicitNoCa;
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    // Peers accept and dial alike.
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let mut sans = vec![
        san_of(cn)?,
        san_of("localhost")?,
        san_of("127.0.0.1")?,
        san_of("::1")?,
    ];
    for (who, name) in &o.sans {
        if who.as_deref().is_none_or(|w| w == id) {
            let s = san_of(name)?;
            if !sans.contains(&s) {
                sans.push(s);
            }
        }
    }
    p.subject_alt_names = sans;
    validity(&mut p, o.days)?;
    Ok(p)
}

/// The peer-to-peer and router-client configs of an identity. The router's one config is
/// router.json5, rendered by [`generate`] once every password is known.
fn identity_configs(
    id: &str,
    o: &CertOptions,
    zdir: &Path,
    user: &str,
    password: &str,
) -> Result<(PathBuf, PathBuf)> {
    if id == "router" {
        return Ok((zdir.join("router.json5"), zdir.join("router.json5")));
    }
    let peer_template = match id {
        "bridge" => templates::BRIDGE,
        "controller" => templates::CONTROLLER,
        _ => templates::PEER,
    };
    let peer_path = zdir.join(format!("{id}.json5"));
    let client_path = zdir.join(format!("{id}-client.json5"));
    for (t, path) in [
        (peer_template, &peer_path),
        (templates::ROUTER_CLIENT, &client_path),
    ] {
        let text = render(t, &o.rig, &o.install_dir, id, user, password)?;
        write_file(path, text.as_bytes(), 0o600, o.force)?;
        check_zenoh_config(path)?;
    }
    Ok((peer_path, client_path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::DEFAULT_IDENTITIES;

    #[test]
    fn generate_writes_keys_private_and_refuses_to_overwrite() {
        use std::os::unix::fs::PermissionsExt as _;
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("certs");
        let mut o = CertOptions::new("r1", &dir);
        o.sans = vec![(Some("bridge".into()), "10.0.0.2".into())];
        let b = generate(&dir, &o).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&b.ca_key), 0o600);
        assert_eq!(mode(&b.dictionary), 0o600);
        assert_eq!(mode(&b.ca_cert), 0o644);
        assert_eq!(mode(&dir), 0o700);
        for i in &b.identities {
            assert_eq!(mode(&i.key), 0o600, "{}", i.key.display());
            assert_eq!(mode(&i.zenoh_peer), 0o600);
            let pem = std::fs::read_to_string(&i.cert).unwrap();
            assert!(pem.starts_with("-----BEGIN CERTIFICATE-----"));
            let key = std::fs::read_to_string(&i.key).unwrap();
            assert!(
                key.starts_with("-----BEGIN PRIVATE KEY-----"),
                "PKCS#8 for zenoh"
            );
        }
        let dict = std::fs::read_to_string(&b.dictionary).unwrap();
        assert_eq!(dict.lines().count(), DEFAULT_IDENTITIES.len());
        let ctrl = b.identity("controller").unwrap();
        assert!(dict.contains(&format!("r1-controller:{}", ctrl.password)));
        let cfg = std::fs::read_to_string(&ctrl.zenoh_peer).unwrap();
        assert!(cfg.contains(&ctrl.password));
        assert!(cfg.contains(&format!("{}/controller-key.pem", dir.display())));
        // The certificate carries the CN the ACL names and the extra SAN.
        let der = pem_body(&std::fs::read_to_string(&b.identity("bridge").unwrap().cert).unwrap());
        assert!(contains(&der, b"bridge.r1.sbw"));
        assert!(contains(&der, &[10, 0, 0, 2]));
        let ctrl_der =
            pem_body(&std::fs::read_to_string(&b.identity("controller").unwrap().cert).unwrap());
        assert!(
            !contains(&ctrl_der, &[10, 0, 0, 2]),
            "bridge= SAN only on the bridge"
        );
        // Nothing is overwritten without --force.
        let old_ca = std::fs::read(&b.ca_cert).unwrap();
        let e = generate(&dir, &o).unwrap_err().to_string();
        assert!(e.contains("exists"), "{e}");
        assert_eq!(std::fs::read(&b.ca_cert).unwrap(), old_ca);
        o.force = true;
        let again = generate(&dir, &o).unwrap();
        assert_ne!(std::fs::read(&again.ca_cert).unwrap(), old_ca, "a new CA");
    }

    fn contains(hay: &[u8], needle: &[u8]) -> bool {
        hay.windows(needle.len()).any(|w| w == needle)
    }

    fn pem_body(pem: &str) -> Vec<u8> {
        // Minimal base64 decoder for the test (the PEM body of one certificate).
        let b64: String = pem.lines().filter(|l| !l.starts_with("-----")).collect();
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            _ => 63,
        };
        let bytes: Vec<u8> = b64.bytes().filter(|&c| c != b'=').collect();
        let mut out = Vec::new();
        for chunk in bytes.chunks(4) {
            let mut n = 0u32;
            for (i, &c) in chunk.iter().enumerate() {
                n |= u32::from(val(c)) << (18 - 6 * i);
            }
            let k = chunk.len() * 6 / 8;
            for i in 0..k {
                out.push((n >> (16 - 8 * i)) as u8);
            }
        }
        out
    }
}
