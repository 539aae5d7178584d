//! What the C2PA manifest of an export says: the actions (`c2pa.opened` of the source,
//! `c2pa.edited` with the synthetic-media digital source type and the re-rendered time
//! ranges as temporal regions, `c2pa.watermarked`), the source as a `parentOf` ingredient
//! with its SHA-256, a soft-binding assertion naming the invisible mark and its payload,
//! and retake's own record (`org.retake.synthetic`: ranges, renderer, voice, the consent
//! statement's SHA-256).
//!
//! The consent statement goes in as its hash: a manifest is public and travels with the
//! file, the statement names a person; the hash lets the creator's provenance record (which
//! keeps the text) prove what was agreed without publishing it.
//!
//! Pure: builds JSON, no I/O.

use serde_json::{json, Value};
use sha2::{Digest, Sha256};

/// The IPTC digital source type of frames edited with a trained model.
pub const SYNTHETIC_SOURCE_TYPE: &str =
    "http://cv.iptc.org/newscodes/digitalsourcetype/compositeWithTrainedAlgorithmicMedia";
/// retake's own assertion.
pub const RETAKE_ASSERTION: &str = "org.retake.synthetic";
/// The soft-binding algorithm name of retake's invisible mark.
pub const MARK_ALGORITHM: &str = "org.retake.invisible-mark";

/// The facts an export's manifest records.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestFacts {
    /// The output's file name.
    pub title: String,
    pub source_file: String,
    pub source_sha256: String,
    /// Output time ranges that are synthesized, seconds.
    pub synthetic_ranges: Vec<[f64; 2]>,
    /// The consent statement (recorded as its SHA-256).
    pub consent: String,
    pub renderer: String,
    pub voice: String,
    /// The invisible mark's payload: the project id (and one segment index per range).
    pub project_id: u32,
    /// What was done: "edited" (a transcript edit) or "reenacted".
    pub kind: &'static str,
}

/// SHA-256 of `text`, lowercase hex.
pub fn sha256_hex(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn npt(s: f64) -> String {
    format!("{s:.3}")
}

impl ManifestFacts {
    /// The manifest definition (the c2pa crate's JSON) for these facts.
    pub fn definition(&self) -> Value {
        let regions: Vec<Value> = self
            .synthetic_ranges
            .iter()
            .enumerate()
            .map(|(i, r)| {
                json!({
                    "region": [{"type": "temporal", "time": {"type": "npt", "start": npt(r[0]), "end": npt(r[1])}}],
                    "description": format!("synthesized segment {}: frames re-rendered by retake ({})", i + 1, self.renderer),
                })
            })
            .collect();
        let agent = json!({"name": "retake", "version": env!("CARGO_PKG_VERSION")});
        // Timespans in whole milliseconds, the payload as hex (what the mark carries).
        let ms = |s: f64| (s.max(0.0) * 1000.0).round() as u64;
        let blocks: Vec<Value> = self
            .synthetic_ranges
            .iter()
            .enumerate()
            .map(|(i, r)| {
                json!({
                    "scope": {"timespan": {"start": ms(r[0]), "end": ms(r[1])}},
                    "value": format!("{:08x}{:04x}", self.project_id, i),
                })
            })
            .collect();
        json!({
            "title": self.title,
            "format": "video/mp4",
            "claim_generator_info": [agent],
            "ingredients": [{
                "title": self.source_file,
                "format": "video/mp4",
                "relationship": "parentOf",
                "label": "source",
                "instance_id": format!("retake:source:sha256:{}", self.source_sha256),
                "description": format!("source video, SHA-256 {}", self.source_sha256),
            }],
            "assertions": [
                {
                    "label": "c2pa.actions",
                    "data": {"actions": [
                        {"action": "c2pa.opened", "softwareAgent": agent, "parameters": {"ingredientIds": ["source"]}},
                        {
                            "action": "c2pa.edited",
                            "softwareAgent": agent,
                            "digitalSourceType": SYNTHETIC_SOURCE_TYPE,
                            "description": match self.kind {
                                "reenacted" => "face re-rendered (self-reenactment) by retake",
                                _ => "talking-head video edited through its transcript; the listed ranges are synthesized",
                            },
                            "changes": regions,
                        },
                        {
                            "action": "c2pa.watermarked",
                            "softwareAgent": agent,
                            "description": "a visible 'AI-edited' label and an invisible mark in every synthesized frame",
                        },
                    ]},
                },
                {
                    "label": "c2pa.soft-binding",
                    "data": {
                        "alg": MARK_ALGORITHM,
                        "name": "retake's invisible mark in every synthesized frame",
                        "alg_params": "value: project id (u32) and segment index (u16), hex",
                        "blocks": blocks,
                        "pad": [0],
                    },
                },
                {
                    "label": RETAKE_ASSERTION,
                    "data": {
                        "kind": self.kind,
                        "synthetic_ranges": self.synthetic_ranges,
                        "renderer": self.renderer,
                        "voice": self.voice,
                        "consent_sha256": sha256_hex(self.consent.trim()),
                        "source_sha256": self.source_sha256,
                        "project_id": format!("{:08x}", self.project_id),
                    },
                },
            ],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> ManifestFacts {
        ManifestFacts {
            title: "out.mp4".into(),
            source_file: "clip.mp4".into(),
            source_sha256: "ab".repeat(32),
            synthetic_ranges: vec![[1.0, 2.5], [4.0, 4.04]],
            consent: "  Jane agreed on 2026-12-01. ".into(),
            renderer: "transfer".into(),
            voice: "own".into(),
            project_id: 0x1234_abcd,
            kind: "edited",
        }
    }

    #[test]
    fn the_manifest_says_what_was_synthesized_and_hides_the_consent_text() {
        let d = facts().definition();
        let text = d.to_string();
        assert!(
            !text.contains("Jane"),
            "the statement itself is not published"
        );
        assert!(text.contains(&sha256_hex("Jane agreed on 2026-12-01.")));
        let actions = d.pointer("/assertions/0/data/actions").unwrap();
        assert_eq!(actions[1]["action"], "c2pa.edited");
        assert_eq!(actions[1]["digitalSourceType"], SYNTHETIC_SOURCE_TYPE);
        let changes = actions[1]["changes"].as_array().unwrap();
        assert_eq!(changes.len(), 2);
        assert_eq!(changes[0]["region"][0]["time"]["start"], "1.000");
        assert_eq!(changes[1]["region"][0]["time"]["end"], "4.040");
        assert_eq!(
            d.pointer("/assertions/2/data/synthetic_ranges/0/1")
                .unwrap(),
            2.5
        );
        let blocks = d
            .pointer("/assertions/1/data/blocks")
            .unwrap()
            .as_array()
            .unwrap();
        assert_eq!(blocks.len(), 2);
        assert_eq!(blocks[1]["scope"]["timespan"]["start"], 4000);
        assert_eq!(blocks[1]["value"], "1234abcd0001");
        assert!(d
            .pointer("/ingredients/0/instance_id")
            .unwrap()
            .as_str()
            .unwrap()
            .ends_with(&"ab".repeat(32)));
    }
}
