//! C2PA provenance: every file retake writes with synthesized frames carries a signed C2PA
//! manifest ([`manifest`]: what was synthesized, from which source, with which mark),
//! signed by retake's local CA-issued certificate or one the user gives ([`identity`]), and
//! `retake verify` reads and validates it ([`read`]).
//!
//! A [`Sealer`] is handed to the file's writer and signs the finished file before it is
//! moved into place (`engine::atomic::Seal`): the destination never holds an unsigned
//! file with synthesized frames. Signing needs no network (no timestamp authority).
//!
//! Must not decide what is synthesized (the export does), and must not know about the CLI
//! or the GUI.

mod identity;
mod manifest;
mod read;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use identity::{local_trust_anchor, signing_dir, Identity, IdentityChoice, LOCAL_CA_FILE};
pub use manifest::{sha256_hex, ManifestFacts, MARK_ALGORITHM, SYNTHETIC_SOURCE_TYPE};
pub use read::{read_manifest, C2paReport};

/// Errors of signing.
#[derive(Debug, thiserror::Error)]
pub enum SignError {
    #[error("{}: {detail}", path.display())]
    Identity { path: PathBuf, detail: String },
    #[error("{}: cannot sign the C2PA manifest: {detail}", path.display())]
    Sign { path: PathBuf, detail: String },
}

/// Signs one output file with its manifest (see the module doc).
#[derive(Debug, Clone)]
pub struct Sealer {
    identity: Arc<Identity>,
    facts: ManifestFacts,
    /// The file's final name (for messages).
    dest: PathBuf,
}

impl Sealer {
    pub fn new(identity: Arc<Identity>, facts: ManifestFacts, dest: &Path) -> Self {
        Self {
            identity,
            facts,
            dest: dest.to_path_buf(),
        }
    }

    pub fn facts(&self) -> &ManifestFacts {
        &self.facts
    }

    /// The writer's last step: signs the finished content into the sealed file.
    pub fn into_seal(self) -> crate::engine::atomic::Seal {
        // The writer names the file in its error; the message says what went wrong.
        Box::new(move |content: &Path, sealed: &Path| {
            self.sign(content, sealed).map_err(|e| match e {
                SignError::Sign { detail, .. } => {
                    std::io::Error::other(format!("cannot sign the C2PA manifest: {detail}"))
                }
                other => std::io::Error::other(other.to_string()),
            })
        })
    }

    /// Reads the MP4 at `content` and writes it with its signed manifest to `sealed`.
    pub fn sign(&self, content: &Path, sealed: &Path) -> Result<(), SignError> {
        let fail = |detail: String| SignError::Sign {
            path: self.dest.clone(),
            detail,
        };
        let signer = c2pa::create_signer::from_keys(
            self.identity.chain_pem.as_bytes(),
            self.identity.key_pem.as_bytes(),
            self.identity.alg,
            None,
        )
        .map_err(|e| {
            fail(format!(
                "the signing certificate {} and its key were refused: {e}",
                self.identity.origin.display()
            ))
        })?;
        let mut builder = c2pa::Builder::from_context(c2pa::Context::new())
            .with_definition(self.facts.definition().to_string())
            .map_err(|e| fail(format!("manifest: {e}")))?;
        let mut source = std::fs::File::open(content).map_err(|e| fail(e.to_string()))?;
        let mut dest = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(sealed)
            .map_err(|e| fail(e.to_string()))?;
        builder
            .sign(signer.as_ref(), "video/mp4", &mut source, &mut dest)
            .map_err(|e| fail(e.to_string()))?;
        dest.sync_all().map_err(|e| fail(e.to_string()))?;
        Ok(())
    }
}
