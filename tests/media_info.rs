//! `retake info --json` on every real clip agrees with `ffprobe -count_frames`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use serde_json::Value;
use std::process::Command;

fn ffprobe(path: &std::path::Path, stream: &str, entries: &str) -> Value {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", stream])
        .args(["-show_entries", &format!("stream={entries}"), "-of", "json"])
        .arg(path)
        .output()
        .expect("ffprobe (installed with ffmpeg by installer/setup.sh)");
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["streams"].get(0).cloned().unwrap_or(Value::Null)
}

fn rate(s: &str) -> f64 {
    let (n, d) = s.split_once('/').unwrap();
    n.parse::<f64>().unwrap() / d.parse::<f64>().unwrap()
}

#[test]
fn info_matches_ffprobe_on_every_clip() {
    for name in common::ALL_CLIPS {
        let Some(path) = common::clip(name) else {
            return;
        };
        let out = common::run(common::retake().args(["info", "--json"]).arg(&path));
        assert!(out.status.success(), "{name}: {}", common::stderr(&out));
        let ours: Value = serde_json::from_slice(&out.stdout).unwrap();
        let v = ffprobe(
            &path,
            "v:0",
            "nb_read_frames,avg_frame_rate,width,height,codec_name",
        );
        let frames: u64 = v["nb_read_frames"].as_str().unwrap().parse().unwrap();
        assert_eq!(ours["frames"].as_u64(), Some(frames), "{name}: frames");
        assert_eq!(ours["width"], v["width"], "{name}: width");
        assert_eq!(ours["height"], v["height"], "{name}: height");
        assert_eq!(ours["video_codec"], v["codec_name"], "{name}: codec");
        let fps = rate(v["avg_frame_rate"].as_str().unwrap());
        assert!(
            (ours["fps"].as_f64().unwrap() - fps).abs() < 1e-9,
            "{name}: fps"
        );
        let a = ffprobe(&path, "a:0", "codec_name,sample_rate,channels");
        assert_eq!(
            ours["audio"]["codec"], a["codec_name"],
            "{name}: audio codec"
        );
        let rate: u64 = a["sample_rate"].as_str().unwrap().parse().unwrap();
        assert_eq!(
            ours["audio"]["sample_rate"].as_u64(),
            Some(rate),
            "{name}: audio rate"
        );
        assert_eq!(ours["audio"]["channels"], a["channels"], "{name}: channels");
    }
}

#[test]
fn human_readable_info_names_the_file_and_facts() {
    let Some(path) = common::clip("clip-d.mp4") else {
        return;
    };
    let out = common::run(common::retake().arg("info").arg(&path));
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("clip-d.mp4"), "{text}");
    assert!(text.contains("283 frames"), "{text}");
    assert!(text.contains("160x160"), "{text}");
}
