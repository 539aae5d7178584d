//! Robustness of the invisible mark on real exports (issue 26): one-word insertions exported
//! with the real CLI, attacked with the ffmpeg CLI (crops, half scale, H.264 CRF 28/35, VP9,
//! brightness, contrast, frame-rate conversion, 3×3 blur, and pairs), then `retake verify
//! --json`: the share of the synthesized seconds (the provenance record's ranges) that verify
//! finds, printed as a table; and unmarked material (clips, their variants, noise and flat
//! colours) through verify: zero ranges, with the seconds tested and the highest score
//! against the threshold.
//!
//! `cargo test --test watermark_robustness` runs the sample (every single attack on clip-c and
//! clip-b, about 100 s of unmarked video); `-- --ignored` runs the full table (clips a, b, c,
//! f, single attacks and pairs, and more than 1,000 s of unmarked video) for `make bench`.
//! `RETAKE_BENCH_ATTACKS="CRF 35,+"` limits the table to the attacks whose names contain one
//! of the comma-separated parts (for re-measuring a few rows; unset: all of them).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// One export of a one-word insertion and its synthesized ranges.
struct Export {
    name: &'static str,
    out: PathBuf,
    truth: Vec<[f64; 2]>,
    fps: f64,
}

/// The one-word insertion made in each clip's automatic transcript.
fn edit(clip: &str) -> (&'static str, &'static str) {
    match clip {
        "clip-a" => ("the first time", "the very first time"),
        "clip-b" => ("a happy Diwali", "a very happy Diwali"),
        "clip-c" => ("tonight I want", "tonight I really want"),
        _ => ("Imagine the courage", "Imagine the great courage"),
    }
}

fn export(clip: &'static str, dir: &Path) -> Option<Export> {
    common::xdg_runtime();
    let project = common::annotated(&format!("{clip}.mp4"), dir)?;
    let text = common::media_text(&format!("{clip}.transcript.auto.txt"))?;
    let (from, to) = edit(clip);
    let edited = text.replacen(from, to, 1);
    assert_ne!(edited, text, "{clip}: the edit must apply");
    let t = dir.join(format!("{clip}-edit.txt"));
    std::fs::write(&t, edited).unwrap();
    let out = dir.join(format!("{clip}-insert.mp4"));
    let o = common::run(&mut common::render_cmd(&project, &t, &out));
    assert!(o.status.success(), "{clip}: {}", common::stderr(&o));
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.with_extension("provenance.json")).unwrap())
            .unwrap();
    let truth = pairs(&p["synthetic_ranges"]);
    assert!(
        !truth.is_empty(),
        "{clip}: the export has synthesized frames"
    );
    let fps = retake::engine::media::probe(&out).unwrap().fps;
    Some(Export {
        name: clip,
        out,
        truth,
        fps,
    })
}

fn pairs(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| [r[0].as_f64().unwrap(), r[1].as_f64().unwrap()])
        .collect()
}

/// An attack: a filter chain (`{fps}` is replaced by the target frame rate) and a codec.
struct Attack {
    name: &'static str,
    filter: &'static str,
    vp9: bool,
    crf: u32,
}

const fn attack(name: &'static str, filter: &'static str, vp9: bool, crf: u32) -> Attack {
    Attack {
        name,
        filter,
        vp9,
        crf,
    }
}

const CROP10: &str = "crop=trunc(iw*0.4)*2:trunc(ih*0.4)*2:trunc(iw*0.1):trunc(ih*0.1)";
const HALF: &str = "scale=trunc(iw/4)*2:trunc(ih/4)*2";

