//! Test helpers for the watermark module: PSNR, synthetic frames, and reading frames of the
//! real clips through the `ffmpeg` CLI (tests skip with a message when media or ffmpeg are
//! missing).
//!
//! Must not be compiled outside tests, and must not write anywhere but pipes.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use super::prng::SplitMix64;

/// PSNR over R, G and B of two RGBA8 buffers (infinite when equal).
pub(crate) fn psnr_rgb(a: &[u8], b: &[u8]) -> f64 {
    let mut se = 0f64;
    let mut n = 0usize;
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for c in 0..3 {
            se += (f64::from(pa[c]) - f64::from(pb[c])).powi(2);
            n += 1;
        }
    }
    if se == 0.0 {
        return f64::INFINITY;
    }
    10.0 * (255.0f64.powi(2) / (se / n as f64)).log10()
}

/// A textured synthetic frame: smooth gradients, a few hard-edged shapes, mild noise.
pub(crate) fn synthetic_frame(w: u32, h: u32, seed: u64) -> Vec<u8> {
    let mut rng = SplitMix64::new(seed);
    let (fx, fy) = (rng.unit() * 6.0 + 1.0, rng.unit() * 6.0 + 1.0);
    let mut out = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (f64::from(x) / f64::from(w), f64::from(y) / f64::from(h));
            let mut l = 110.0 + 60.0 * (fx * u + 0.3 * v).sin() * (fy * v).cos();
            if ((u - 0.5).powi(2) + (v - 0.4).powi(2)).sqrt() < 0.2 {
                l += 50.0;
            }
            if (u * 13.0).fract() < 0.1 && v > 0.7 {
                l -= 40.0;
            }
            l += rng.gaussian() * 3.0;
            let l = l.clamp(0.0, 255.0);
            out.extend_from_slice(&[(l * 1.05).min(255.0) as u8, l as u8, (l * 0.9) as u8, 255]);
        }
    }
    out
}

/// The media folder: `$RETAKE_MEDIA`, else `/work/shared/media`, if it has the clip.
pub(crate) fn media_clip(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("RETAKE_MEDIA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/media"));
    let path = dir.join(name);
    path.is_file().then_some(path)
}

pub(crate) fn have_ffmpeg() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// `count` RGBA frames of `clip` starting at `start_s`, scaled to `w`×`h`; `None` (with a
/// printed reason) when the clip or ffmpeg is missing.
pub(crate) fn clip_frames(
    name: &str,
    start_s: f64,
    count: usize,
    w: u32,
    h: u32,
) -> Option<Vec<Vec<u8>>> {
    let Some(path) = media_clip(name) else {
        eprintln!("skipping: {name} not found (set RETAKE_MEDIA)");
        return None;
    };
    if !have_ffmpeg() {
        eprintln!("skipping: ffmpeg not found");
        return None;
    }
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-ss", &format!("{start_s}"), "-i"])
        .arg(&path)
        .args([
            "-frames:v",
            &count.to_string(),
            "-vf",
            &format!("scale={w}:{h}:flags=area"),
        ])
        .args(["-f", "rawvideo", "-pix_fmt", "rgba", "-"])
        .output()
        .ok()?;
    let size = (w * h * 4) as usize;
    let frames: Vec<Vec<u8>> = out.stdout.chunks_exact(size).map(<[u8]>::to_vec).collect();
    (frames.len() == count).then_some(frames)
}

/// Round trip of RGBA frames through H.264 at `crf` (yuv420p), optionally rescaled to
/// `out_w`×`out_h` before encoding; decoded back to RGBA.
pub(crate) fn h264_round_trip(
    frames: &[Vec<u8>],
    w: u32,
    h: u32,
    crf: u32,
    out_w: u32,
    out_h: u32,
) -> Option<Vec<Vec<u8>>> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ffmpeg -v error -f rawvideo -pix_fmt rgba -s {w}x{h} -r 25 -i - \
             -vf scale={out_w}:{out_h}:flags=bicubic -c:v libx264 -preset veryfast -crf {crf} \
             -pix_fmt yuv420p -f h264 - | ffmpeg -v error -f h264 -i - -f rawvideo -pix_fmt rgba -"
        ))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .ok()?;
    let mut stdin = child.stdin.take()?;
    let data: Vec<u8> = frames.concat();
    let writer = std::thread::spawn(move || stdin.write_all(&data));
    let mut decoded = Vec::new();
    child.stdout.take()?.read_to_end(&mut decoded).ok()?;
    writer.join().ok()?.ok()?;
    child.wait().ok()?;
    let size = (out_w * out_h * 4) as usize;
    let out: Vec<Vec<u8>> = decoded.chunks_exact(size).map(<[u8]>::to_vec).collect();
    (out.len() == frames.len()).then_some(out)
}

