//! Atomic file output: write to a temporary file in the destination folder, fsync, then
//! rename over the destination, so a crash or error never leaves a half-written file.
//!
//! Must not write anywhere but the destination's own folder (rename is only atomic within
//! one file system).

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A last step before a [`PendingFile`] is committed: reads the finished content (first
/// path) and writes what goes to the destination instead (second path, a fresh temporary
/// file beside it) — e.g. the MP4 with its signed C2PA manifest. An error aborts the write.
pub type Seal = Box<dyn FnOnce(&Path, &Path) -> io::Result<()> + Send>;

/// A file being written that only appears at its destination on [`PendingFile::commit`].
/// Dropping it without committing removes the temporary file.
pub struct PendingFile {
    temp: PathBuf,
    dest: PathBuf,
    committed: bool,
    seal: Option<Seal>,
}

impl std::fmt::Debug for PendingFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PendingFile")
            .field("temp", &self.temp)
            .field("dest", &self.dest)
            .field("committed", &self.committed)
            .field("sealed", &self.seal.is_some())
            .finish()
    }
}

impl PendingFile {
    /// Reserve a temporary path next to `dest` (a hidden `.NAME.tmp-PID-N` file) and check
    /// that the folder is writable by creating it empty.
    /// Temporary files of earlier writes of `dest` whose process is gone (killed before
    /// it could clean up) are removed first.
    pub fn new(dest: &Path) -> io::Result<Self> {
        remove_orphaned_temps(dest);
        let temp = temp_path_for(dest)?;
        File::create(&temp)?;
        Ok(Self {
            temp,
            dest: dest.to_path_buf(),
            committed: false,
            seal: None,
        })
    }

    /// Run `seal` on the content when it is committed, before the rename; what it writes
    /// is what the destination gets.
    pub fn seal_with(&mut self, seal: Seal) {
        self.seal = Some(seal);
    }

    /// Where to write the content before committing.
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Seal the content (when a seal was set), fsync the temporary file, rename it over the
    /// destination and fsync the folder.
    pub fn commit(mut self) -> io::Result<()> {
        if let Some(seal) = self.seal.take() {
            let sealed = temp_path_for(&self.dest)?;
            let result = seal(&self.temp, &sealed).and_then(|()| fs::rename(&sealed, &self.temp));
            if let Err(e) = result {
                let _ = fs::remove_file(&sealed);
                return Err(e);
            }
        }
        File::options()
            .read(true)
            .write(true)
            .open(&self.temp)?
            .sync_all()?;
        fs::rename(&self.temp, &self.dest)?;
        self.committed = true;
        sync_parent(&self.dest);
        Ok(())
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(&self.temp);
        }
    }
}

/// Write `bytes` to `dest` atomically.
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(dest, bytes, |_| Ok(()))
}

/// Like [`write_atomic`], with a hook that runs after the data is written and synced but
/// before the rename; an error from the hook aborts the write (used to test interruptions).
pub fn write_atomic_with(
    dest: &Path,
    bytes: &[u8],
    before_rename: impl FnOnce(&Path) -> io::Result<()>,
) -> io::Result<()> {
    let pending = PendingFile::new(dest)?;
    {
        let mut f = File::create(pending.temp_path())?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    before_rename(pending.temp_path())?;
    pending.commit()
}

fn temp_path_for(dest: &Path) -> io::Result<PathBuf> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = dest.file_name().ok_or_else(|| {
        io::Error::new(io::ErrorKind::InvalidInput, "destination has no file name")
    })?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp_name = format!(".{}.tmp-{}-{n}", name.to_string_lossy(), std::process::id());
    Ok(dest.with_file_name(temp_name))
}

/// Removes `.NAME.tmp-PID-N` files beside `dest` whose process `PID` no longer runs
/// (Linux: no `/proc/PID`; elsewhere nothing is removed). Best effort.
fn remove_orphaned_temps(dest: &Path) {
    let Some(name) = dest.file_name() else {
        return;
    };
    // Each folder is scanned once per process (a training set writes thousands of files
    // into one folder): the scan keeps the orphans of every name, and each destination
    // removes its own when it is first written (a second file of the folder too).
    static ORPHANS: std::sync::Mutex<Vec<(PathBuf, Vec<PathBuf>)>> =
        std::sync::Mutex::new(Vec::new());
    let Ok(mut known) = ORPHANS.lock() else {
        return;
    };
    let folder = folder_of(dest).to_path_buf();
    let k = match known.iter().position(|(f, _)| *f == folder) {
        Some(k) => k,
        None => {
            // `.NAME.tmp-PID-N`, as `temp_path_for` makes them.
            let pid_of = |file: &str| {
                let (_, tail) = file.strip_prefix('.')?.rsplit_once(".tmp-")?;
                let (pid, n) = tail.split_once('-')?;
                n.parse::<u64>().ok()?;
                pid.parse::<u32>().ok()
            };
            known.push((folder, left_behind_beside(dest, pid_of)));
            known.len() - 1
        }
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    known[k].1.retain(|orphan| {
        let mine = orphan
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(&prefix));
        if mine {
            let _ = fs::remove_file(orphan);
        }
        !mine
    });
}

