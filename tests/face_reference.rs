//! engine::face against MediaPipe 0.10.21's own FaceMesh (legacy solution,
//! refine_landmarks=False) on the first frames of clip-a, clip-b and clip-c in video mode, and
//! of clip-c in static mode too.
//!
//! The Rust side decodes each clip, converts to RGB, tracks, and writes the same RGB frames
//! to a raw file that `model_training/tools/mediapipe_reference.py` feeds to MediaPipe, so
//! both see identical pixels. Acceptance: mean landmark error (x, y) ≤ 1 % of the
//! inter-ocular distance (outer eye corners 33–263 of the reference) on every clip.
//!
//! Needs `installer/face_models.sh` (models, ONNX Runtime, the mediapipe venv). Paths:
//! RETAKE_MEDIA (clips, default ../shared/media), the data resolver (`engine::data_dir`, see
//! `FacePaths::locate`), RETAKE_MEDIAPIPE_PYTHON (default .venv-mediapipe/bin/python).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use retake::engine::face::{
    track_video, FaceModels, FacePaths, FaceTracker, RgbConverter, RgbView, TrackMode,
    TrackVideoOptions, TrackerOptions,
};
use retake::engine::media::VideoReader;

const FRAMES: u32 = 40;
const MAX_MEAN_IOD: f64 = 0.01;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn mediapipe_python() -> PathBuf {
    std::env::var_os("RETAKE_MEDIAPIPE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".venv-mediapipe/bin/python"))
}

fn mode_name(mode: TrackMode) -> &'static str {
    match mode {
        TrackMode::Video => "video",
        TrackMode::Static => "static",
    }
}

struct ClipResult {
    frames: usize,
    both: usize,
    mean_iod: f64,
    max_frame_iod: f64,
    max_point_px: f64,
    mean_px: f64,
    mean_z_px: f64,
}

fn compare_clip(clip: &Path, mode: TrackMode, tmp: &Path) -> ClipResult {
    let name = clip.file_name().unwrap().to_string_lossy().into_owned();
    let paths = FacePaths::locate();
    let models = FaceModels::load(&paths, 1).expect("run installer/face_models.sh first");
    let options = TrackerOptions {
        mode,
        ..TrackerOptions::default()
    };
    let mut tracker = FaceTracker::new(models, options);
    let mut reader = VideoReader::open(clip).unwrap();
    let raw_path = tmp.join(format!("{name}.rgb"));
    let mut raw = std::io::BufWriter::new(std::fs::File::create(&raw_path).unwrap());
    let mut conv = RgbConverter::default();
    let mut ours = Vec::new();
    let (mut width, mut height) = (0, 0);
    while let Some((index, frame)) = reader.next_frame().unwrap() {
        if index >= FRAMES {
            break;
        }
        let rgb = conv.convert(&frame).unwrap();
        (width, height) = (rgb.width, rgb.height);
        let row = rgb.width as usize * 3;
        for y in 0..rgb.height as usize {
            raw.write_all(&rgb.data[y * rgb.stride..y * rgb.stride + row])
                .unwrap();
        }
        ours.push(tracker.process(index, &rgb).unwrap());
    }
    raw.flush().unwrap();
    drop(raw);

    let out = tmp.join(format!("{name}.mediapipe.json"));
    let python = mediapipe_python();
    let status = Command::new(&python)
        .arg(repo().join("model_training/tools/mediapipe_reference.py"))
        .args(["--raw".as_ref(), raw_path.as_os_str()])
        .args([
            "--width",
            &width.to_string(),
            "--height",
            &height.to_string(),
        ])
        .args(["--mode", mode_name(mode), "--out"])
        .arg(&out)
        .status()
        .unwrap_or_else(|e| panic!("{}: {e} (run installer/face_models.sh)", python.display()));
    assert!(status.success(), "mediapipe_reference.py failed on {name}");
    let reference: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let ref_frames = reference["frames"].as_array().unwrap();
    assert_eq!(ref_frames.len(), ours.len(), "{name}: frame counts differ");

    let (mut sum_iod, mut max_iod, mut max_pt, mut sum_px, mut sum_z) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut both = 0;
    for (mine, theirs) in ours.iter().zip(ref_frames) {
        let face = theirs["face"].as_bool().unwrap();
        assert_eq!(
            mine.face, face,
            "{name} frame {}: face found differs",
            mine.index
        );
        if !face {
            continue;
        }
        let pts: Vec<[f64; 3]> = theirs["landmarks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let p = p.as_array().unwrap();
                [0, 1, 2].map(|k| p[k].as_f64().unwrap())
            })
            .collect();
        assert_eq!(pts.len(), 468);
        let iod = ((pts[33][0] - pts[263][0]).powi(2) + (pts[33][1] - pts[263][1]).powi(2)).sqrt();
        let (mut frame_sum, mut z_sum) = (0.0, 0.0);
        for (a, b) in mine.landmarks.iter().zip(&pts) {
            let d = ((f64::from(a[0]) - b[0]).powi(2) + (f64::from(a[1]) - b[1]).powi(2)).sqrt();
            frame_sum += d;
            z_sum += (f64::from(a[2]) - b[2]).abs();
            max_pt = f64::max(max_pt, d);
        }
        let frame_mean = frame_sum / 468.0;
        sum_px += frame_mean;
        sum_z += z_sum / 468.0;
        sum_iod += frame_mean / iod;
        max_iod = f64::max(max_iod, frame_mean / iod);
        both += 1;
    }
    let n = both.max(1) as f64;
    ClipResult {
        frames: ours.len(),
        both,
        mean_iod: sum_iod / n,
        max_frame_iod: max_iod,
        max_point_px: max_pt,
        mean_px: sum_px / n,
        mean_z_px: sum_z / n,
    }
}

