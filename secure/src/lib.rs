//! `sbw certs`: the key material and the Zenoh configurations of a secured bench.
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

mod files;
mod issue;
mod options;
mod router;
pub mod templates;

pub use issue::{Bundle, IssuedIdentity, generate};
pub use options::{
    CertOptions, DEFAULT_IDENTITIES, DEFAULT_INSTALL_DIR, common_name, parse_san, user_name,
};
pub use router::run_router;
pub use templates::{check_zenoh_config, render};
