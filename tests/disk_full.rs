//! The disk filling up during an export (issue 27): `retake --render` of a one-word edit of
//! clip-e with `--out` on a small tmpfs (mounted in a temporary folder; the test runs as root,
//! and is skipped loudly where `mount` is not allowed). Where the output does not fit, the
//! command fails with exit status 1 — no panic — and one error line that says the disk is
//! full and names the file it was writing; nothing is left on the tmpfs (no partial video,
//! no `.NAME.tmp-PID-N` file of `engine::atomic`, no provenance record) and the project
//! folder (outside the tmpfs) is byte-identical. With room, the same command succeeds and
//! leaves the video and its provenance record only.
//!
//! The sizes tried: fractions of the video's measured size, and the exact pages of the video
//! (the finished video fits, its signed copy beside it does not).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// One run may take this long (a debug build renders clip-e in a few seconds).
const RUN_LIMIT: Duration = Duration::from_secs(120);
const PAGE: u64 = 4096;

/// A tmpfs mounted on a folder, unmounted when dropped.
struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    /// Mount a tmpfs of `bytes` (rounded up to whole pages, at least one) on `dir`.
    fn mount(dir: &Path, bytes: u64) -> Result<Self, String> {
        std::fs::create_dir_all(dir).unwrap();
        // `size=0` would mean "no limit".
        let size = bytes.div_ceil(PAGE).max(1) * PAGE;
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size},mode=0755")])
            .arg("tmpfs")
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !o.status.success() {
            return Err(format!(
                "mount -t tmpfs on {} failed: {}",
                dir.display(),
                String::from_utf8_lossy(&o.stderr)
                    .split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
            ));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// Names of the files on it.
    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount")
            .arg(&self.dir)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            // Busy (a child still holds it): detach it so the machine does not keep it.
            let lazy = Command::new("umount").arg("-l").arg(&self.dir).status();
            eprintln!(
                "umount {} failed; lazy umount: {lazy:?}",
                self.dir.display()
            );
        }
    }
}

