//! A search for the damaged videos nobody thought of (issue 27): seeded corruptions of real
//! clips — truncated at a random point, bytes flipped in the middle, a zeroed 4 KB block, a
//! wrong extension — through `retake info` and `retake annotate`. Each run either succeeds
//! (annotate: a project that opens) or fails with exit 1 and a last line naming the file;
//! never a panic, a signal or a hang (60 s). `make test` tries `RETAKE_MEDIA_CASES`
//! (default 24), `make bench-faults` 200.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `bytes` damaged one way; the extension to save it with, and what was done.
fn corrupt(bytes: &[u8], ext: &str, rng: &mut common::Rng) -> (Vec<u8>, String, String) {
    let mut b = bytes.to_vec();
    let len = b.len();
    let middle = |rng: &mut common::Rng| len / 10 + rng.below(len * 8 / 10);
    match rng.below(4) {
        0 => {
            let at = rng.below(b.len());
            b.truncate(at);
            (b, ext.into(), format!("truncated at {at}"))
        }
        1 => {
            let n = 1 + rng.below(16);
            for _ in 0..n {
                let at = middle(rng);
                b[at] ^= 1 + rng.below(255) as u8;
            }
            (b, ext.into(), format!("{n} bytes changed"))
        }
        2 => {
            let at = middle(rng).min(b.len().saturating_sub(4096));
            b[at..at + 4096].fill(0);
            (b, ext.into(), format!("4 KB zeroed at {at}"))
        }
        _ => {
            let other = if ext == "mp4" { "mpg" } else { "mp4" };
            (b, other.into(), format!("named .{other}"))
        }
    }
}

/// Run `cmd`, killed after `limit`; its output, or `None` when it had to be killed.
fn run_limited(mut cmd: Command, limit: Duration) -> Option<Output> {
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while t.elapsed() < limit {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

/// Succeeded, or failed cleanly naming `file`.
fn check(o: Option<Output>, file: &Path, label: &str) -> bool {
    let o = o.unwrap_or_else(|| panic!("{label}: hung (killed after 60 s)"));
    let err = common::stderr(&o);
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{label}: {err}"
    );
    match o.status.code() {
        Some(0) => true,
        Some(1) => {
            let last = err
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("");
            let name = file.file_name().unwrap().to_string_lossy();
            assert!(
                last.starts_with("retake: error: ") && last.contains(name.as_ref()),
                "{label}: the error does not name {name}: {err}"
            );
            false
        }
        other => panic!("{label}: exit {other:?} (a crash): {err}"),
    }
}

#[test]
fn generated_corruptions_of_real_clips_succeed_or_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut clips = Vec::new();
    for name in ["clip-e.mpg", "clip-c.mp4"] {
        let Some(p) = common::clip(name) else {
            return;
        };
        let stem = name.split('.').next().unwrap();
        let text = common::media_text(&format!("{stem}.transcript.auto.txt")).unwrap();
        let transcript = dir.path().join(format!("{stem}.txt"));
        std::fs::write(&transcript, text).unwrap();
        let ext = name.rsplit('.').next().unwrap().to_string();
        clips.push((std::fs::read(p).unwrap(), ext, transcript));
    }
    let cases = common::env_count("RETAKE_MEDIA_CASES", 24);
    let seed = common::fault_seed();
    let mut rng = common::Rng(seed);
    let limit = Duration::from_secs(60);
    let (mut info_ok, mut annotated) = (0, 0);
    for case in 0..cases {
        // clip-e (3 s) three times as often as clip-c (10 s): the search stays quick.
        let (bytes, ext, transcript) = &clips[usize::from(case % 4 == 3)];
        let (damaged, ext, what) = corrupt(bytes, ext, &mut rng);
        let file = dir.path().join(format!("case{case}.{ext}"));
        std::fs::write(&file, &damaged).unwrap();
        let label = format!("case {case} (seed {seed:#x}): {what}");
        let mut info = common::retake();
        info.arg("info").arg(&file);
        info_ok += usize::from(check(run_limited(info, limit), &file, &label));
        let out = dir.path().join(format!("case{case}.retake"));
        let mut annotate = common::retake();
        annotate
            .arg("annotate")
            .arg(&file)
            .arg("--transcript")
            .arg(transcript)
            .arg("--out")
            .arg(&out);
        if check(run_limited(annotate, limit), &file, &label) {
            retake::engine::project::Project::open(&out)
                .unwrap_or_else(|e| panic!("{label}: annotate succeeded, the project: {e}"));
            annotated += 1;
        } else {
            assert!(
                !out.exists(),
                "{label}: a failed annotate left {}",
                out.display()
            );
        }
        std::fs::remove_file(&file).unwrap();
    }
    eprintln!("{cases} damaged clips: info read {info_ok}, annotate made {annotated} projects; the rest refused naming the file");
}
