//! The credentials of a deployment: one certificate authority, and for each host a certificate
//! it signed. Every link between hosts is TLS 1.3 with mutual authentication (Zenoh's
//! `quic/` transport), so only a holder of a certificate of the deployment's authority can open a
//! session with a host, and everything on the wire is encrypted.
//!
//! Who a peer is comes from its certificate's common name, which Zenoh's access control
//! matches ([`super::session`]): the orchestrator's certificate says [`ORCHESTRATOR_CN`] and
//! may hand a host a job; a host's says [`HOST_CN`] and may only carry a run's topics.
//!
//! The folder of one machine ([`Credentials::load`]) holds `ca.crt` (the authority's
//! certificate), `cert.pem` (its own certificate) and `key.pem` (its private key, owner-only).

use std::fs::{DirBuilder, OpenOptions};
use std::io::Write;
use std::net::IpAddr;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, SanType,
};

/// The common name of the orchestrator's certificate: the one peer that may hand out jobs.
pub const ORCHESTRATOR_CN: &str = "quadswarm-orchestrator";
/// The common name of every host's certificate.
pub const HOST_CN: &str = "quadswarm-host";
/// How long the certificates `quadswarm keys` writes are valid.
pub const VALID_DAYS: i64 = 3 * 365;

/// The files of one machine's credentials.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The deployment authority's certificate: a peer is trusted if its certificate chains to
    /// it.
    pub ca: PathBuf,
    /// This machine's certificate.
    pub cert: PathBuf,
    /// This machine's private key.
    pub key: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum CredentialError {
    #[error("{}: {reason}", path.display())]
    File { path: PathBuf, reason: String },
    #[error("cannot make the certificate of {who}: {reason}")]
    Generate { who: String, reason: String },
}

fn file_error(path: &Path, reason: impl Into<String>) -> CredentialError {
    CredentialError::File {
        path: path.to_owned(),
        reason: reason.into(),
    }
}

/// The names of the files in one machine's folder.
pub const CA_FILE: &str = "ca.crt";
pub const CERT_FILE: &str = "cert.pem";
pub const KEY_FILE: &str = "key.pem";

impl Credentials {
    /// The credentials in `dir` (as [`issue`] writes them). Refuses a private key that others
    /// than its owner can read, as ssh does: it is the machine's identity.
    pub fn load(dir: &Path) -> Result<Self, CredentialError> {
        let c = Self {
            ca: dir.join(CA_FILE),
            cert: dir.join(CERT_FILE),
            key: dir.join(KEY_FILE),
        };
        for f in [&c.ca, &c.cert, &c.key] {
            let meta = std::fs::metadata(f).map_err(|e| {
                file_error(
                    f,
                    format!("{e} (a folder written by `quadswarm keys` has ca.crt, cert.pem and key.pem)"),
                )
            })?;
            if !meta.is_file() {
                return Err(file_error(f, "not a file"));
            }
        }
        let mode = std::fs::metadata(&c.key)
            .map_err(|e| file_error(&c.key, e.to_string()))?
            .mode();
        if mode & 0o077 != 0 {
            return Err(file_error(
                &c.key,
                format!(
                    "the private key is readable by others (mode {:o}): chmod 600 it",
                    mode & 0o777
                ),
            ));
        }
        Ok(c)
    }
}

/// Who a certificate is for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// The host's name in the deployment (the folder's name).
    pub name: String,
    /// Whether it is the orchestrator's own host.
    pub orchestrator: bool,
    /// The address the others reach it at (the endpoint's, an IP address or a DNS name),
    /// which they check its certificate against. None for the orchestrator: it only connects.
    pub address: Option<String>,
}

impl Identity {
    fn common_name(&self) -> &'static str {
        if self.orchestrator {
            ORCHESTRATOR_CN
        } else {
            HOST_CN
        }
    }
}

/// The address of a Zenoh endpoint `<protocol>/<address>:<port>` (`[..]` around IPv6 removed).
pub fn endpoint_address(endpoint: &str) -> Option<&str> {
    let (_, rest) = endpoint.split_once('/')?;
    let (address, _port) = rest.rsplit_once(':')?;
    let address = address.trim_start_matches('[').trim_end_matches(']');
    (!address.is_empty()).then_some(address)
}

