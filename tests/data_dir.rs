//! `retake data`: the one data resolver, seen from the binary. In this checkout everything
//! is found; pointed at an empty `RETAKE_DATA_DIR` it fails naming each missing file and
//! what should provide it, and looks nowhere else; the man pages are generated from clap.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn retake() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_retake"));
    c.env_remove("RETAKE_DATA_DIR");
    c
}

#[test]
fn a_checkout_binary_finds_all_of_its_data() {
    let out = retake().arg("data").output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("data: development checkout"), "{stdout}");
    assert!(stdout.contains("all present"), "{stdout}");
}

#[test]
fn an_empty_data_dir_is_an_error_naming_every_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = retake()
        .arg("data")
        .env("RETAKE_DATA_DIR", dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let root = dir.path().display().to_string();
    for file in [
        "face/face_landmark.onnx",
        "onnxruntime/libonnxruntime.so.1.32.0",
        "pocketsphinx/en-us/cmudict-en-us.dict",
        "whisper/base/model.bin",
    ] {
        assert!(
            stderr.contains(&format!("{root}/{file}")),
            "{file}: {stderr}"
        );
    }
    assert!(stderr.contains("RETAKE_DATA_DIR"), "{stderr}");
    // Nothing of the checkout is offered instead.
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!stdout.contains(env!("CARGO_MANIFEST_DIR")), "{stdout}");
}

#[test]
fn man_pages_come_from_the_command_definitions() {
    let dir = tempfile::tempdir().unwrap();
    let out = retake()
        .args(["man-pages", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let main = std::fs::read_to_string(dir.path().join("retake.1")).unwrap();
    assert!(main.contains(".TH retake"), "{main}");
    let train = std::fs::read_to_string(dir.path().join("retake-train.1")).unwrap();
    assert!(train.contains("\\-\\-setup"), "{train}");
}
