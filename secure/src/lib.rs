//! `sbw certs`: the key material and the Zenoh configurations of a secured bench (issue 9).
//!
//! One run writes, into `--out DIR`:
//! - `ca.pem` + `ca-key.pem`: the bench's own certificate authority (ECDSA P-256, path
//!   length 0: it signs leaf certificates only). Keep `ca-key.pem` off the bench and control
//!   machines; it is only needed to issue more certificates.
//! - `<identity>.pem` + `<identity>-key.pem` for every identity (default: bridge, controller,
//!   recorder, operator, router): leaf certificates with CN `<identity>.<rig>.sbw` (the names
//!   the access control of `deploy/zenoh/*.json5` uses), usable for TLS server and client
//!   authentication (in peer-to-peer Zenoh any node may accept or dial), with SANs
//!   `<identity>.<rig>.sbw`, `localhost`, `127.0.0.1`, `::1` and every `--san` for it.
//! - `usrpwd.txt`: the Zenoh user/password dictionary (`<rig>-<identity>:<random password>`
//!   per line), read by whoever accepts links (bridge, router).
//! - `zenoh/`: the templates of `deploy/zenoh/` rendered for this rig and these identities:
//!   `bridge.json5`, `controller.json5` (peer-to-peer), `<identity>.json5` for the others,
//!   `router.json5` and `<identity>-client.json5` (router topology). They contain the
//!   identity's password.
//!
//! Private keys, the dictionary and the rendered configs are written with mode 0600, the
//! certificates 0644, the directories 0700. Existing files are never overwritten without
//! `--force` (re-issuing the CA would lock every machine out until all are updated).
//!
//! The crypto backend is *ring*, the one Zenoh 1.10's rustls already uses (no second TLS
//! library in the binary). Keys are ECDSA P-256 / SHA-256, serialised as PKCS#8 PEM, which
//! `zenoh-link-tls` reads.

use std::fmt::Write as _;
use std::io::{Read as _, Write as _};
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use rcgen::{
    BasicConstraints, Certificate, CertificateParams, DistinguishedName, DnType,
    ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose, SanType,
};
use sbw_runtime::StopFlag;

/// The identities issued by default.
pub const DEFAULT_IDENTITIES: [&str; 5] =
    ["bridge", "controller", "recorder", "operator", "router"];

/// Where the files are installed on a machine by default (the rendered configs point there).
pub const DEFAULT_INSTALL_DIR: &str = "/etc/sbw/certs";

/// The Zenoh templates (deploy/zenoh/), compiled in so that `sbw certs` works anywhere.
pub mod templates {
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
}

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
            if let Some(w) = who {
                if !self.identities.contains(w) {
                    bail!(
                        "--san {w}={name}: no identity {w:?} (issued: {})",
                        self.identities.join(", ")
                    );
                }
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

fn san_of(name: &str) -> Result<SanType> {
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

fn random_password() -> Result<String> {
    // 24 characters of [A-Za-z0-9] from the kernel's CSPRNG: ~143 bits.
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
    let mut f = std::fs::File::open("/dev/urandom").context("opening /dev/urandom")?;
    let mut out = String::with_capacity(24);
    let mut buf = [0u8; 64];
    while out.len() < 24 {
        f.read_exact(&mut buf).context("reading /dev/urandom")?;
        // Rejection sampling keeps the characters uniform (62 does not divide 256).
        for b in buf {
            if usize::from(b) < 62 * 4 && out.len() < 24 {
                out.push(char::from(ALPHABET[usize::from(b) % 62]));
            }
        }
    }
    Ok(out)
}

/// Writes `data` to `path` with `mode`, refusing to overwrite unless `force`.
fn write_file(path: &Path, data: &[u8], mode: u32, force: bool) -> Result<()> {
    use std::os::unix::fs::{OpenOptionsExt as _, PermissionsExt as _};
    let mut o = std::fs::OpenOptions::new();
    o.write(true).mode(mode);
    if force {
        o.create(true).truncate(true);
    } else {
        o.create_new(true);
    }
    let mut f = o.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            anyhow::anyhow!(
                "{} exists: not overwritten (use --force to issue new files)",
                path.display()
            )
        } else {
            anyhow::anyhow!("writing {}: {e}", path.display())
        }
    })?;
    // The mode of `open` applies only to new files (and through the umask).
    f.set_permissions(std::fs::Permissions::from_mode(mode))
        .with_context(|| format!("chmod {:o} {}", mode, path.display()))?;
    f.write_all(data)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn make_dir(dir: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .with_context(|| format!("chmod 700 {}", dir.display()))?;
    Ok(())
}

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

