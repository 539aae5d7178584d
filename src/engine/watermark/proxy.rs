//! A fast proxy of `tests/watermark_robustness.rs` for trying mark variants (tests only,
//! ignored): frames of a real clip at its own size, the mark embedded directly into
//! `[MARK_FROM_S, mark_to)` (no annotate/render), an export-like H.264 encode (CRF 17,
//! veryfast), then the attack with the ffmpeg CLI (the same filters and codecs as the bench),
//! decoded back and pushed through the [`Detector`]. Prints the share of the marked seconds
//! found, the best score, and the detector's cost per frame.
//!
//! `RETAKE_PROXY="clip-b.mp4:12:10.2:crop10,asym,half,crf35,none,cropHalf"` selects clip,
//! seconds read, seconds marked and attacks; `proxy_null` runs unmarked clips (those starting
//! with `RETAKE_PROXY_NULL` when set) through attacks and prints their highest score;
//! `proxy_invisibility` prints PSNR and the mark's RMS on flat and textured pixels.
//!
//! Must not run in `cargo test` by default (it needs ffmpeg and takes minutes).

use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::Instant;

use super::testutil::{clip_frames, media_clip, psnr_rgb};
use super::{frame_evidence, Detector, InvisibleMark, Payload};

const P: Payload = Payload {
    project_id: 0x1234_5678,
    segment: 0,
};

/// The bench's attacks by short name: (filter, vp9, crf).
fn attack(name: &str) -> (&'static str, bool, u32) {
    const CROP10: &str = "crop=trunc(iw*0.4)*2:trunc(ih*0.4)*2:trunc(iw*0.1):trunc(ih*0.1)";
    const HALF: &str = "scale=trunc(iw/4)*2:trunc(ih/4)*2";
    match name {
        "none" => ("", false, 23),
        "crop10" => (CROP10, false, 23),
        "asym" => (
            "crop=trunc(iw*0.425)*2:trunc(ih*0.45)*2:trunc(iw*0.02):trunc(ih*0.1)",
            false,
            23,
        ),
        "half" => (HALF, false, 23),
        "crf28" => ("", false, 28),
        "crf35" => ("", false, 35),
        "vp9" => ("", true, 40),
        "bright" => ("eq=brightness=0.2", false, 23),
        "dark" => ("eq=brightness=-0.2", false, 23),
        "blur" => ("boxblur=1:1", false, 23),
        "cropHalf" => (
            "crop=trunc(iw*0.4)*2:trunc(ih*0.4)*2:trunc(iw*0.1):trunc(ih*0.1),scale=trunc(iw/4)*2:trunc(ih/4)*2",
            false,
            23,
        ),
        "halfCrf35" => (HALF, false, 35),
        _ => panic!("unknown attack {name}"),
    }
}

fn sh(cmd: &str, input: Vec<u8>) -> Vec<u8> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(&input));
    let mut out = Vec::new();
    child.stdout.take().unwrap().read_to_end(&mut out).unwrap();
    writer.join().unwrap().unwrap();
    assert!(child.wait().unwrap().success(), "{cmd}");
    out
}