#[test]
fn landmarks_match_mediapipe_facemesh_on_three_clips() {
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (name, mode) in [
        ("clip-a.mp4", TrackMode::Video),
        ("clip-b.mp4", TrackMode::Video),
        ("clip-c.mp4", TrackMode::Video),
        ("clip-c.mp4", TrackMode::Static),
    ] {
        let Some(clip) = common::clip(name) else {
            return;
        };
        let r = compare_clip(&clip, mode, tmp.path());
        let mode = mode_name(mode);
        println!(
            "{name} ({mode} mode): {} frames, {} with a face; mean error {:.4} % IOD (max frame {:.4} %), \
             mean {:.4} px, max point {:.4} px, mean |dz| {:.4} px",
            r.frames,
            r.both,
            100.0 * r.mean_iod,
            100.0 * r.max_frame_iod,
            r.mean_px,
            r.max_point_px,
            r.mean_z_px
        );
        if r.both < 30 || r.mean_iod > MAX_MEAN_IOD {
            failures.push(format!(
                "{name} ({mode}): {} frames with a face, mean {:.4} % IOD",
                r.both,
                100.0 * r.mean_iod
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Frames without a face (black frames spliced into clip-c) are flagged, not crashed on, and
/// the face is found again right after them.
#[test]
fn black_frames_are_flagged_and_the_face_is_found_again() {
    let Some(clip) = common::clip("clip-c.mp4") else {
        return;
    };
    let models = FaceModels::load(&FacePaths::locate(), 1).expect("run installer/face_models.sh");
    let mut tracker = FaceTracker::new(models, TrackerOptions::default());
    let mut reader = VideoReader::open(&clip).unwrap();
    let mut conv = RgbConverter::default();
    let black = |i: u32| (10..13).contains(&i) || i == 20;
    while let Some((index, frame)) = reader.next_frame().unwrap() {
        if index >= 30 {
            break;
        }
        let rgb = conv.convert(&frame).unwrap();
        let result = if black(index) {
            let zeros = vec![0u8; rgb.width as usize * rgb.height as usize * 3];
            let view = RgbView::packed(rgb.width, rgb.height, &zeros).unwrap();
            tracker.process(index, &view).unwrap()
        } else {
            tracker.process(index, &rgb).unwrap()
        };
        assert_eq!(result.face, !black(index), "frame {index}: {result:?}");
        assert_eq!(result.landmarks.len(), if result.face { 468 } else { 0 });
        if index == 13 || index == 21 {
            assert!(
                result.detected,
                "frame {index} after black frames re-detects"
            );
        }
    }
}

/// Every clip tracks to its last frame; the report says how many frames had a face.
#[test]
fn every_clip_tracks_to_the_end() {
    let ctx = retake::engine::job::JobContext::silent();
    for name in common::ALL_CLIPS {
        let Some(clip) = common::clip(name) else {
            return;
        };
        let frames = VideoReader::open(&clip).unwrap().frame_count();
        let report = track_video(&clip, &TrackVideoOptions::default(), &ctx).unwrap();
        println!(
            "{name}: {} of {} frames tracked, {} with a face, {:.1} frames/s",
            report.frames.len(),
            frames,
            report.frames_with_face(),
            report.fps_processed
        );
        assert_eq!(report.frames.len() as u32, frames, "{name}");
        assert!(
            report.frames_with_face() * 10 >= report.frames.len() * 9,
            "{name}"
        );
    }
}

fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// Speed, decode included (run with `--release -- --ignored --nocapture`): clip-a at its size
/// and scaled to 720x1280 (made with the ffmpeg CLI), and clip-c side by side with
/// MediaPipe's FaceMesh in video mode (its time counts `process` calls only, decode excluded).
#[test]
#[ignore = "benchmark; run in release"]
fn speed_against_mediapipe() {
    let (Some(a), Some(c)) = (common::clip("clip-a.mp4"), common::clip("clip-c.mp4")) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let a720 = tmp.path().join("clip-a-720.mp4");
    let made = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(&a)
        .args([
            "-vf",
            "scale=720:1280",
            "-c:v",
            "libx264",
            "-crf",
            "18",
            "-an",
        ])
        .arg(&a720)
        .status()
        .unwrap();
    assert!(made.success());
    let ctx = retake::engine::job::JobContext::silent();
    for threads in [1] {
        let options = TrackVideoOptions {
            threads,
            ..TrackVideoOptions::default()
        };
        for clip in [&a, &a720, &c] {
            let report = track_video(clip, &options, &ctx).unwrap();
            println!(
                "retake, {threads} ORT thread(s): {} {}x{}: {:.1} frames/s over {} frames",
                clip.file_name().unwrap().to_string_lossy(),
                report.width,
                report.height,
                report.fps_processed,
                report.frames.len()
            );
        }
    }
    println!("retake peak RSS {:.1} MB", peak_rss_mb());
    let out = tmp.path().join("mp.json");
    let status = Command::new(mediapipe_python())
        .arg(repo().join("model_training/tools/mediapipe_reference.py"))
        .args(["--video".as_ref(), c.as_os_str()])
        .args(["--mode", "video", "--no-landmarks", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let mp: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    println!(
        "mediapipe 0.10.21 FaceMesh video mode: clip-c {:.1} frames/s (process only), \
         {:.1} frames/s with OpenCV decoding, peak RSS {:.1} MB",
        mp["fps_processed"].as_f64().unwrap(),
        mp["fps_with_decode"].as_f64().unwrap(),
        mp["peak_rss_mb"].as_f64().unwrap()
    );
}
