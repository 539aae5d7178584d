//! Who signs: retake's local certificate authority and signing certificate, made on first
//! use under `$XDG_DATA_HOME/retake/signing/` (`~/.local/share/retake/signing/`), or a
//! certificate and key the user already has (`--sign-cert`, `--sign-key`).
//!
//! C2PA validators reject self-signed signing certificates, so the local identity is a CA
//! (kept on disk, key readable by the user only) and an ES256 end-entity certificate it
//! issued (`digitalSignature`, EKU `emailProtection`, as the C2PA certificate profile asks).
//! Both name "retake" and a random installation id — never the user's name or host.
//!
//! Must not write anything but that folder, and must make it atomically: two exports that
//! start together end up with one identity.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, SystemTime};

use c2pa::crypto::raw_signature::SigningAlg;
use p256::pkcs8::{DecodePrivateKey, EncodePrivateKey, LineEnding};
use x509_cert::builder::{Builder as _, CertificateBuilder, Profile};
use x509_cert::der::{DecodePem, EncodePem};
use x509_cert::ext::pkix::ExtendedKeyUsage;
use x509_cert::name::Name;
use x509_cert::serial_number::SerialNumber;
use x509_cert::spki::SubjectPublicKeyInfoOwned;
use x509_cert::time::{Time, Validity};
use x509_cert::Certificate;

use super::SignError;

/// The local CA's certificate (the trust anchor `retake verify` uses).
pub const LOCAL_CA_FILE: &str = "ca.pem";
const CA_KEY_FILE: &str = "ca.key";
const SIGNER_CHAIN_FILE: &str = "signer.pem";
const SIGNER_KEY_FILE: &str = "signer.key";
const INSTALLATION_FILE: &str = "installation-id";
/// The local CA is valid this long.
const CA_YEARS: u64 = 20;
/// The local signing certificate is valid this long, and renewed by the CA when less than
/// [`RENEW_BEFORE`] is left.
const SIGNER_YEARS: u64 = 3;
const RENEW_BEFORE: Duration = Duration::from_secs(30 * 24 * 3600);
const YEAR: Duration = Duration::from_secs(365 * 24 * 3600);

/// A certificate chain (end entity first, PEM) and its private key (PEM), ready to sign.
#[derive(Clone)]
pub struct Identity {
    pub(crate) chain_pem: String,
    pub(crate) key_pem: String,
    pub(crate) alg: SigningAlg,
    /// The end-entity certificate's issuer, as validators report it.
    pub issuer: String,
    /// Where it came from (for messages).
    pub origin: PathBuf,
}

impl std::fmt::Debug for Identity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Identity")
            .field("issuer", &self.issuer)
            .field("origin", &self.origin)
            .field("alg", &self.alg)
            .finish_non_exhaustive()
    }
}

/// Which identity signs an export.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum IdentityChoice {
    /// retake's local CA and signing certificate (made on first use).
    #[default]
    Local,
    /// A certificate chain (PEM, end entity first) and its private key (PKCS#8 or SEC1
    /// PEM, ECDSA P-256 or P-384).
    Files { cert: PathBuf, key: PathBuf },
}

impl IdentityChoice {
    /// The identity, made or loaded; errors name the file and what is wrong.
    pub fn load(&self) -> Result<Identity, SignError> {
        match self {
            IdentityChoice::Local => Identity::local(&signing_dir()?),
            IdentityChoice::Files { cert, key } => Identity::from_files(cert, key),
        }
    }
}

/// `$XDG_DATA_HOME/retake/signing`, else `~/.local/share/retake/signing`.
pub fn signing_dir() -> Result<PathBuf, SignError> {
    let base = crate::engine::data_dir::user_data_dir().ok_or_else(|| SignError::Identity {
        path: PathBuf::from("$XDG_DATA_HOME"),
        detail: "neither XDG_DATA_HOME nor HOME is set: no place for retake's signing certificate"
            .into(),
    })?;
    Ok(base.join("signing"))
}