/// The single attacks (re-encoded with H.264 CRF 23 unless the attack is the codec).
const SINGLE: &[Attack] = &[
    attack("none (CRF 23)", "", false, 23),
    attack("crop 10 %/side", CROP10, false, 23),
    attack(
        "crop asym 2-13/10-0 %",
        "crop=trunc(iw*0.425)*2:trunc(ih*0.45)*2:trunc(iw*0.02):trunc(ih*0.1)",
        false,
        23,
    ),
    attack("scale 0.5", HALF, false, 23),
    attack("H.264 CRF 28", "", false, 28),
    attack("H.264 CRF 35", "", false, 35),
    attack("VP9 CRF 40", "", true, 40),
    attack("brightness +20 %", "eq=brightness=0.2", false, 23),
    attack("brightness -20 %", "eq=brightness=-0.2", false, 23),
    attack("contrast 0.8", "eq=contrast=0.8", false, 23),
    attack("contrast 1.2", "eq=contrast=1.2", false, 23),
    attack("fps conversion", "fps={fps}", false, 23),
    attack("3x3 blur", "boxblur=1:1", false, 23),
];

/// The pairs.
const PAIRS: &[Attack] = &[
    attack(
        "crop 10 % + scale 0.5",
        "crop=trunc(iw*0.4)*2:trunc(ih*0.4)*2:trunc(iw*0.1):trunc(ih*0.1),scale=trunc(iw/4)*2:trunc(ih/4)*2",
        false,
        23,
    ),
    attack("scale 0.5 + CRF 35", HALF, false, 35),
    attack("brightness +20 % + VP9", "eq=brightness=0.2", true, 40),
];