/// Writes a new certificate authority into `out` (`ca.crt`, and `ca.key`, which never leaves
/// this machine), and for each of `who` a folder `out/<name>/` with `ca.crt`, `cert.pem`
/// and `key.pem`. `out` must not exist yet or be empty: credentials are never overwritten.
/// Folders are 0700 and keys 0600. Returns the folders written, in `who`'s order.
pub fn issue(out: &Path, who: &[Identity]) -> Result<Vec<PathBuf>, CredentialError> {
    if let Ok(mut entries) = std::fs::read_dir(out)
        && entries.next().is_some()
    {
        return Err(file_error(
            out,
            "exists and is not empty: choose another folder (credentials are never overwritten)",
        ));
    }
    let now = time::OffsetDateTime::now_utc();
    let validity = |p: &mut CertificateParams| {
        p.not_before = now - time::Duration::hours(1);
        p.not_after = now + time::Duration::days(VALID_DAYS);
    };
    let generate = |who: &str, e: rcgen::Error| CredentialError::Generate {
        who: who.to_owned(),
        reason: e.to_string(),
    };

    let ca_key = KeyPair::generate().map_err(|e| generate("the authority", e))?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name = DistinguishedName::new();
    ca.distinguished_name
        .push(DnType::CommonName, "quadswarm deployment authority");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    validity(&mut ca);
    let ca_cert = ca
        .self_signed(&ca_key)
        .map_err(|e| generate("the authority", e))?;
    let issuer = Issuer::new(ca, ca_key);

    make_dir(out)?;
    write_file(&out.join(CA_FILE), ca_cert.pem().as_bytes(), 0o644)?;
    write_file(
        &out.join("ca.key"),
        issuer.key().serialize_pem().as_bytes(),
        0o600,
    )?;

    let mut folders = Vec::with_capacity(who.len());
    for id in who {
        let key = KeyPair::generate().map_err(|e| generate(&id.name, e))?;
        let mut p = CertificateParams::default();
        p.distinguished_name = DistinguishedName::new();
        p.distinguished_name
            .push(DnType::CommonName, id.common_name());
        p.distinguished_name
            .push(DnType::OrganizationalUnitName, id.name.clone());
        // The names a peer connecting to this host checks the certificate against.
        let mut names = vec![SanType::DnsName(
            id.name
                .clone()
                .try_into()
                .map_err(|e| generate(&id.name, e))?,
        )];
        if let Some(address) = &id.address {
            names.push(match address.parse::<IpAddr>() {
                Ok(ip) => SanType::IpAddress(ip),
                Err(_) => SanType::DnsName(
                    address
                        .clone()
                        .try_into()
                        .map_err(|e| generate(&id.name, e))?,
                ),
            });
        }
        p.subject_alt_names = names;
        p.is_ca = IsCa::ExplicitNoCa;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // Every host both accepts sessions and opens them (to the hosts it learns of).
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        validity(&mut p);
        let cert = p
            .signed_by(&key, &issuer)
            .map_err(|e| generate(&id.name, e))?;
        let dir = out.join(&id.name);
        make_dir(&dir)?;
        write_file(&dir.join(CA_FILE), ca_cert.pem().as_bytes(), 0o644)?;
        write_file(&dir.join(CERT_FILE), cert.pem().as_bytes(), 0o644)?;
        write_file(&dir.join(KEY_FILE), key.serialize_pem().as_bytes(), 0o600)?;
        folders.push(dir);
    }
    Ok(folders)
}

fn make_dir(dir: &Path) -> Result<(), CredentialError> {
    DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| file_error(dir, format!("cannot create: {e}")))
}

fn write_file(path: &Path, bytes: &[u8], mode: u32) -> Result<(), CredentialError> {
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(|e| file_error(path, format!("cannot create: {e}")))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .map_err(|e| file_error(path, format!("cannot write: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_address_of_an_endpoint() {
        assert_eq!(endpoint_address("tls/10.0.0.2:7447"), Some("10.0.0.2"));
        assert_eq!(endpoint_address("tls/[::1]:7447"), Some("::1"));
        assert_eq!(endpoint_address("tls/air1.lan:7447"), Some("air1.lan"));
        assert_eq!(endpoint_address("tls/:7447"), None);
        assert_eq!(endpoint_address("nonsense"), None);
    }

    #[test]
    fn issued_folders_load_and_are_owner_only() {
        let out = std::env::temp_dir().join(format!("qs-keys-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let who = [
            Identity {
                name: "ground".into(),
                orchestrator: true,
                address: None,
            },
            Identity {
                name: "air1".into(),
                orchestrator: false,
                address: Some("10.0.0.2".into()),
            },
        ];
        let dirs = issue(&out, &who).unwrap();
        for d in &dirs {
            let c = Credentials::load(d).unwrap();
            assert_eq!(std::fs::metadata(&c.key).unwrap().mode() & 0o777, 0o600);
            assert_eq!(std::fs::metadata(d).unwrap().mode() & 0o777, 0o700);
        }
        // Never over the top of existing credentials.
        assert!(matches!(
            issue(&out, &who),
            Err(CredentialError::File { .. })
        ));
        // A key others can read is refused, naming it.
        let key = dirs[1].join(KEY_FILE);
        std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o644))
            .unwrap();
        let e = Credentials::load(&dirs[1]).unwrap_err().to_string();
        assert!(e.contains("key.pem") && e.contains("chmod 600"), "{e}");
        std::fs::remove_dir_all(&out).unwrap();
    }
}
