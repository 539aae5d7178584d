//! Acceptance: bad input gives exit code ≠ 0 and one line naming the file, no panic, and
//! no partial output.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

/// The run failed cleanly: exit 1, a single stderr line naming `file`, no panic text.
fn assert_clean_failure(o: &Output, file: &Path) {
    let err = common::stderr(o);
    assert_eq!(o.status.code(), Some(1), "exit code; stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let last = lines.last().copied().unwrap_or("");
    assert!(last.starts_with("retake: error: "), "stderr: {err}");
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(
        last.contains(name.as_ref()),
        "error does not name {name}: {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{err}"
    );
    // Only progress lines ("stage: ...") may precede the error line.
    for l in &lines[..lines.len() - 1] {
        assert!(
            l.starts_with("annotate: ") || l.starts_with("render: "),
            "stray line: {l}"
        );
    }
}

fn info_and_annotate_fail(file: &Path, dir: &Path) {
    let o = common::run(common::retake().arg("info").arg(file));
    assert_clean_failure(&o, file);
    let project = dir.join("x.retake");
    let o = common::run(
        common::retake()
            .arg("annotate")
            .arg(file)
            .arg("-o")
            .arg(&project),
    );
    assert_clean_failure(&o, file);
    assert!(
        !project.exists(),
        "no partial project for {}",
        file.display()
    );
}

fn bad_files(dir: &Path) -> Vec<PathBuf> {
    let missing = dir.join("missing.mp4");
    let empty = dir.join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    // Deterministic pseudo-random bytes (xorshift), named like a video.
    let random = dir.join("random.mp4");
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let bytes: Vec<u8> = (0..200_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    std::fs::write(&random, bytes).unwrap();
    let text = dir.join("notes.txt");
    std::fs::write(&text, "This is a transcript, not a video.\nSecond line.\n").unwrap();
    let text_mp4 = dir.join("text.mp4");
    std::fs::write(&text_mp4, "Not a video either.\n").unwrap();
    vec![missing, empty, random, text, text_mp4]
}

#[test]
fn unreadable_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    for f in bad_files(dir.path()) {
        info_and_annotate_fail(&f, dir.path());
    }
}

#[test]
fn truncated_mp4s_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    // clip-a keeps its index (moov) at the end, clip-b at the front: both truncations.
    for name in ["clip-a.mp4", "clip-b.mp4"] {
        let Some(src) = common::clip(name) else {
            return;
        };
        let bytes = std::fs::read(&src).unwrap();
        let cut = dir.path().join(format!("half-{name}"));
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        info_and_annotate_fail(&cut, dir.path());
    }
}

#[test]
fn video_without_audio_is_reported_and_refused_by_annotate() {
    let Some(src) = common::clip("clip-d.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let silent = dir.path().join("silent.mp4");
    let ok = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(&src)
        .args(["-an", "-c:v", "copy"])
        .arg(&silent)
        .status()
        .unwrap();
    assert!(ok.success());
    let o = common::run(common::retake().args(["info", "--json"]).arg(&silent));
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["audio"].is_null(), "{v}");
    let project = dir.path().join("s.retake");
    let o = common::run(
        common::retake()
            .arg("annotate")
            .arg(&silent)
            .arg("-o")
            .arg(&project),
    );
    assert_clean_failure(&o, &silent);
    assert!(common::stderr(&o).contains("no audio"));
    assert!(!project.exists());
}

fn annotated_clip_d(dir: &Path) -> Option<(PathBuf, PathBuf)> {
    let src = common::clip("clip-d.mp4")?;
    let transcript = dir.join("t.txt");
    std::fs::write(&transcript, "hello").unwrap();
    let project = dir.join("p.retake");
    let o = common::run(
        common::retake()
            .arg("annotate")
            .arg(&src)
            .arg("--transcript")
            .arg(&transcript)
            .arg("-o")
            .arg(&project),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    Some((project, transcript))
}

fn render_to(project: &Path, transcript: &Path, out: &Path) -> Output {
    common::run(
        common::retake()
            .args(["--render", "--project"])
            .arg(project)
            .arg("--transcript")
            .arg(transcript)
            .arg("--out")
            .arg(out),
    )
}

#[test]
fn unwritable_output_folder_fails_cleanly_without_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let Some((project, transcript)) = annotated_clip_d(dir.path()) else {
        return;
    };
    // A folder that does not exist, and a "folder" that is a regular file.
    let blocker = dir.path().join("blocker");
    std::fs::write(&blocker, b"x").unwrap();
    for out in [
        dir.path().join("no/such/dir/out.mp4"),
        blocker.join("out.mp4"),
    ] {
        let o = render_to(&project, &transcript, &out);
        assert_clean_failure(&o, &out);
    }
    // A read-only folder (only meaningful when not running as root).
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::write(ro.join("probe"), b"x").is_err() {
        let out = ro.join("out.mp4");
        let o = render_to(&project, &transcript, &out);
        assert_clean_failure(&o, &out);
        assert_eq!(std::fs::read_dir(&ro).unwrap().count(), 0);
    } else {
        eprintln!("(running as root: the read-only-folder case cannot fail and is not checked)");
    }
}

