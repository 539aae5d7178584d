//! Acceptance: `retake annotate` then `retake --render` with the unchanged transcript gives
//! the same frames (PSNR ≥ 40 dB against the decoded source), the same frame count and
//! duration, and audio present and in sync.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::media::{probe, AudioReader, VideoReader};
use std::path::Path;

fn round_trip(clip: &str, transcript_text: &str) {
    let Some(source) = common::clip(clip) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let transcript = dir.path().join("t.txt");
    std::fs::write(&transcript, transcript_text).unwrap();
    let project = dir.path().join("p.retake");
    let out = dir.path().join("out.mp4");

    let o = common::run(
        common::retake()
            .arg("annotate")
            .arg(&source)
            .arg("--transcript")
            .arg(&transcript)
            .arg("-o")
            .arg(&project),
    );
    assert!(o.status.success(), "annotate: {}", common::stderr(&o));
    let o = common::run(
        common::retake()
            .arg("--render")
            .arg("--project")
            .arg(&project)
            .arg("--transcript")
            .arg(&transcript)
            .arg("--out")
            .arg(&out),
    );
    assert!(o.status.success(), "render: {}", common::stderr(&o));

    let (src, dst) = (probe(&source).unwrap(), probe(&out).unwrap());
    assert_eq!(dst.frames, src.frames, "{clip}: frame count");
    let frame = 1.0 / src.fps;
    assert!(
        (dst.video_duration_s - src.video_duration_s).abs() <= frame,
        "{clip}: duration {} vs {}",
        dst.video_duration_s,
        src.video_duration_s
    );
    let (sa, da) = (src.audio.unwrap(), dst.audio.expect("audio track present"));
    assert!(
        (sa.duration_s - da.duration_s).abs() <= frame,
        "{clip}: audio length {} vs {}",
        da.duration_s,
        sa.duration_s
    );
    assert_eq!((da.sample_rate, da.channels), (sa.sample_rate, sa.channels));

    let psnr = mean_psnr(&source, &out);
    eprintln!(
        "{clip}: round-trip PSNR {psnr:.2} dB over {} frames",
        src.frames
    );
    assert!(psnr >= 40.0, "{clip}: PSNR {psnr:.2} dB < 40 dB");

    let lag = audio_lag_samples(&source, &out);
    eprintln!("{clip}: audio lag {lag} samples at 16 kHz");
    assert!(
        (lag as f64 / 16_000.0).abs() <= frame,
        "{clip}: audio out of sync by {lag} samples"
    );
}

/// PSNR over all frames and planes (pooled squared error).
fn mean_psnr(a: &Path, b: &Path) -> f64 {
    let (mut ra, mut rb) = (VideoReader::open(a).unwrap(), VideoReader::open(b).unwrap());
    let (mut sse, mut n) = (0.0, 0);
    while let Some((i, fa)) = ra.next_frame().unwrap() {
        let (j, fb) = rb.next_frame().unwrap().expect("same number of frames");
        assert_eq!(i, j);
        let (s, k) = common::psnr_sse(&fa, &fb);
        sse += s;
        n += k;
    }
    common::psnr_from(sse, n)
}

/// Lag of `b`'s audio against `a`'s that maximizes their correlation over the first 5 s.
fn audio_lag_samples(a: &Path, b: &Path) -> i64 {
    let read = |p: &Path| {
        AudioReader::open(p, Some(16_000), Some(1))
            .unwrap()
            .unwrap()
            .read_all()
            .unwrap()
            .data
    };
    let (xa, xb) = (read(a), read(b));
    let n = xa.len().min(xb.len()).min(80_000);
    let max_lag = 1_600i64;
    let mut best = (f64::MIN, 0);
    for lag in -max_lag..=max_lag {
        let mut acc = 0f64;
        for i in max_lag as usize..n - max_lag as usize {
            acc += xa[i] as f64 * xb[(i as i64 + lag) as usize] as f64;
        }
        if acc > best.0 {
            best = (acc, lag);
        }
    }
    best.1
}

#[test]
fn clip_a_round_trip_is_faithful() {
    let text = std::fs::read_to_string(common::media_dir().join("clip-a.transcript.auto.txt"))
        .unwrap_or_default();
    round_trip("clip-a.mp4", &text);
}

#[test]
fn clip_d_round_trip_is_faithful() {
    round_trip(
        "clip-d.mp4",
        "It's a bit like beer that's gone off, and it's not as salty as the stuff you buy in the supermarket.",
    );
}

#[test]
fn an_edit_without_consent_is_refused_and_writes_nothing() {
    let Some(source) = common::clip("clip-d.mp4") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (orig, edited) = (dir.path().join("o.txt"), dir.path().join("e.txt"));
    std::fs::write(&orig, "it's a bit like beer").unwrap();
    std::fs::write(&edited, "it's a bit like wine").unwrap();
    let project = dir.path().join("p.retake");
    let o = common::run(
        common::retake()
            .arg("annotate")
            .arg(&source)
            .arg("--transcript")
            .arg(&orig)
            .arg("-o")
            .arg(&project),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = dir.path().join("out.mp4");
    let o = common::run(
        common::retake()
            .args(["--render", "--project"])
            .arg(&project)
            .arg("--transcript")
            .arg(&edited)
            .arg("--out")
            .arg(&out),
    );
    assert_eq!(o.status.code(), Some(1));
    let err = common::stderr(&o);
    assert!(err.contains("consent"), "{err}");
    assert!(err.contains("out.mp4"), "{err}");
    assert!(!out.exists());
    assert!(!dir.path().join("out.provenance.json").exists());
}