/// Applies `a` to `src` into `dir`, optionally cutting `[from, to)` seconds out first (the
/// output then starts at `from`). Frame-rate conversion: 30 → 25 fps, 25 → 20 fps.
fn apply(a: &Attack, src: &Path, fps: f64, dir: &Path, cut: Option<(f64, f64)>) -> PathBuf {
    let slug: String = a
        .name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let stem = src.file_stem().unwrap().to_string_lossy();
    let out = dir.join(format!(
        "{stem}-{slug}.{}",
        if a.vp9 { "webm" } else { "mp4" }
    ));
    let target = if fps > 27.0 { "25" } else { "20" };
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-y"]);
    if let Some((from, to)) = cut {
        cmd.args([
            "-ss",
            &format!("{from:.3}"),
            "-t",
            &format!("{:.3}", to - from),
        ]);
    }
    cmd.arg("-i").arg(src);
    if !a.filter.is_empty() {
        cmd.args(["-vf", &a.filter.replace("{fps}", target)]);
    }
    if a.vp9 {
        // -cpu-used 4 -row-mt 1 for speed on 2 cores (coarser than the default at the same CRF).
        cmd.args([
            "-c:v",
            "libvpx-vp9",
            "-crf",
            &a.crf.to_string(),
            "-b:v",
            "0",
            "-cpu-used",
            "4",
            "-row-mt",
            "1",
        ]);
    } else {
        // The bench re-encodes whole files with -preset veryfast (what a platform's transcoder
        // would use, 3-4× faster here); the sample's short cuts use x264's default (medium).
        let preset = if cut.is_some() { "medium" } else { "veryfast" };
        cmd.args([
            "-c:v",
            "libx264",
            "-preset",
            preset,
            "-crf",
            &a.crf.to_string(),
        ]);
    }
    cmd.args(["-pix_fmt", "yuv420p", "-an"]).arg(&out);
    let o = cmd.output().expect("ffmpeg");
    assert!(
        o.status.success(),
        "{}: {}",
        a.name,
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// What `retake verify --json` says about a file.
struct Verdict {
    ranges: Vec<[f64; 2]>,
    max_score: f64,
    threshold: f64,
    seconds: f64,
    payload: bool,
}

fn verify(path: &Path, fps: f64) -> Verdict {
    let o = common::run(common::retake().arg("verify").arg(path).arg("--json"));
    assert!(
        o.status.success(),
        "verify {}: {}",
        path.display(),
        common::stderr(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    Verdict {
        ranges: pairs(&v["synthetic_ranges"]),
        max_score: v["max_score"].as_f64().unwrap(),
        threshold: v["threshold"].as_f64().unwrap(),
        seconds: v["frames_checked"].as_f64().unwrap() / fps,
        payload: !v["payload"].is_null(),
    }
}

/// Seconds of `truth` covered by `found`, and the total.
fn covered(truth: &[[f64; 2]], found: &[[f64; 2]]) -> (f64, f64) {
    let total: f64 = truth.iter().map(|r| r[1] - r[0]).sum();
    let mut hit = 0.0;
    for t in truth {
        for f in found {
            hit += (t[1].min(f[1]) - t[0].max(f[0])).max(0.0);
        }
    }
    (hit, total)
}

/// One row of the table: attack × export → share of synthesized seconds found.
struct Row {
    attack: &'static str,
    clip: &'static str,
    share: f64,
    found_s: f64,
    truth_s: f64,
    extra_s: f64,
}

/// Seconds of the first synthesized range the sample attacks, and the margin around a cut.
const SAMPLE_S: f64 = 4.0;
const MARGIN_S: f64 = 2.0;

/// Runs `attacks` on `e`; with `window = Some(s)`, only the first `s` seconds of the first
/// synthesized range ± [`MARGIN_S`] are attacked and verified (the sample: [`SAMPLE_S`]), with `None`
/// the whole file.
/// Whether the attack named `name` is in `RETAKE_BENCH_ATTACKS` (all are when it is unset).
fn selected(name: &str) -> bool {
    std::env::var("RETAKE_BENCH_ATTACKS").map_or(true, |parts| {
        parts
            .split(',')
            .any(|p| !p.trim().is_empty() && name.contains(p.trim()))
    })
}

fn run_attacks(e: &Export, attacks: &[Attack], dir: &Path, window: Option<f64>) -> Vec<Row> {
    let cut = window.map(|max_s| {
        let from = (e.truth[0][0] - MARGIN_S).max(0.0);
        (from, e.truth[0][1].min(e.truth[0][0] + max_s) + MARGIN_S)
    });
    // The synthesized seconds inside the (cut) file, on its own clock.
    let (offset, end) = cut.unwrap_or((0.0, f64::INFINITY));
    let truth: Vec<[f64; 2]> = e
        .truth
        .iter()
        .filter(|r| r[0] < end && r[1] > offset)
        .map(|r| [r[0].max(offset) - offset, r[1].min(end) - offset])
        .collect();
    let mut rows = Vec::new();
    for a in attacks.iter().filter(|a| selected(a.name)) {
        let t0 = Instant::now();
        let file = apply(a, &e.out, e.fps, dir, cut);
        let fps = retake::engine::media::probe(&file).unwrap().fps;
        let v = verify(&file, fps);
        let (hit, total) = covered(&truth, &v.ranges);
        let found: f64 = v.ranges.iter().map(|r| r[1] - r[0]).sum();
        eprintln!(
            "  {:<24} {:<7} {:6.1} % of {:5.2} s  (ranges {:?}, max score {:.1}, payload {}, {:.1} s)",
            a.name,
            e.name,
            100.0 * hit / total,
            total,
            v.ranges,
            v.max_score,
            if v.payload { "decoded" } else { "not decoded" },
            t0.elapsed().as_secs_f64()
        );
        rows.push(Row {
            attack: a.name,
            clip: e.name,
            share: hit / total,
            found_s: hit,
            truth_s: total,
            extra_s: (found - hit).max(0.0),
        });
    }
    rows
}

fn print_table(rows: &[Row], clips: &[&str]) {
    let mut attacks: Vec<&str> = Vec::new();
    for r in rows {
        if !attacks.contains(&r.attack) {
            attacks.push(r.attack);
        }
    }
    let mut s = format!("\n{:<24}", "share of synthesized s found");
    for c in clips {
        s.push_str(&format!(" {c:>8}"));
    }
    s.push('\n');
    for a in &attacks {
        s.push_str(&format!("{a:<24}"));
        for c in clips {
            match rows.iter().find(|r| r.attack == *a && r.clip == *c) {
                Some(r) => s.push_str(&format!(" {:>7.1}%", 100.0 * r.share)),
                None => s.push_str(&format!(" {:>8}", "-")),
            }
        }
        s.push('\n');
    }
    let truth: f64 = rows.iter().map(|r| r.truth_s).sum();
    let found: f64 = rows.iter().map(|r| r.found_s).sum();
    let extra: f64 = rows.iter().map(|r| r.extra_s).sum();
    s.push_str(&format!(
        "all: {found:.1} of {truth:.1} synthesized s found; {extra:.1} s reported outside them\n"
    ));
    eprintln!("{s}");
}

/// Unmarked files: noise and flat colours made with ffmpeg (`secs` each).
fn generated(dir: &Path, secs: u32) -> Vec<(String, PathBuf)> {
    let mut out = Vec::new();
    for (name, src) in [
        (
            "noise",
            "nullsrc=s=512x512:r=25,geq=lum='random(1)*255':cb=128:cr=128",
        ),
        ("flat grey", "color=c=0x808080:s=512x512:r=25"),
        ("flat white", "color=c=0xf0f0f0:s=640x360:r=30"),
    ] {
        let p = dir.join(format!("{}.mp4", name.replace(' ', "-")));
        common::ffmpeg(&[
            "-f",
            "lavfi",
            "-i",
            src,
            "-t",
            &secs.to_string(),
            "-c:v",
            "libx264",
            "-crf",
            "18",
            "-pix_fmt",
            "yuv420p",
            p.to_str().unwrap(),
        ]);
        out.push((name.to_string(), p));
    }
    out
}

/// Verifies every unmarked file: none may have a range. Returns (seconds, max score,
/// threshold).
fn false_positives(files: &[(String, PathBuf)]) -> (f64, f64, f64) {
    let (mut seconds, mut max, mut threshold) = (0.0, f64::NEG_INFINITY, 0.0);
    for (name, f) in files {
        let fps = retake::engine::media::probe(f).unwrap().fps;
        let v = verify(f, fps);
        eprintln!(
            "  unmarked {name:<28} {:6.1} s  max score {:5.2}",
            v.seconds, v.max_score
        );
        assert!(
            v.ranges.is_empty(),
            "false positive in {name}: {:?}",
            v.ranges
        );
        seconds += v.seconds;
        max = max.max(v.max_score);
        threshold = v.threshold;
    }
    eprintln!(
        "false positives: 0 in {seconds:.1} s of unmarked video; highest score {max:.2} vs threshold {threshold:.2}"
    );
    (seconds, max, threshold)
}

/// Unmarked variants of a clip: the clip itself and `variants` of it.
fn unmarked_variants(clip: &str, dir: &Path, variants: &[&Attack]) -> Vec<(String, PathBuf)> {
    let Some(src) = common::clip(clip) else {
        return Vec::new();
    };
    let fps = retake::engine::media::probe(&src).unwrap().fps;
    let mut out = vec![(clip.to_string(), src.clone())];
    for a in variants {
        out.push((format!("{clip} {}", a.name), apply(a, &src, fps, dir, None)));
    }
    out
}

/// The sample for `make test`: every single attack once on clip-c and clip-b (the
/// synthesized ranges ± 2 s), each must find at least the share measured when the mark was
/// made (a regression floor; the goal is 99 %, see docs/watermark.md).
#[test]
fn sample_single_attacks_on_clip_c_and_clip_b() {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let mut rows = Vec::new();
    for clip in ["clip-c", "clip-b"] {
        let Some(e) = export(clip, dir.path()) else {
            return;
        };
        eprintln!("{clip}: synthesized {:?}", e.truth);
        rows.extend(run_attacks(&e, SINGLE, dir.path(), Some(SAMPLE_S)));
    }
    print_table(&rows, &["clip-c", "clip-b"]);
    eprintln!("sample took {:.0} s", t0.elapsed().as_secs_f64());
    for r in &rows {
        assert!(
            r.share >= floor(r.attack, r.clip),
            "{} on {}: {:.1} % found",
            r.attack,
            r.clip,
            100.0 * r.share
        );
    }
}

/// The least share of synthesized seconds the sample must find per attack and clip: the goal
/// (99 %) wherever the mark reached it when it was made; clip-b (256²) after H.264 CRF 35 is
/// below it (docs/watermark.md) and only reported.
fn floor(attack: &str, clip: &str) -> f64 {
    match (attack, clip) {
        ("H.264 CRF 35", "clip-b") => 0.0,
        _ => 0.99,
    }
}

/// About 100 s of unmarked video through verify: no range, highest score below threshold.
#[test]
fn sample_false_positives() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = unmarked_variants("clip-b.mp4", dir.path(), &[&SINGLE[1]]);
    files.extend(unmarked_variants("clip-c.mp4", dir.path(), &[&SINGLE[3]]));
    files.extend(unmarked_variants("clip-d.mp4", dir.path(), &[]));
    if files.is_empty() {
        return;
    }
    files.extend(generated(dir.path(), 3));
    let (seconds, max, threshold) = false_positives(&files);
    assert!(seconds >= 95.0, "only {seconds:.1} s tested");
    assert!(max < threshold);
}

/// The full table for `make bench`, one clip per test (they run in parallel): every single
/// attack and the pairs, clip-b's half scale (128²) included; on the whole export for clips b
/// and c, on the synthesized range ± 2 s for the long (f) and large (a, 1080×1920) ones.
fn bench_clip(clip: &'static str, window: Option<f64>) {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let Some(e) = export(clip, dir.path()) else {
        return;
    };
    eprintln!("{clip}: synthesized {:?}", e.truth);
    let mut rows = run_attacks(&e, SINGLE, dir.path(), window);
    rows.extend(run_attacks(&e, PAIRS, dir.path(), window));
    print_table(&rows, &[clip]);
    let low = |set: &[Attack]| {
        rows.iter()
            .filter(|r| set.iter().any(|a| a.name == r.attack))
            .map(|r| r.share)
            .fold(1.0, f64::min)
    };
    eprintln!(
        "{clip}: lowest share: single attacks {:.1} % (goal 99 %), pairs {:.1} % (goal 95 %); {:.0} s",
        100.0 * low(SINGLE),
        100.0 * low(PAIRS),
        t0.elapsed().as_secs_f64()
    );
    if let Some(none) = rows.iter().find(|r| r.attack == SINGLE[0].name) {
        assert!(
            none.share >= 0.99,
            "{clip}: {:.1} % without attack",
            100.0 * none.share
        );
    }
}

#[test]
#[ignore]
fn bench_table_clip_a() {
    bench_clip("clip-a", Some(f64::INFINITY));
}

#[test]
#[ignore]
fn bench_table_clip_b() {
    bench_clip("clip-b", None);
}

#[test]
#[ignore]
fn bench_table_clip_c() {
    bench_clip("clip-c", None);
}

#[test]
#[ignore]
fn bench_table_clip_f() {
    bench_clip("clip-f", Some(f64::INFINITY));
}

/// More than 1,000 s of unmarked video for `make bench`: clips b to f with six variants each,
/// clip-a and its half scale, and generated noise and flat colours; no range, highest score
/// below the threshold.
#[test]
#[ignore]
fn bench_false_positives() {
    let dir = tempfile::tempdir().unwrap();
    let variants: Vec<&Attack> = [1, 3, 5, 7, 10, 12].iter().map(|&i| &SINGLE[i]).collect();
    let mut files = unmarked_variants("clip-a.mp4", dir.path(), &[&SINGLE[3]]);
    for clip in [
        "clip-b.mp4",
        "clip-c.mp4",
        "clip-d.mp4",
        "clip-e.mpg",
        "clip-f.mp4",
    ] {
        files.extend(unmarked_variants(clip, dir.path(), &variants));
    }
    if files.is_empty() {
        return;
    }
    files.extend(generated(dir.path(), 30));
    let (seconds, max, threshold) = false_positives(&files);
    assert!(seconds >= 1000.0, "only {seconds:.1} s tested");
    assert!(max < threshold);
}