/// Export-like encode of `frames`, then the attack; the decoded frames and their size.
fn attacked(frames: &[Vec<u8>], w: u32, h: u32, fps: f64, name: &str) -> (Vec<Vec<u8>>, u32, u32) {
    let dir = std::env::temp_dir().join(format!("retake-proxy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let export = dir.join("export.mp4");
    sh(
        &format!(
            "ffmpeg -v error -y -f rawvideo -pix_fmt rgba -s {w}x{h} -r {fps} -i - \
             -c:v libx264 -preset veryfast -crf 17 -pix_fmt yuv420p {}",
            export.display()
        ),
        frames.concat(),
    );
    let (filter, vp9, crf) = attack(name);
    let out = dir.join(if vp9 { "a.webm" } else { "a.mp4" });
    let vf = if filter.is_empty() {
        String::new()
    } else {
        format!("-vf '{filter}'")
    };
    let codec = if vp9 {
        format!("-c:v libvpx-vp9 -crf {crf} -b:v 0 -cpu-used 4 -row-mt 1")
    } else {
        format!("-c:v libx264 -preset veryfast -crf {crf}")
    };
    sh(
        &format!(
            "ffmpeg -v error -y -i {} {vf} {codec} -pix_fmt yuv420p -an {}",
            export.display(),
            out.display()
        ),
        Vec::new(),
    );
    let dims = sh(
        &format!(
            "ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=p=0 {}",
            out.display()
        ),
        Vec::new(),
    );
    let dims = String::from_utf8(dims).unwrap();
    let mut it = dims.trim().split(',').map(|v| v.parse::<u32>().unwrap());
    let (ow, oh) = (it.next().unwrap(), it.next().unwrap());
    let raw = sh(
        &format!(
            "ffmpeg -v error -i {} -f rawvideo -pix_fmt rgba -",
            out.display()
        ),
        Vec::new(),
    );
    let _ = std::fs::remove_dir_all(&dir);
    let size = (ow * oh * 4) as usize;
    (raw.chunks_exact(size).map(<[u8]>::to_vec).collect(), ow, oh)
}

fn probe(clip: &str) -> (u32, u32, f64) {
    let path = media_clip(clip).unwrap();
    let o = sh(
        &format!(
            "ffprobe -v error -select_streams v:0 -show_entries stream=width,height,r_frame_rate -of csv=p=0 {}",
            path.display()
        ),
        Vec::new(),
    );
    let s = String::from_utf8(o).unwrap();
    let v: Vec<&str> = s.trim().split(',').collect();
    let (n, d) = v[2].split_once('/').unwrap();
    (
        v[0].parse().unwrap(),
        v[1].parse().unwrap(),
        n.parse::<f64>().unwrap() / d.parse::<f64>().unwrap(),
    )
}

/// Runs the detector on `frames` at `fps`: (ranges, max score, ms per frame).
fn detect(frames: &[Vec<u8>], w: u32, h: u32, fps: f64) -> (Vec<[f64; 2]>, f32, f64, bool) {
    let t0 = Instant::now();
    let mut det = Detector::new();
    let trace = std::env::var_os("RETAKE_PROXY_TRACE").is_some();
    let mut line = String::new();
    for (i, f) in frames.iter().enumerate() {
        let ev = frame_evidence(f, w, h).unwrap();
        if trace {
            line.push_str(&format!(" {:.1}", ev.score()));
            if (i + 1) % (fps.round() as usize) == 0 {
                eprintln!("TRACE {:5.1} s:{line}", (i + 1) as f64 / fps);
                line.clear();
            }
        }
        det.push(i as f64 / fps, ev);
    }
    let d = det.finish();
    let ms = t0.elapsed().as_secs_f64() * 1000.0 / frames.len().max(1) as f64;
    (
        d.ranges.iter().map(|r| [r.start_s, r.end_s]).collect(),
        d.max_score,
        ms,
        d.ranges.iter().any(|r| r.payload == Some(P)),
    )
}

#[test]
#[ignore]
fn proxy_bench() {
    let spec = std::env::var("RETAKE_PROXY")
        .unwrap_or_else(|_| "clip-b.mp4:12:10.2:none,crop10,asym,half,crf35,cropHalf".into());
    let parts: Vec<&str> = spec.split(':').collect();
    let clip = parts[0];
    let read_s: f64 = parts[1].parse().unwrap();
    let mark_s: f64 = parts[2].parse().unwrap();
    let (w, h, fps) = probe(clip);
    let n = (read_s * fps).round() as usize;
    let marked_n = (mark_s * fps).round() as usize;
    let Some(mut frames) = clip_frames(clip, 0.0, n, w, h) else {
        return;
    };
    let mark = InvisibleMark::new(w, h, P);
    let mut psnr = f64::INFINITY;
    for f in frames.iter_mut().take(marked_n) {
        let host = f.clone();
        mark.apply(f).unwrap();
        psnr = psnr.min(psnr_rgb(&host, f));
    }
    eprintln!("{clip} {w}x{h} @{fps}: {n} frames, {marked_n} marked, min PSNR {psnr:.2} dB");
    let truth = [0.0, marked_n as f64 / fps];
    for a in parts[3].split(',') {
        let (g, gw, gh) = attacked(&frames, w, h, fps, a);
        let (ranges, max, ms, payload) = detect(&g, gw, gh, fps);
        let hit: f64 = ranges
            .iter()
            .map(|r| (r[1].min(truth[1]) - r[0].max(truth[0])).max(0.0))
            .sum();
        let all: f64 = ranges.iter().map(|r| r[1] - r[0]).sum();
        eprintln!(
            "PROXY {clip:<10} {a:<10} {gw}x{gh} found {:6.1} %  extra {:5.2} s  max {max:5.2}  {ms:6.1} ms/frame  payload {payload}  {ranges:.2?}",
            100.0 * hit / (truth[1] - truth[0]),
            all - hit,
        );
    }
}

#[test]
#[ignore]
fn proxy_null() {
    let mut worst = 0f32;
    for clip in [
        "clip-b.mp4",
        "clip-c.mp4",
        "clip-d.mp4",
        "clip-e.mpg",
        "clip-f.mp4",
    ] {
        let (w, h, fps) = probe(clip);
        // 20 s, or 9 s of the shorter clips (c: 10 s, d: 11.3 s).
        let Some(frames) = clip_frames(clip, 0.0, (20.0 * fps) as usize, w, h)
            .or_else(|| clip_frames(clip, 0.0, (9.0 * fps) as usize, w, h))
        else {
            continue;
        };
        for a in ["none", "crop10", "half", "crf35", "halfCrf35"] {
            if std::env::var("RETAKE_PROXY_NULL").is_ok_and(|c| !clip.starts_with(&c)) {
                break;
            }
            let (g, gw, gh) = attacked(&frames, w, h, fps, a);
            let (ranges, max, ms, _) = detect(&g, gw, gh, fps);
            worst = worst.max(max);
            eprintln!("NULL {clip:<10} {a:<10} {gw}x{gh} max {max:5.2} ranges {ranges:?} {ms:.1} ms/frame");
            assert!(ranges.is_empty());
        }
    }
    eprintln!("NULL worst {worst:.2}");
}

/// PSNR and the mark's luma RMS on flat (local 7×7 luma RMS < 2) and textured (> 8) pixels:
/// every 10th frame of the first 6 s of each clip at its own size (docs/watermark.md's table).
#[test]
#[ignore]
fn proxy_invisibility() {
    use super::invisible::local_rms;
    use super::sync::luma;
    use super::testutil::rms_where;
    for clip in ["clip-a.mp4", "clip-b.mp4", "clip-c.mp4", "clip-f.mp4"] {
        let (w, h, fps) = probe(clip);
        let n = (6.0 * fps) as usize;
        let Some(frames) = clip_frames(clip, 0.0, n, w, h) else {
            continue;
        };
        let mark = InvisibleMark::new(w, h, P);
        let (mut psnr_sum, mut psnr_min, mut k) = (0.0, f64::INFINITY, 0.0);
        let (mut flat, mut tex, mut all) = (0.0, 0.0, 0.0);
        for f in frames.iter().step_by(10) {
            let mut m = f.clone();
            mark.apply(&mut m).unwrap();
            let p = psnr_rgb(f, &m);
            psnr_sum += p;
            psnr_min = psnr_min.min(p);
            let rms = local_rms(&luma(f), w as usize, h as usize, 3);
            flat += rms_where(f, &m, |i| rms[i] < 2.0).powi(2);
            tex += rms_where(f, &m, |i| rms[i] > 8.0).powi(2);
            all += rms_where(f, &m, |_| true).powi(2);
            k += 1.0;
        }
        eprintln!(
            "INVIS {clip} {w}x{h}: PSNR mean {:.2} min {psnr_min:.2} dB, RMS flat {:.2} textured {:.2} all {:.2}",
            psnr_sum / k,
            (flat / k).sqrt(),
            (tex / k).sqrt(),
            (all / k).sqrt()
        );
    }
}

/// The look of the mark on a flat area: clip-c's wall (frame at 2 s, top-left 160 × 120)
/// unmarked, marked, and their difference ×16 around mid-grey, side by side at 200 %, as a
/// PPM in `RETAKE_CROP_OUT` (default: the temp folder). For the eye, not asserted.
#[test]
#[ignore = "writes an image to look at"]
fn proxy_flat_crop() {
    let clip = "clip-c.mp4";
    let (w, h, fps) = probe(clip);
    let Some(frames) = clip_frames(clip, 2.0, 1, w, h) else {
        return;
    };
    let Some(f) = frames.first() else {
        return;
    };
    let mut m = f.clone();
    InvisibleMark::new(w, h, P).apply(&mut m).unwrap();
    let _ = fps;
    let (cw, ch) = (160usize, 120usize);
    let at = |img: &[u8], x: usize, y: usize, c: usize| img[(y * w as usize + x) * 4 + c];
    let (ow, oh) = (cw * 2 * 3, ch * 2);
    let mut out = Vec::with_capacity(ow * oh * 3);
    for y in 0..oh {
        for panel in 0..3 {
            for x in 0..cw * 2 {
                let (sx, sy) = (x / 2, y / 2);
                for c in 0..3 {
                    let (a, b) = (at(f, sx, sy, c), at(&m, sx, sy, c));
                    out.push(match panel {
                        0 => a,
                        1 => b,
                        _ => (128 + (i32::from(b) - i32::from(a)) * 16).clamp(0, 255) as u8,
                    });
                }
            }
        }
    }
    let path = std::env::var_os("RETAKE_CROP_OUT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("flat-crop.ppm"));
    let mut file = format!("P6\n{ow} {oh}\n255\n").into_bytes();
    file.extend(out);
    std::fs::write(&path, file).unwrap();
    println!("wrote {}", path.display());
}