/// Issues the CA and every identity into `dir`, renders the Zenoh configs; see the module
/// documentation for the files.
pub fn generate(dir: &Path, o: &CertOptions) -> Result<Bundle> {
    o.validate()?;
    make_dir(dir)?;
    let zdir = dir.join("zenoh");
    make_dir(&zdir)?;

    // The CA: constrained to sign end-entity certificates only.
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

    let mut issued = Vec::new();
    let mut dictionary = String::new();
    for id in &o.identities {
        let key = KeyPair::generate().with_context(|| format!("generating the {id} key"))?;
        let cn = common_name(id, &o.rig);
        let mut p = CertificateParams::default();
        let mut dn = DistinguishedName::new();
        dn.push(DnType::CommonName, cn.clone());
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
            san_of(&cn)?,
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
        let cert = p
            .signed_by(&key, &ca_cert, &ca_key)
            .with_context(|| format!("signing the {id} certificate"))?;
        let cert_path = dir.join(format!("{id}.pem"));
        let key_path = dir.join(format!("{id}-key.pem"));
        write_file(&cert_path, cert.pem().as_bytes(), 0o644, o.force)?;
        write_file(&key_path, key.serialize_pem().as_bytes(), 0o600, o.force)?;
        let user = user_name(id, &o.rig);
        let password = random_password()?;
        let _ = writeln!(dictionary, "{user}:{password}");
        let peer_template = match id.as_str() {
            "bridge" => templates::BRIDGE,
            "controller" => templates::CONTROLLER,
            _ => templates::PEER,
        };
        // The router's one config is router.json5 (rendered below); the others get a
        // peer-to-peer and a router-client config.
        let (peer_path, client_path) = if id == "router" {
            (zdir.join("router.json5"), zdir.join("router.json5"))
        } else {
            let peer_path = zdir.join(format!("{id}.json5"));
            let client_path = zdir.join(format!("{id}-client.json5"));
            for (t, path) in [
                (peer_template, &peer_path),
                (templates::ROUTER_CLIENT, &client_path),
            ] {
                let text = render(t, &o.rig, &o.install_dir, id, &user, &password)?;
                write_file(path, text.as_bytes(), 0o600, o.force)?;
                check_zenoh_config(path)?;
            }
            (peer_path, client_path)
        };
        issued.push(IssuedIdentity {
            name: id.clone(),
            common_name: cn,
            user,
            password,
            cert: cert_path,
            key: key_path,
            zenoh_peer: peer_path,
            zenoh_client: client_path,
        });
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

/// A `--san` argument: `IDENTITY=NAME` for one identity, or `NAME` for every leaf.
pub fn parse_san(s: &str) -> (Option<String>, String) {
    match s.split_once('=') {
        Some((who, name)) => (Some(who.to_owned()), name.to_owned()),
        None => (None, s.to_owned()),
    }
}

/// `sbw router --config FILE`: a Zenoh router from a JSON5 config until `stop` is set.
pub fn run_router(config: &Path, stop: &StopFlag) -> Result<ExitCode> {
    use zenoh::Wait as _;
    let z = zenoh::Config::from_file(config)
        .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let mode = z.get_json("mode").unwrap_or_default();
    if mode.trim_matches('"') != "router" {
        bail!("{}: mode = {mode}: must be \"router\"", config.display());
    }
    let _session = zenoh::open(z)
        .wait()
        .map_err(|e| anyhow::anyhow!("starting the router of {}: {e}", config.display()))?;
    eprintln!(
        "sbw router: running ({}); SIGINT or SIGTERM stops it",
        config.display()
    );
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(100));
    }
    eprintln!("sbw router: stopped");
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_acl() {
        assert_eq!(common_name("controller", "bench1"), "controller.bench1.sbw");
        assert_eq!(user_name("bridge", "bench1"), "bench1-bridge");
        for t in [templates::BRIDGE, templates::CONTROLLER, templates::ROUTER] {
            assert!(t.contains("controller.{{rig}}.sbw") || t.contains("bridge.{{rig}}.sbw"));
        }
    }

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

    #[test]
    fn passwords_are_random_and_alphanumeric() {
        let a = random_password().unwrap();
        let b = random_password().unwrap();
        assert_eq!(a.len(), 24);
        assert!(a.bytes().all(|c| c.is_ascii_alphanumeric()));
        assert_ne!(a, b);
    }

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
