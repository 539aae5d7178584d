//! The source's cuts (the quietest point of every pause between words, where an edit may cut
//! the audio) kept in the project's `cache/cuts.json`: finding them scans every pause of the
//! recording (0.5 s for an hour on 2 cores), and they depend only on the source, its aligned
//! words and the planner's cut setting, so `annotate` finds them once and every plan reads
//! them. The file names what they were made from (a digest the planner computes); any
//! mismatch means compute again. Writing is atomic and best effort.

use std::path::PathBuf;

use super::Project;

#[derive(serde::Serialize, serde::Deserialize)]
struct Stored {
    source_sha256: String,
    /// What the planner says the cuts depend on (its own digest of words, rate, length and
    /// setting).
    key: String,
    /// Source samples, one per word boundary.
    cuts: Vec<u64>,
}

fn path(project: &Project) -> PathBuf {
    project.dir().join("cache").join("cuts.json")
}

/// The cached cuts made for `key` from this project's source, if any.
pub fn read(project: &Project, key: &str) -> Option<Vec<u64>> {
    let s: Stored = serde_json::from_slice(&std::fs::read(path(project)).ok()?).ok()?;
    (s.key == key && s.source_sha256 == project.meta.source.sha256).then_some(s.cuts)
}

/// Keep `cuts` made for `key`.
pub fn write(project: &Project, key: &str, cuts: &[u64]) -> std::io::Result<()> {
    let p = path(project);
    if let Some(dir) = p.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let stored = Stored {
        source_sha256: project.meta.source.sha256.clone(),
        key: key.to_owned(),
        cuts: cuts.to_vec(),
    };
    let json = serde_json::to_vec(&stored).map_err(std::io::Error::other)?;
    crate::engine::atomic::write_atomic(&p, &json)
}