/// The `cw`×`ch` window at (`x0`, `y0`) of an RGBA frame of width `w`.
pub(crate) fn crop(rgba: &[u8], w: u32, x0: u32, y0: u32, cw: u32, ch: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity((cw * ch * 4) as usize);
    for y in y0..y0 + ch {
        let start = ((y * w + x0) * 4) as usize;
        out.extend_from_slice(&rgba[start..start + (cw * 4) as usize]);
    }
    out
}

/// 2×2 box downscale of an RGBA frame (odd last row/column dropped).
pub(crate) fn half(rgba: &[u8], w: u32, h: u32) -> Vec<u8> {
    let (w, h) = (w as usize, h as usize);
    let mut out = Vec::with_capacity(w * h);
    for y in (0..h - 1).step_by(2) {
        for x in (0..w - 1).step_by(2) {
            for c in 0..4 {
                let at = |xx: usize, yy: usize| u32::from(rgba[(yy * w + xx) * 4 + c]);
                let s = at(x, y) + at(x + 1, y) + at(x, y + 1) + at(x + 1, y + 1);
                out.push(((s + 2) / 4) as u8);
            }
        }
    }
    out
}

/// `v → (v - 128)·contrast + 128 + offset` on R, G and B, clamped.
pub(crate) fn levels(rgba: &[u8], contrast: f32, offset: f32) -> Vec<u8> {
    rgba.chunks_exact(4)
        .flat_map(|p| {
            let f = |v: u8| {
                ((f32::from(v) - 128.0) * contrast + 128.0 + offset)
                    .round()
                    .clamp(0.0, 255.0) as u8
            };
            [f(p[0]), f(p[1]), f(p[2]), p[3]]
        })
        .collect()
}

/// 3×3 box blur (edges clamped).
pub(crate) fn blur3(rgba: &[u8], w: u32, h: u32) -> Vec<u8> {
    let (w, h) = (w as i64, h as i64);
    let mut out = rgba.to_vec();
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut s = 0u32;
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (xx, yy) = ((x + dx).clamp(0, w - 1), (y + dy).clamp(0, h - 1));
                        s += u32::from(rgba[((yy * w + xx) * 4 + c) as usize]);
                    }
                }
                out[((y * w + x) * 4 + c) as usize] = ((s + 4) / 9) as u8;
            }
        }
    }
    out
}

/// Adds ±`amp` pseudo-random noise to R, G and B (a frame's sensor noise).
pub(crate) fn jitter(rgba: &mut [u8], seed: u64, amp: u8) {
    let mut rng = SplitMix64::new(seed);
    for p in rgba.chunks_exact_mut(4) {
        let d = rng.below(2 * usize::from(amp) + 1) as i16 - i16::from(amp);
        for c in &mut p[..3] {
            *c = (i16::from(*c) + d).clamp(0, 255) as u8;
        }
    }
}

/// Mean squared luma offset between two RGBA frames over the pixels where `select` holds.
pub(crate) fn rms_where(a: &[u8], b: &[u8], select: impl Fn(usize) -> bool) -> f64 {
    let (mut s, mut n) = (0f64, 0f64);
    for (i, (pa, pb)) in a.chunks_exact(4).zip(b.chunks_exact(4)).enumerate() {
        if select(i) {
            let d = f64::from(pb[1]) - f64::from(pa[1]);
            s += d * d;
            n += 1.0;
        }
    }
    (s / n.max(1.0)).sqrt()
}
