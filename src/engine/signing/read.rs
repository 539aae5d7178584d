//! Reading and validating an export's C2PA manifest (`retake verify`): present or not,
//! whether the signature and the hashes of the file's content hold, who issued the signing
//! certificate and whether it chains to a trusted root (retake's local CA, plus any anchors
//! the caller names), and the synthetic ranges it declares.
//!
//! Must never fail: a missing, unreadable or broken manifest is a finding, not an error.

use std::path::Path;

use c2pa::validation_results::ValidationState;
use c2pa::{settings::Settings, Context, Reader};
use serde::Serialize;

use super::manifest::RETAKE_ASSERTION;

/// What the manifest of a file says and whether it holds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct C2paReport {
    /// The file carries a C2PA manifest.
    pub present: bool,
    /// Its signature and the hashes of the file's content verify (nothing was changed
    /// after signing).
    pub valid: bool,
    /// The signing certificate chains to a trust anchor (the local CA or one given).
    pub trusted: bool,
    /// The signing certificate's issuer (its organization, as C2PA readers report it).
    pub issuer: Option<String>,
    /// The signing certificate's common name.
    pub signer: Option<String>,
    /// The synthetic time ranges the manifest declares (seconds).
    pub synthetic_ranges: Vec<[f64; 2]>,
    /// The source's SHA-256 recorded as its ingredient.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source_sha256: Option<String>,
    /// The project id the manifest says the invisible mark carries (its soft binding).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mark_project_id: Option<u32>,
    /// Whether the payload found in the pixels is the one the manifest names (`None`: one
    /// of them is missing). Set by `verify`, which has both.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mark_matches: Option<bool>,
    /// In words: "signed by …", "signed by an unknown issuer …", "tampered: …", "no manifest".
    pub finding: String,
    /// The validator's failure codes (e.g. `assertion.bmffHash.mismatch`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failures: Vec<String>,
}

/// Reads the manifest of the MP4 at `path`, trusting `anchors` (PEM certificates).
pub fn read_manifest(path: &Path, anchors: &[String]) -> C2paReport {
    let absent = |finding: String| C2paReport {
        finding,
        ..C2paReport::default()
    };
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => return absent(format!("cannot read {}: {e}", path.display())),
    };
    let mut settings = serde_json::json!({
        "verify": {"verify_trust": true, "remote_manifest_fetch": false, "ocsp_fetch": false},
    });
    if !anchors.is_empty() {
        settings["trust"] = serde_json::json!({"user_anchors": anchors.concat()});
    }
    let context = Settings::new()
        .with_json(&settings.to_string())
        .and_then(|s| Context::new().with_settings(s));
    let context = match context {
        Ok(c) => c,
        Err(e) => return absent(format!("the trust anchors could not be used: {e}")),
    };
    let reader = match Reader::from_context(context).with_stream("video/mp4", file) {
        Ok(r) => r,
        Err(c2pa::Error::JumbfNotFound) | Err(c2pa::Error::ProvenanceMissing) => {
            return absent("no manifest".into())
        }
        Err(e) => {
            return C2paReport {
                present: true,
                finding: format!("unreadable manifest: {e}"),
                ..C2paReport::default()
            }
        }
    };
    report(&reader)
}

fn report(reader: &Reader) -> C2paReport {
    let state = reader.validation_state();
    let failures: Vec<String> = reader
        .validation_results()
        .and_then(|r| r.active_manifest())
        .map(|m| m.failure().iter().map(|s| s.code().to_owned()).collect())
        .unwrap_or_default();
    let manifest = reader.active_manifest();
    let issuer = manifest.and_then(|m| m.issuer());
    let signer = manifest
        .and_then(|m| m.signature_info())
        .and_then(|s| s.common_name.clone());
    let retake = manifest.and_then(|m| {
        m.assertions()
            .iter()
            .find(|a| a.label() == RETAKE_ASSERTION)
            .and_then(|a| a.value().ok().cloned())
    });
    let synthetic_ranges = retake
        .as_ref()
        .and_then(|v| v.get("synthetic_ranges"))
        .and_then(|r| serde_json::from_value::<Vec<[f64; 2]>>(r.clone()).ok())
        .unwrap_or_default();
    let source_sha256 = retake
        .as_ref()
        .and_then(|v| v.get("source_sha256"))
        .and_then(|s| s.as_str())
        .map(str::to_owned);
    // The first soft-binding block's value: project id (8 hex digits) and segment.
    let mark_project_id = manifest.and_then(|m| {
        m.assertions()
            .iter()
            .find(|a| a.label().starts_with("c2pa.soft-binding"))
            .and_then(|a| a.value().ok())
            .and_then(|v| v.pointer("/blocks/0/value").and_then(|x| x.as_str()))
            .and_then(|hex| u32::from_str_radix(hex.get(..8)?, 16).ok())
    });
    let valid = matches!(state, ValidationState::Valid | ValidationState::Trusted)
        && !failures.iter().any(|c| !is_trust_only(c));
    let trusted = valid && state == ValidationState::Trusted;
    let who = match (&signer, &issuer) {
        (Some(s), Some(i)) => format!("{s}, issued by {i}"),
        (None, Some(i)) => format!("a certificate issued by {i}"),
        (Some(s), None) => s.clone(),
        (None, None) => "a certificate without an issuer".into(),
    };
    let finding = if trusted {
        format!("signed by {who}")
    } else if valid {
        format!("signed by an unknown issuer ({who})")
    } else {
        let what: Vec<&str> = failures
            .iter()
            .filter(|c| !is_trust_only(c))
            .map(String::as_str)
            .collect();
        format!(
            "tampered: {}",
            if what.is_empty() {
                "invalid manifest".to_owned()
            } else {
                what.join(", ")
            }
        )
    };
    C2paReport {
        present: true,
        valid,
        trusted,
        issuer,
        signer,
        synthetic_ranges,
        source_sha256,
        mark_project_id,
        mark_matches: None,
        finding,
        failures,
    }
}

/// Failure codes that only say the issuer is not trusted (the content still verifies).
fn is_trust_only(code: &str) -> bool {
    code == "signingCredential.untrusted"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_or_foreign_file_is_a_finding_not_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let r = read_manifest(&dir.path().join("none.mp4"), &[]);
        assert!(!r.present && r.finding.contains("cannot read"), "{r:?}");
        let junk = dir.path().join("junk.mp4");
        std::fs::write(&junk, vec![0x5au8; 4096]).unwrap();
        let r = read_manifest(&junk, &[]);
        assert!(!r.present || !r.valid, "{r:?}");
        let r = read_manifest(&junk, &["not a certificate".into()]);
        assert!(!r.valid, "{r:?}");
    }
}
