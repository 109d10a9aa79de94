//! `sbw certs`: the CA, certificates, passwords and Zenoh configs of a secured bench.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use sbw_secure::{CertOptions, DEFAULT_INSTALL_DIR, generate, parse_san};

/// `sbw certs` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Files written (keys, usrpwd.txt and zenoh/*.json5 with mode 0600):\n  \
ca.pem ca-key.pem               the bench CA (keep ca-key.pem on no bench or control machine)\n  \
<id>.pem <id>-key.pem           one per identity, CN <id>.<rig>.sbw\n  \
usrpwd.txt                      Zenoh user:password dictionary (users <rig>-<id>)\n  \
zenoh/bridge.json5              rig side, peer-to-peer (mTLS + usrpwd + access control)\n  \
zenoh/controller.json5          controller, peer-to-peer\n  \
zenoh/<id>.json5                other identities, peer-to-peer\n  \
zenoh/router.json5              router of the bench network\n  \
zenoh/<id>-client.json5         each identity as a client of the router\n\n\
Examples:\n  sbw certs --out bench1-certs --rig bench1 --san bridge=192.168.10.2 --san bridge=benchpc.lab\n  \
sbw certs --out certs --rig bench1 --days 730 --identity recorder2"
)]
pub struct Args {
    /// Directory to write into (created, mode 0700).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Rig name: topics sbw/<rig>/..., CNs <identity>.<rig>.sbw, users <rig>-<identity>.
    #[arg(long, default_value = "bench1")]
    pub rig: String,
    /// Validity of the certificates in days (from one day ago, for clock skew).
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Extra subject alternative name: `IDENTITY=NAME` for one identity (e.g.
    /// bridge=192.168.10.2), or `NAME` for every leaf. IP addresses become IP SANs.
    #[arg(long, value_name = "[IDENTITY=]NAME")]
    pub san: Vec<String>,
    /// Issue this identity too (repeatable), besides bridge, controller, recorder, operator,
    /// router.
    #[arg(long, value_name = "NAME")]
    pub identity: Vec<String>,
    /// Directory the files will be installed in, written into the rendered Zenoh configs
    /// (default /etc/sbw/certs; `--install-dir .` keeps the --out directory's absolute path).
    #[arg(long, value_name = "DIR")]
    pub install_dir: Option<PathBuf>,
    /// Overwrite existing files (a new CA: every machine needs the new files).
    #[arg(long)]
    pub force: bool,
}

/// Runs `sbw certs`.
pub fn run(a: &Args) -> Result<ExitCode> {
    let out = a.out.as_path();
    let install_dir = match &a.install_dir {
        Some(d) if d == Path::new(".") => std::path::absolute(out)
            .with_context(|| format!("absolute path of {}", out.display()))?,
        Some(d) => d.clone(),
        None => PathBuf::from(DEFAULT_INSTALL_DIR),
    };
    let mut o = CertOptions::new(&a.rig, &install_dir);
    o.days = a.days;
    o.identities.extend(a.identity.iter().cloned());
    o.sans = a.san.iter().map(|s| parse_san(s)).collect();
    o.force = a.force;
    let b = generate(out, &o)?;
    let mut e = std::io::stderr().lock();
    writeln!(
        e,
        "sbw certs: rig {:?}, valid {} days, files in {} (configs point to {})",
        o.rig,
        o.days,
        b.dir.display(),
        o.install_dir.display()
    )?;
    for i in &b.identities {
        writeln!(
            e,
            "  {:<12} CN {:<32} user {}",
            i.name, i.common_name, i.user
        )?;
    }
    writeln!(
        e,
        "Install on the bench PC: ca.pem bridge.pem bridge-key.pem usrpwd.txt zenoh/bridge.json5\n\
         Install on the control PC: ca.pem controller.pem controller-key.pem zenoh/controller.json5\n\
         Keep ca-key.pem offline. See deploy/README.md."
    )?;
    Ok(ExitCode::SUCCESS)
}
