//! Acceptance (memory): decoding every frame of clip-a (HEVC 1080x1920) and its audio keeps
//! the process's peak RSS under 500 MB. Runs in its own test binary so the peak is this
//! work's alone; the number is printed for the report.
#![allow(clippy::unwrap_used)]

mod common;

use retake::engine::media::{AudioReader, VideoReader};

fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap();
    kb / 1024.0
}

#[test]
fn decoding_clip_a_stays_under_500_mb() {
    let Some(path) = common::clip("clip-a.mp4") else {
        return;
    };
    let mut reader = VideoReader::open(&path).unwrap();
    let mut frames = 0;
    while let Some((_, f)) = reader.next_frame().unwrap() {
        assert_eq!((f.width(), f.height()), (1080, 1920));
        frames += 1;
    }
    assert_eq!(frames, 600);
    let mut audio = AudioReader::open(&path, None, None).unwrap().unwrap();
    let mut samples = 0;
    while let Some(chunk) = audio.next_chunk().unwrap() {
        samples += chunk.frames();
    }
    assert!(samples > 44_100 * 19, "{samples} audio samples");
    let peak = peak_rss_mb();
    eprintln!(
        "clip-a full decode: {frames} frames, {samples} audio samples, peak RSS {peak:.1} MB"
    );
    assert!(peak < 500.0, "peak RSS {peak:.1} MB");
}