/// The local CA's certificate (PEM), when the local identity has been made.
pub fn local_trust_anchor() -> Option<String> {
    let dir = signing_dir().ok()?;
    std::fs::read_to_string(dir.join(LOCAL_CA_FILE)).ok()
}

impl Identity {
    /// The local identity in `dir`, made there on first use. A signing certificate close to
    /// expiry, or one whose key no longer matches (a renewal interrupted between writing
    /// the key and the chain), is renewed by the local CA.
    pub fn local(dir: &Path) -> Result<Identity, SignError> {
        if !dir.join(SIGNER_KEY_FILE).exists() {
            create_local(dir)?;
        }
        let load =
            || Identity::from_files(&dir.join(SIGNER_CHAIN_FILE), &dir.join(SIGNER_KEY_FILE));
        match load() {
            Ok(identity) if !expires_within(&identity.chain_pem, RENEW_BEFORE) => Ok(identity),
            Ok(_) => {
                renew_signer(dir)?;
                load()
            }
            // Only the CA can mend it; without its key the first error is the one to show.
            Err(first) if dir.join(CA_KEY_FILE).exists() => {
                renew_signer(dir).map_err(|_| first)?;
                load()
            }
            Err(e) => Err(e),
        }
    }

    /// A chain (PEM, end entity first) and its private key, checked: both parse, the key is
    /// ECDSA P-256 (ES256) or P-384 (ES384), and it belongs to the end-entity certificate.
    pub fn from_files(cert: &Path, key: &Path) -> Result<Identity, SignError> {
        let read = |p: &Path, what: &str| {
            std::fs::read_to_string(p).map_err(|e| SignError::Identity {
                path: p.to_path_buf(),
                detail: format!("cannot read the {what}: {e}"),
            })
        };
        let chain_pem = read(cert, "signing certificate")?;
        let key_pem = read(key, "signing key")?;
        let certs =
            Certificate::load_pem_chain(chain_pem.as_bytes()).map_err(|e| SignError::Identity {
                path: cert.to_path_buf(),
                detail: format!("expected a PEM certificate chain (end entity first): {e}"),
            })?;
        let leaf = certs.first().ok_or_else(|| SignError::Identity {
            path: cert.to_path_buf(),
            detail: "holds no certificate; expected a PEM certificate chain".into(),
        })?;
        let (alg, public, key_pem) =
            key_algorithm(&key_pem).ok_or_else(|| SignError::Identity {
                path: key.to_path_buf(),
                detail: "expected an ECDSA P-256 or P-384 private key (PKCS#8 or SEC1 PEM)".into(),
            })?;
        let leaf_public = leaf
            .tbs_certificate
            .subject_public_key_info
            .subject_public_key
            .raw_bytes();
        if leaf_public != public.as_slice() {
            return Err(SignError::Identity {
                path: key.to_path_buf(),
                detail: format!(
                    "this key does not belong to the first certificate of {}",
                    cert.display()
                ),
            });
        }
        // What signing will do, now: a chain or key the signer refuses fails before any
        // rendering.
        c2pa::create_signer::from_keys(chain_pem.as_bytes(), key_pem.as_bytes(), alg, None)
            .map_err(|e| SignError::Identity {
                path: cert.to_path_buf(),
                detail: format!("this certificate and its key cannot sign C2PA manifests: {e}"),
            })?;
        Ok(Identity {
            chain_pem,
            key_pem,
            alg,
            issuer: leaf.tbs_certificate.issuer.to_string(),
            origin: cert.to_path_buf(),
        })
    }
}