/// The folder `path` is in (`.` for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The entries beside `dest` whose name `pid_of` reads a writer's process id from and
/// that process left behind ([`left_by_a_dead_process`]).
pub(crate) fn left_behind_beside(
    dest: &Path,
    pid_of: impl Fn(&str) -> Option<u32>,
) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(folder_of(dest)) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_str()
                .and_then(&pid_of)
                .is_some_and(|pid| left_by_a_dead_process(&e.path(), pid))
        })
        .map(|e| e.path())
        .collect()
}

/// Whether `path`, named for process `pid`, was left behind by a process that no longer
/// runs (Linux: no `/proc/PID`; elsewhere never) and has not been touched for
/// [`ORPHAN_MIN_AGE`] — a writer in another PID namespace or on another host of a network
/// folder looks dead through /proc while it still writes.
fn left_by_a_dead_process(path: &Path, pid: u32) -> bool {
    if !Path::new("/proc/self").exists() || pid == std::process::id() {
        return false;
    }
    let idle = fs::symlink_metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .is_some_and(|d| d >= ORPHAN_MIN_AGE);
    idle && !Path::new("/proc").join(pid.to_string()).exists()
}

/// A temporary file of a dead process is only removed once it is this old.
const ORPHAN_MIN_AGE: std::time::Duration = std::time::Duration::from_secs(30);

fn sync_parent(path: &Path) {
    if let Ok(dir) = File::open(folder_of(path)) {
        let _ = dir.sync_all();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_os = "linux")]
    fn a_second_destination_in_a_scanned_folder_removes_its_own_orphans() {
        let dir = tempfile::tempdir().unwrap();
        let old = std::time::SystemTime::now() - 2 * ORPHAN_MIN_AGE;
        // Left by a killed writer of the video; the folder is first written for another file.
        let orphan = dir.path().join(".video.mp4.tmp-4194999-0");
        fs::write(&orphan, b"half").unwrap();
        File::options()
            .write(true)
            .open(&orphan)
            .unwrap()
            .set_modified(old)
            .unwrap();
        write_atomic(&dir.path().join("notes.json"), b"{}").unwrap();
        assert!(orphan.exists(), "another destination's temp is not touched");
        write_atomic(&dir.path().join("video.mp4"), b"video").unwrap();
        assert!(
            !orphan.exists(),
            "the video's own orphan goes when the video is written"
        );
    }

    #[test]
    fn a_seal_writes_what_the_destination_gets() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("v.mp4");
        let mut p = PendingFile::new(&dest).unwrap();
        fs::write(p.temp_path(), b"frames").unwrap();
        p.seal_with(Box::new(|content, sealed| {
            let mut bytes = fs::read(content)?;
            bytes.extend_from_slice(b"+manifest");
            fs::write(sealed, bytes)
        }));
        p.commit().unwrap();
        assert_eq!(fs::read(&dest).unwrap(), b"frames+manifest");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1, "no temp left");
    }

    #[test]
    fn a_failing_seal_leaves_nothing_and_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("v.mp4");
        fs::write(&dest, b"old").unwrap();
        let mut p = PendingFile::new(&dest).unwrap();
        fs::write(p.temp_path(), b"frames").unwrap();
        p.seal_with(Box::new(|_, sealed| {
            fs::write(sealed, b"half")?;
            Err(io::Error::other("no key"))
        }));
        assert!(p.commit().is_err());
        assert_eq!(fs::read(&dest).unwrap(), b"old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1, "no temp left");
    }

    #[test]
    fn write_replaces_content_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a.json");
        write_atomic(&dest, b"one").unwrap();
        write_atomic(&dest, b"two").unwrap();
        assert_eq!(fs::read(&dest).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn failure_before_rename_keeps_previous_content() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a.json");
        write_atomic(&dest, b"old").unwrap();
        let err = write_atomic_with(&dest, b"new", |_| Err(io::Error::other("simulated crash")));
        assert!(err.is_err());
        assert_eq!(fs::read(&dest).unwrap(), b"old");
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temp file removed"
        );
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn temp_files_of_killed_writers_are_removed_by_the_next_write() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out.mp4");
        // A pid above the kernel's maximum (2^22) never runs; our own temp stays.
        let orphan = dir.path().join(".out.mp4.tmp-4194999-0");
        let fresh = dir.path().join(".out.mp4.tmp-4194999-1");
        let other = dir.path().join(".other.mp4.tmp-4194999-0");
        let old = std::time::SystemTime::now() - 2 * ORPHAN_MIN_AGE;
        for (f, age) in [(&orphan, old), (&other, old)] {
            fs::write(f, b"half").unwrap();
            File::options()
                .write(true)
                .open(f)
                .unwrap()
                .set_modified(age)
                .unwrap();
        }
        fs::write(&fresh, b"half").unwrap();
        let pending = PendingFile::new(&dest).unwrap();
        assert!(
            !orphan.exists(),
            "orphaned temp of the same destination removed"
        );
        assert!(other.exists(), "another destination's temp is not touched");
        assert!(pending.temp_path().exists());
    }

    #[test]
    fn unwritable_folder_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain-file");
        fs::write(&file, b"x").unwrap();
        assert!(write_atomic(&file.join("child.json"), b"x").is_err());
    }
}
