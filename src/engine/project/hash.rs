//! Content identity of a source video: SHA-256 of its bytes plus its size, so a project can
//! tell that the footage it was built from is still the footage on disk. Hashing an hour of
//! video takes seconds, so the hash is cached in the project ([`cached_sha256`]) and
//! computed again only when the file's size or modification time changed.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Where the source video is and what its bytes were when the project was made.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceRef {
    /// Absolute path of the source video.
    pub path: PathBuf,
    pub sha256: String,
    pub size_bytes: u64,
}

/// SHA-256 of a file as lowercase hex, read in 1 MiB blocks (memory stays flat).
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// A source file's hash as last computed, with what identified the file then.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct HashCache {
    path: PathBuf,
    size_bytes: u64,
    /// Modification time, seconds and nanoseconds since the Unix epoch.
    modified: (u64, u32),
    sha256: String,
}

fn identity(path: &Path) -> std::io::Result<FileIdentity> {
    let meta = std::fs::metadata(path)?;
    let modified = meta
        .modified()?
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| (d.as_secs(), d.subsec_nanos()))
        .unwrap_or((0, 0));
    Ok((meta.len(), modified))
}

/// [`sha256_file`] of `path`, from `cache_file` when it was computed for this path at the
/// file's current size and modification time; otherwise computed and written there
/// (best effort: a read-only project just hashes every time). A file rewritten in place with
/// its size and modification time kept is not noticed; a full hash is what `sha256_file`
/// gives.
pub fn cached_sha256(path: &Path, cache_file: &Path) -> std::io::Result<String> {
    let (size_bytes, modified) = identity(path)?;
    let cached = std::fs::read(cache_file)
        .ok()
        .and_then(|b| serde_json::from_slice::<HashCache>(&b).ok());
    if let Some(c) = cached {
        if c.path == path && c.size_bytes == size_bytes && c.modified == modified {
            return Ok(c.sha256);
        }
    }
    let sha256 = sha256_file(path)?;
    remember(path, (size_bytes, modified), &sha256, cache_file)?;
    Ok(sha256)
}

/// [`sha256_file`] of `path`, with what identifies the file (taken before hashing), for
/// [`remember`].
pub fn sha256_with_identity(path: &Path) -> std::io::Result<(String, FileIdentity)> {
    let id = identity(path)?;
    Ok((sha256_file(path)?, id))
}

/// Files modified less than this many seconds ago have their hash computed every time.
const RACY_S: u64 = 2;

/// Size and modification time of a file.
pub type FileIdentity = (u64, (u64, u32));

/// Cache `sha256` of `path` in `cache_file`, if the file still has identity `id` (it did not
/// change while it was hashed). Best effort: a failed write only costs a hash next time.
pub fn remember(
    path: &Path,
    id: FileIdentity,
    sha256: &str,
    cache_file: &Path,
) -> std::io::Result<()> {
    if identity(path)? != id {
        return Ok(());
    }
    // A file modified moments ago could be modified again within the file system's timestamp
    // granularity without its identity changing ("racy git"): such a hash is not cached.
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    if now.saturating_sub(id.1 .0) < RACY_S {
        return Ok(());
    }
    let entry = HashCache {
        path: path.to_path_buf(),
        size_bytes: id.0,
        modified: id.1,
        sha256: sha256.to_string(),
    };
    if let (Ok(bytes), Some(parent)) = (serde_json::to_vec_pretty(&entry), cache_file.parent()) {
        let _ = std::fs::create_dir_all(parent)
            .and_then(|()| crate::engine::atomic::write_atomic(cache_file, &bytes));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_cached_hash_is_used_until_the_file_changes() {
        let dir = tempfile::tempdir().unwrap();
        let (p, cache) = (dir.path().join("video"), dir.path().join("cache/hash.json"));
        let set_modified = |secs: u64| {
            let f = std::fs::File::options().write(true).open(&p).unwrap();
            f.set_modified(std::time::UNIX_EPOCH + std::time::Duration::from_secs(secs))
                .unwrap();
        };
        // Just written: not cached (it could change again within one timestamp tick).
        std::fs::write(&p, b"abc").unwrap();
        let abc = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        assert_eq!(cached_sha256(&p, &cache).unwrap(), abc);
        assert!(!cache.exists(), "a file modified just now is not cached");
        set_modified(1_000_000_000);
        assert_eq!(cached_sha256(&p, &cache).unwrap(), abc);
        assert!(cache.is_file(), "the hash was cached");
        // A cache entry for this identity is believed without reading the file: a planted
        // value comes back, so the second open did not hash.
        let mut entry: HashCache = serde_json::from_slice(&std::fs::read(&cache).unwrap()).unwrap();
        entry.sha256 = "planted".into();
        std::fs::write(&cache, serde_json::to_vec(&entry).unwrap()).unwrap();
        assert_eq!(cached_sha256(&p, &cache).unwrap(), "planted");
        // New contents of the same size, a new modification time: hashed again.
        std::fs::write(&p, b"abd").unwrap();
        set_modified(1_000_000);
        assert_eq!(cached_sha256(&p, &cache).unwrap(), sha256_file(&p).unwrap());
        assert_ne!(sha256_file(&p).unwrap(), abc);
        // A damaged cache file is ignored.
        std::fs::write(&cache, b"{ not json").unwrap();
        assert_eq!(cached_sha256(&p, &cache).unwrap(), sha256_file(&p).unwrap());
    }

    #[test]
    fn sha256_matches_known_vector() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("abc");
        std::fs::write(&p, b"abc").unwrap();
        assert_eq!(
            sha256_file(&p).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