/// The key's signing algorithm, its public key (SEC1 uncompressed point) and the key as
/// PKCS#8 PEM (what the signer takes; a SEC1 `EC PRIVATE KEY` is converted).
fn key_algorithm(pem: &str) -> Option<(SigningAlg, Vec<u8>, String)> {
    use p256::elliptic_curve::sec1::ToEncodedPoint;
    if let Ok(k) =
        p256::SecretKey::from_pkcs8_pem(pem).or_else(|_| p256::SecretKey::from_sec1_pem(pem))
    {
        let pkcs8 = k.to_pkcs8_pem(LineEnding::LF).ok()?.to_string();
        let public = k.public_key().to_encoded_point(false).as_bytes().to_vec();
        return Some((SigningAlg::Es256, public, pkcs8));
    }
    if let Ok(k) =
        p384::SecretKey::from_pkcs8_pem(pem).or_else(|_| p384::SecretKey::from_sec1_pem(pem))
    {
        let pkcs8 = k.to_pkcs8_pem(LineEnding::LF).ok()?.to_string();
        let public = k.public_key().to_encoded_point(false).as_bytes().to_vec();
        return Some((SigningAlg::Es384, public, pkcs8));
    }
    None
}

/// Whether the first certificate of `chain_pem` stops being valid within `margin`.
fn expires_within(chain_pem: &str, margin: Duration) -> bool {
    let Ok(certs) = Certificate::load_pem_chain(chain_pem.as_bytes()) else {
        return true;
    };
    certs.first().is_none_or(|c| {
        c.tbs_certificate.validity.not_after.to_system_time() < SystemTime::now() + margin
    })
}

fn identity_error(dir: &Path, detail: impl std::fmt::Display) -> SignError {
    SignError::Identity {
        path: dir.to_path_buf(),
        detail: format!("cannot make retake's local signing certificate: {detail}"),
    }
}

/// Random bytes from the operating system.
fn random_bytes<const N: usize>() -> [u8; N] {
    use rand_core::RngCore;
    let mut b = [0u8; N];
    rand_core::OsRng.fill_bytes(&mut b);
    b
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A positive random serial number (RFC 5280: at most 20 octets).
fn serial() -> Result<SerialNumber, x509_cert::der::Error> {
    let mut b = random_bytes::<16>();
    b[0] &= 0x7f;
    b[0] |= 0x01;
    SerialNumber::new(&b)
}

/// Valid from a day ago (clocks differ) for `years`.
fn validity(years: u64) -> Result<Validity, x509_cert::der::Error> {
    let now = SystemTime::now();
    let from = now - Duration::from_secs(24 * 3600);
    Ok(Validity {
        not_before: Time::try_from(from)?,
        not_after: Time::try_from(now + YEAR * years as u32)?,
    })
}

fn ca_name(id: &str) -> Result<Name, x509_cert::der::Error> {
    Name::from_str(&format!("CN=retake local signing CA {id},O=retake"))
}

/// An end-entity certificate for `key`, issued by the CA (`ca_key`, named `issuer`).
fn issue_signer(
    id: &str,
    ca_key: &p256::ecdsa::SigningKey,
    issuer: Name,
    key: &p256::ecdsa::SigningKey,
) -> Result<Certificate, Box<dyn std::error::Error>> {
    let spki = SubjectPublicKeyInfoOwned::from_key(*key.verifying_key())?;
    let mut b = CertificateBuilder::new(
        Profile::Leaf {
            issuer,
            enable_key_agreement: false,
            enable_key_encipherment: false,
        },
        serial()?,
        validity(SIGNER_YEARS)?,
        Name::from_str(&format!("CN=retake {id},O=retake"))?,
        spki,
        ca_key,
    )?;
    b.add_extension(&ExtendedKeyUsage(vec![
        x509_cert::der::oid::db::rfc5280::ID_KP_EMAIL_PROTECTION,
    ]))?;
    Ok(b.build::<p256::ecdsa::DerSignature>()?)
}

/// Makes the CA and the signing certificate in a temporary folder and renames it to `dir`
/// (another process that got there first wins; its identity is used).
fn create_local(dir: &Path) -> Result<(), SignError> {
    let parent = dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| identity_error(parent, e))?;
    let staging = parent.join(format!(
        ".signing.tmp-{}-{}",
        std::process::id(),
        hex(&random_bytes::<4>())
    ));
    let made = write_new_identity(&staging);
    let result = made.and_then(|()| match std::fs::rename(&staging, dir) {
        Ok(()) => Ok(()),
        // Made by another export meanwhile (rename onto a non-empty folder fails).
        Err(_) if dir.join(SIGNER_KEY_FILE).exists() => Ok(()),
        Err(e) => Err(identity_error(dir, e)),
    });
    let _ = std::fs::remove_dir_all(&staging);
    result
}