#[test]
fn bad_project_and_transcript_arguments_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let Some((project, transcript)) = annotated_clip_d(dir.path()) else {
        return;
    };
    let out = dir.path().join("out.mp4");
    let missing_project = dir.path().join("none.retake");
    assert_clean_failure(
        &render_to(&missing_project, &transcript, &out),
        &missing_project,
    );
    let missing_text = dir.path().join("missing.txt");
    assert_clean_failure(&render_to(&project, &missing_text, &out), &missing_text);
    let binary = dir.path().join("binary.txt");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x80]).unwrap();
    assert_clean_failure(&render_to(&project, &binary, &out), &binary);
    // Text with a NUL byte, a folder, and a transcript without words (nothing to render)
    // are each named, with what is wrong.
    let nul = dir.path().join("nul.txt");
    std::fs::write(&nul, b"hello\0there").unwrap();
    let folder = dir.path().join("folder.txt");
    std::fs::create_dir(&folder).unwrap();
    let empty = dir.path().join("empty.txt");
    std::fs::write(&empty, " , . \n").unwrap();
    for (file, what) in [
        (&nul, "NUL byte"),
        (&folder, "is a folder"),
        (&empty, "has no words"),
    ] {
        let o = render_to(&project, file, &out);
        assert_clean_failure(&o, file);
        assert!(common::stderr(&o).contains(what), "{}", common::stderr(&o));
    }
    assert!(!out.exists());
    let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
    assert!(
        entries
            .iter()
            .all(|e| !e.file_name().to_string_lossy().contains("tmp")),
        "temporary files left behind"
    );
}

#[test]
fn usage_errors_exit_2() {
    let o = common::run(common::retake().args(["--render", "--project", "x.retake"]));
    assert_eq!(o.status.code(), Some(2));
    let o = common::run(common::retake().args(["info"]));
    assert_eq!(o.status.code(), Some(2));
    // Values clap checks: none of these starts any work.
    const RENDER: &[&str] = &[
        "--render",
        "--project",
        "x.retake",
        "--transcript",
        "t.txt",
        "--out",
        "o.mp4",
    ];
    for args in [
        &["train", "x.retake", "--steps", "0"][..],
        &["train", "x.retake", "--minutes", "0"],
        &["train", "x.retake", "--minutes=-1"],
        &["train", "x.retake", "--minutes", "1", "--steps", "5"],
        &["train", "x.retake", "--preset", "bogus"],
        &["train", "x.retake", "--device", "tpu"],
        &[RENDER, &["--label-corner", "middle"]].concat()[..],
        &[RENDER, &["--label-scope", "foo"]].concat()[..],
    ] {
        let o = common::run(common::retake().args(args));
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", common::stderr(&o));
    }
}

/// A path that does not exist, a text without words and an empty corpus: exit 1 with a
/// line saying so, and no editor window is started for a bad path. A mistyped command is
/// a usage error (exit 2) with clap's tip, also with arguments after it.
#[test]
fn names_that_name_nothing_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |args: &[&str], what: &str| {
        let o = common::run(
            common::retake()
                .args(args)
                .env_remove("DISPLAY")
                .env_remove("WAYLAND_DISPLAY"),
        );
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.starts_with("retake: error: ") && err.contains(what),
            "{args:?}: expected \"{what}\": {err}"
        );
    };
    for args in [&["anotate"][..], &["anotate", "v.mp4", "-o", "x.retake"]] {
        let o = common::run(common::retake().args(args));
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("'anotate'") && err.contains("annotate"),
            "{args:?}: {err}"
        );
    }
    let missing = dir.path().join("missing.retake");
    let missing = missing.to_str().unwrap();
    refused(&[missing], "does not exist (expected a project folder");
    refused(
        &["open", missing],
        "does not exist (expected a project folder",
    );
    let not_a_project = dir.path().to_str().unwrap();
    refused(
        &["open", not_a_project],
        "is a folder but not a retake project",
    );
    refused(&["phonemes", "!!!"], "has no words to pronounce");
    let out = dir.path().join("de.retake");
    refused(
        &[
            "annotate",
            "v.mp4",
            "--lang",
            "de",
            "-o",
            out.to_str().unwrap(),
        ],
        "retake aligns English speech only",
    );
    assert!(!out.exists());
    let empty = dir.path().join("empty.json");
    std::fs::write(&empty, r#"{"phones":[]}"#).unwrap();
    refused(
        &[
            "search",
            "--corpus",
            empty.to_str().unwrap(),
            "--query",
            "S EH1 T",
        ],
        "no speech phones",
    );
}
