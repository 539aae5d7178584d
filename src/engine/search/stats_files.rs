//! Writes the corpus statistics ([`super::stats`]) and their plots ([`super::plot`]): the
//! one place of the search module that writes files (JSON and PNG into the folder it is
//! given, atomically). Kept apart so that `stats` and `plot` do not import each other.

use std::path::{Path, PathBuf};

use super::stats::CorpusStats;
use super::SearchError;
use crate::engine::atomic::write_atomic;

/// File names written by [`write_corpus_stats`].
pub const STATS_JSON: &str = "corpus-stats.json";
pub const MATCH_PNG: &str = "exact-match.png";
pub const DURATION_PNG: &str = "viseme-durations.png";

/// Write `corpus-stats.json`, `exact-match.png` and `viseme-durations.png` into `dir`
/// (created if missing), each atomically. Returns the paths written.
pub fn write_corpus_stats(stats: &CorpusStats, dir: &Path) -> Result<Vec<PathBuf>, SearchError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SearchError::Write { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let json = serde_json::to_vec_pretty(stats)
        .map_err(|e| SearchError::Internal(format!("cannot serialize the statistics: {e}")))?;
    let files = [
        (dir.join(STATS_JSON), json),
        (dir.join(MATCH_PNG), super::plot::exact_match_png(stats)?),
        (
            dir.join(DURATION_PNG),
            super::plot::viseme_durations_png(stats)?,
        ),
    ];
    for (path, bytes) in &files {
        write_atomic(path, bytes).map_err(io(path))?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
}