fn write_new_identity(staging: &Path) -> Result<(), SignError> {
    let fail = |e: &dyn std::fmt::Display| identity_error(staging, e);
    create_private_dir(staging).map_err(|e| fail(&e))?;
    let id = hex(&random_bytes::<8>());
    let ca_key = p256::ecdsa::SigningKey::random(&mut rand_core::OsRng);
    let name = ca_name(&id).map_err(|e| fail(&e))?;
    let ca_spki =
        SubjectPublicKeyInfoOwned::from_key(*ca_key.verifying_key()).map_err(|e| fail(&e))?;
    let ca = CertificateBuilder::new(
        Profile::Root,
        serial().map_err(|e| fail(&e))?,
        validity(CA_YEARS).map_err(|e| fail(&e))?,
        name.clone(),
        ca_spki,
        &ca_key,
    )
    .and_then(|b| b.build::<p256::ecdsa::DerSignature>())
    .map_err(|e| fail(&e))?;
    let ca_pem = ca.to_pem(LineEnding::LF).map_err(|e| fail(&e))?;
    let ca_key_pem = ca_key.to_pkcs8_pem(LineEnding::LF).map_err(|e| fail(&e))?;
    write_private(&staging.join(CA_KEY_FILE), ca_key_pem.as_bytes())?;
    write_file(&staging.join(LOCAL_CA_FILE), ca_pem.as_bytes())?;
    write_file(
        &staging.join(INSTALLATION_FILE),
        format!("{id}\n").as_bytes(),
    )?;
    write_signer(staging, &id, &ca_key, name, &ca_pem)
}

/// A new signing key and certificate from the CA, written into `dir` (the key first, the
/// chain last: an interrupted renewal leaves the old pair, which no longer matches, and
/// the next use renews again).
fn write_signer(
    dir: &Path,
    id: &str,
    ca_key: &p256::ecdsa::SigningKey,
    issuer: Name,
    ca_pem: &str,
) -> Result<(), SignError> {
    let key = p256::ecdsa::SigningKey::random(&mut rand_core::OsRng);
    let cert = issue_signer(id, ca_key, issuer, &key).map_err(|e| identity_error(dir, e))?;
    let chain = format!(
        "{}{ca_pem}",
        cert.to_pem(LineEnding::LF)
            .map_err(|e| identity_error(dir, e))?
    );
    let key_pem = key
        .to_pkcs8_pem(LineEnding::LF)
        .map_err(|e| identity_error(dir, e))?;
    write_private(&dir.join(SIGNER_KEY_FILE), key_pem.as_bytes())?;
    write_file(&dir.join(SIGNER_CHAIN_FILE), chain.as_bytes())
}

/// The local CA issues a new signing certificate into `dir`.
fn renew_signer(dir: &Path) -> Result<(), SignError> {
    let read = |f: &str| {
        std::fs::read_to_string(dir.join(f)).map_err(|e| SignError::Identity {
            path: dir.join(f),
            detail: format!("cannot renew the signing certificate: {e}"),
        })
    };
    let ca_pem = read(LOCAL_CA_FILE)?;
    let ca_key = p256::ecdsa::SigningKey::from_pkcs8_pem(&read(CA_KEY_FILE)?).map_err(|e| {
        SignError::Identity {
            path: dir.join(CA_KEY_FILE),
            detail: format!("expected the local CA's PKCS#8 P-256 key: {e}"),
        }
    })?;
    let ca = Certificate::from_pem(ca_pem.as_bytes()).map_err(|e| SignError::Identity {
        path: dir.join(LOCAL_CA_FILE),
        detail: format!("expected the local CA's PEM certificate: {e}"),
    })?;
    let id = read(INSTALLATION_FILE)?.trim().to_owned();
    write_signer(
        dir,
        &id,
        &ca_key,
        ca.tbs_certificate.subject.clone(),
        &ca_pem,
    )
}

fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    let mut b = std::fs::DirBuilder::new();
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut b, 0o700);
    b.create(dir)
}

/// A file only the user can read (a private key).
fn write_private(path: &Path, bytes: &[u8]) -> Result<(), SignError> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create(true).truncate(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut o, 0o600);
    let write = |o: &std::fs::OpenOptions| -> std::io::Result<()> {
        let tmp = path.with_extension("tmp");
        let mut f = o.open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write(&o).map_err(|e| identity_error(path, e))
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), SignError> {
    crate::engine::atomic::write_atomic(path, bytes).map_err(|e| identity_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_local_identity_is_made_once_and_names_no_one() {
        let dir = tempfile::tempdir().unwrap();
        let signing = dir.path().join("retake/signing");
        let a = Identity::local(&signing).unwrap();
        let b = Identity::local(&signing).unwrap();
        assert_eq!(a.chain_pem, b.chain_pem, "made once, then loaded");
        assert_eq!(a.alg, SigningAlg::Es256);
        assert!(a.issuer.contains("retake local signing CA"), "{}", a.issuer);
        let user = std::env::var("USER").unwrap_or_default();
        let host = std::fs::read_to_string("/etc/hostname").unwrap_or_default();
        for name in [user.trim(), host.trim()] {
            if name.len() > 2 && name != "retake" {
                assert!(!a.chain_pem.contains(name));
            }
        }
        let certs = Certificate::load_pem_chain(a.chain_pem.as_bytes()).unwrap();
        assert_eq!(certs.len(), 2, "end entity and the CA");
        assert_ne!(
            certs[0].tbs_certificate.subject, certs[0].tbs_certificate.issuer,
            "the signing certificate is not self-signed"
        );
        #[cfg(unix)]
        for key in [CA_KEY_FILE, SIGNER_KEY_FILE] {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(signing.join(key))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "{key} is readable by the user only");
        }
    }

    #[test]
    fn a_key_of_another_certificate_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a");
        let b = dir.path().join("b");
        Identity::local(&a).unwrap();
        Identity::local(&b).unwrap();
        let err = Identity::from_files(&a.join(SIGNER_CHAIN_FILE), &b.join(SIGNER_KEY_FILE))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("does not belong") && err.contains("signer.key"),
            "{err}"
        );
        let not_pem = dir.path().join("cert.pem");
        std::fs::write(&not_pem, "hello").unwrap();
        let err = Identity::from_files(&not_pem, &a.join(SIGNER_KEY_FILE))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cert.pem") && err.contains("PEM"), "{err}");
        let err = Identity::from_files(&a.join(SIGNER_CHAIN_FILE), &not_pem)
            .unwrap_err()
            .to_string();
        assert!(err.contains("P-256"), "{err}");
    }

    #[test]
    fn an_interrupted_renewal_is_mended_by_the_ca() {
        let dir = tempfile::tempdir().unwrap();
        let first = Identity::local(dir.path()).unwrap();
        // A new key written, the chain not yet: key and certificate differ.
        let other = tempfile::tempdir().unwrap();
        Identity::local(other.path()).unwrap();
        std::fs::copy(
            other.path().join(SIGNER_KEY_FILE),
            dir.path().join(SIGNER_KEY_FILE),
        )
        .unwrap();
        let mended = Identity::local(dir.path()).unwrap();
        assert_eq!(mended.issuer, first.issuer, "renewed by the same CA");
        assert_ne!(mended.key_pem, first.key_pem);
    }

    #[test]
    fn an_expiring_signing_certificate_is_renewed() {
        let dir = tempfile::tempdir().unwrap();
        let first = Identity::local(dir.path()).unwrap();
        assert!(!expires_within(&first.chain_pem, RENEW_BEFORE));
        assert!(expires_within(&first.chain_pem, YEAR * 10));
        renew_signer(dir.path()).unwrap();
        let second = Identity::local(dir.path()).unwrap();
        assert_ne!(first.key_pem, second.key_pem);
        assert_eq!(first.issuer, second.issuer, "the same CA issued it");
    }
}