/// Run `cmd` to its end, or kill it after [`RUN_LIMIT`] and fail (a hang).
fn run_bounded(cmd: &mut Command, what: &str) -> (Output, Duration) {
    let t = Instant::now();
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Drain the pipes on threads so a chatty child never blocks on a full pipe.
    let mut out_pipe = child.stdout.take().unwrap();
    let mut err_pipe = child.stderr.take().unwrap();
    let out_t = std::thread::spawn(move || {
        let mut b = Vec::new();
        std::io::Read::read_to_end(&mut out_pipe, &mut b).unwrap();
        b
    });
    let err_t = std::thread::spawn(move || {
        let mut b = Vec::new();
        std::io::Read::read_to_end(&mut err_pipe, &mut b).unwrap();
        b
    });
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > RUN_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {RUN_LIMIT:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let output = Output {
        status,
        stdout: out_t.join().unwrap(),
        stderr: err_t.join().unwrap(),
    };
    (output, t.elapsed())
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The files that differ between two snapshots (added, removed or changed).
fn changed(a: &BTreeMap<PathBuf, Vec<u8>>, b: &BTreeMap<PathBuf, Vec<u8>>) -> Vec<PathBuf> {
    let mut keys: Vec<&PathBuf> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .cloned()
        .collect()
}

fn frames(video: &Path) -> u32 {
    retake::engine::media::VideoReader::open(video)
        .unwrap()
        .frame_count()
}

/// The error line of a failed run (`retake: error: …`), asserted to be a clean failure.
fn refusal(o: &Output, label: &str) -> String {
    let err = common::stderr(o);
    assert!(
        !o.status.success(),
        "{label}: the render succeeded on a full disk: {err}"
    );
    assert_ne!(o.status.code(), Some(101), "{label}: a panic: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{label}: a panic: {err}"
    );
    assert_eq!(o.status.code(), Some(1), "{label}: exit status: {err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("retake: error:"))
        .collect();
    assert_eq!(lines.len(), 1, "{label}: one error line: {err}");
    lines[0].to_string()
}

#[test]
fn an_export_onto_a_full_disk_fails_cleanly_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Mount first: without permission there is nothing to test (and nothing to annotate).
    let probe = d.join("probe");
    match Tmpfs::mount(&probe, PAGE) {
        Ok(t) => drop(t),
        Err(e) => {
            eprintln!("\n*** SKIPPED: the disk-full test needs to mount a tmpfs (root): {e} ***\n");
            return;
        }
    }
    let Some(project) = common::annotated("clip-e.mpg", d) else {
        return;
    };
    common::xdg_runtime();
    let text = common::media_text("clip-e.transcript.auto.txt").unwrap();
    let edited = text.replacen(" with", "", 1);
    assert_ne!(edited, text, "the transcript has the word to delete");
    let transcript = d.join("edited.txt");
    std::fs::write(&transcript, &edited).unwrap();

    let before = snapshot(&project);

    // The normal export, on the ordinary disk: its size.
    let normal = d.join("normal");
    std::fs::create_dir(&normal).unwrap();
    let reference = normal.join("edit.mp4");
    let (o, normal_took) = run_bounded(
        &mut common::render_cmd(&project, &transcript, &reference),
        "the reference render",
    );
    assert!(
        o.status.success(),
        "the reference render: {}",
        common::stderr(&o)
    );
    let video_bytes = std::fs::metadata(&reference).unwrap().len();
    let record = retake::engine::export::provenance_path(&reference);
    let record_bytes = std::fs::metadata(&record).unwrap().len();
    let want_frames = frames(&reference);
    eprintln!(
        "reference: {video_bytes} byte video, {record_bytes} byte provenance record, {want_frames} frames, {:.1} s",
        normal_took.as_secs_f64()
    );
    assert_eq!(
        changed(&before, &snapshot(&project)),
        Vec::<PathBuf>::new(),
        "the reference render changed the project"
    );

    // Too small: a fraction of the video, and exactly the video's pages (no room for its
    // signed copy).
    let video_pages = video_bytes.div_ceil(PAGE) * PAGE;
    let sizes = [PAGE, video_bytes / 4, video_bytes * 3 / 4, video_pages];
    for (k, size) in sizes.into_iter().enumerate() {
        let mount = d.join(format!("full-{k}"));
        let fs = Tmpfs::mount(&mount, size).unwrap();
        let out = mount.join("edit.mp4");
        let label = format!("a tmpfs of {size} bytes for a {video_bytes} byte video");
        let (o, took) = run_bounded(&mut common::render_cmd(&project, &transcript, &out), &label);
        let line = refusal(&o, &label);
        eprintln!("{label}: {:.1} s: {line}", took.as_secs_f64());
        let lower = line.to_lowercase();
        assert!(
            lower.contains("no space left on device") || lower.contains("disk is full"),
            "{label}: the error does not say the disk is full: {line}"
        );
        assert!(
            line.contains(&*out.to_string_lossy()),
            "{label}: the error does not name the output: {line}"
        );
        // Where the video fits once, its signed copy does not: signing writes it beside the
        // finished file (so the record, which would need less, is never reached).
        assert_eq!(
            line.contains("cannot sign the C2PA manifest"),
            size == video_pages,
            "{label}: which step did not fit: {line}"
        );
        assert_eq!(
            fs.names(),
            Vec::<String>::new(),
            "{label}: left on the full disk"
        );
        assert_eq!(
            changed(&before, &snapshot(&project)),
            Vec::<PathBuf>::new(),
            "{label}: the project changed"
        );
        drop(fs);
    }

    // With room: the same export succeeds and leaves the video and its record only.
    let mount = d.join("roomy");
    let fs = Tmpfs::mount(&mount, 4 * (video_bytes + record_bytes) + (1 << 20)).unwrap();
    let out = mount.join("edit.mp4");
    let (o, took) = run_bounded(
        &mut common::render_cmd(&project, &transcript, &out),
        "a roomy tmpfs",
    );
    assert!(o.status.success(), "a roomy tmpfs: {}", common::stderr(&o));
    assert_eq!(
        fs.names(),
        vec!["edit.mp4".to_string(), "edit.provenance.json".to_string()],
        "a roomy tmpfs: what the export left"
    );
    assert_eq!(frames(&out), want_frames, "a roomy tmpfs: the video");
    assert_eq!(
        changed(&before, &snapshot(&project)),
        Vec::<PathBuf>::new(),
        "a roomy tmpfs: the project changed"
    );
    eprintln!(
        "a roomy tmpfs: wrote {} bytes in {:.1} s",
        std::fs::metadata(&out).unwrap().len(),
        took.as_secs_f64()
    );
    drop(fs);
}
