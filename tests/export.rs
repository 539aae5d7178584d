//! Acceptance (issue 8) on clip-a: `retake --render` of four edits gives valid MP4s whose
//! duration is the plan's, with audio; `retake verify` finds the synthesized ranges (± 0.5 s)
//! in the file and after a half-scale CRF 28 re-encode, and nothing in the original clips or
//! their re-encodes; no export without consent; no CLI option removes the label or the mark;
//! outside the mask the composite is the background exactly; reenact reports its RMSE.
//! Strips of frames around each edit are written to `$RETAKE_EXPORT_STRIPS` when set.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use retake::engine::compose::{FaceRig, FrameComposer, FrameRequest, RendererKind};
use retake::engine::media::{probe, RgbaConverter, VideoReader};
use retake::engine::project::Project;
use retake::gpu::GpuContext;

const CONSENT: &str = "test: the speaker of clip-a, internal test only";

struct Fixture {
    dir: PathBuf,
    project: PathBuf,
    text: String,
}

fn fixture() -> Option<&'static Fixture> {
    static F: OnceLock<Option<Fixture>> = OnceLock::new();
    F.get_or_init(|| {
        let text = common::media_text("clip-a.transcript.auto.txt")?;
        let dir = tempfile::tempdir().unwrap().keep();
        let project = common::annotated("clip-a.mp4", &dir)?;
        Some(Fixture { dir, project, text })
    })
    .as_ref()
}

fn xdg() {
    let d = std::env::temp_dir().join("retake-xdg");
    let _ = std::fs::create_dir_all(&d);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
    }
    std::env::set_var("XDG_RUNTIME_DIR", d);
}

/// Render `edited` to `name.mp4`; returns the output and the CLI's stderr.
fn render(
    f: &Fixture,
    name: &str,
    edited: &str,
    extra: &[&str],
) -> (PathBuf, std::process::Output) {
    xdg();
    let t = f.dir.join(format!("{name}.txt"));
    std::fs::write(&t, edited).unwrap();
    let out = f.dir.join(format!("{name}.mp4"));
    let o = common::run(
        common::retake()
            .args(["--render", "--project"])
            .arg(&f.project)
            .arg("--transcript")
            .arg(&t)
            .arg("--out")
            .arg(&out)
            .args(extra),
    );
    (out, o)
}

fn verify(path: &Path) -> serde_json::Value {
    let o = common::run(common::retake().arg("verify").arg(path).arg("--json"));
    assert!(
        o.status.success(),
        "verify {}: {}",
        path.display(),
        common::stderr(&o)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn ranges(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v["synthetic_ranges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| [r[0].as_f64().unwrap(), r[1].as_f64().unwrap()])
        .collect()
}

fn provenance_ranges(out: &Path) -> Vec<[f64; 2]> {
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.with_extension("provenance.json")).unwrap())
            .unwrap();
    assert_eq!(p["consent"], CONSENT);
    assert_eq!(p["format"], "retake-provenance/1");
    p["synthetic_ranges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| [r[0].as_f64().unwrap(), r[1].as_f64().unwrap()])
        .collect()
}

/// Seconds of `truth` covered by `found`.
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

fn attack(src: &Path, out: &Path) {
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(src)
        .args([
            "-vf",
            "scale=iw/2:ih/2",
            "-c:v",
            "libx264",
            "-crf",
            "28",
            "-c:a",
            "copy",
        ])
        .arg(out)
        .output()
        .expect("ffmpeg");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn strip(out: &Path, times: &[f64], name: &str) {
    let Some(dir) = std::env::var_os("RETAKE_EXPORT_STRIPS") else {
        return;
    };
    let dir = PathBuf::from(dir);
    std::fs::create_dir_all(&dir).unwrap();
    let inputs: Vec<String> = times.iter().map(|t| format!("{t:.3}")).collect();
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-y"]);
    for t in &inputs {
        cmd.args(["-ss", t, "-i"]).arg(out);
    }
    let n = inputs.len();
    let mut filter = String::new();
    for i in 0..n {
        filter.push_str(&format!(
            "[{i}:v]trim=end_frame=1,crop=560:640:260:480,scale=280:320[v{i}];"
        ));
    }
    for i in 0..n {
        filter.push_str(&format!("[v{i}]"));
    }
    filter.push_str(&format!("hstack=inputs={n}"));
    let o = cmd
        .args(["-filter_complex", &filter, "-frames:v", "1"])
        .arg(dir.join(format!("{name}.png")))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn check_edit(name: &str, edited: impl Fn(&str) -> String) {
    let Some(f) = fixture() else { return };
    let (out, o) = render(f, name, &edited(&f.text), &["--consent", CONSENT]);
    assert!(o.status.success(), "{name}: {}", common::stderr(&o));
    eprintln!(
        "{name}: {}",
        common::stderr(&o).lines().last().unwrap_or("")
    );
    let info = probe(&out).unwrap();
    // Duration equals the plan's: the plan's frame count is what the CLI reports.
    let plan = Command::new(env!("CARGO_BIN_EXE_retake"))
        .arg("plan")
        .arg(&f.project)
        .arg("--transcript")
        .arg(f.dir.join(format!("{name}.txt")))
        .arg("--json")
        .output()
        .unwrap();
    assert!(plan.status.success(), "{}", common::stderr(&plan));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    let plan_frames = plan["frames"]
        .as_u64()
        .or_else(|| plan["frames"].as_array().map(|a| a.len() as u64));
    let n = plan_frames.expect("plan has frames");
    assert_eq!(u64::from(info.frames), n, "{name}: frames vs plan");
    let audio = info.audio.as_ref().expect("audio track");
    let a_dur = audio.duration_s;
    assert!(
        (a_dur - info.video_duration_s).abs() < 0.05,
        "{name}: audio {a_dur:.3} s vs video {:.3} s",
        info.video_duration_s
    );
    let truth = provenance_ranges(&out);
    assert!(!truth.is_empty());
    let found = ranges(&verify(&out));
    for t in &truth {
        assert!(
            found
                .iter()
                .any(|f| (f[0] - t[0]).abs() <= 0.5 && (f[1] - t[1]).abs() <= 0.5),
            "{name}: range {t:?} not found (±0.5 s) in {found:?}"
        );
    }
    let attacked = f.dir.join(format!("{name}-attacked.mp4"));
    attack(&out, &attacked);
    let found = ranges(&verify(&attacked));
    let (hit, total) = covered(&truth, &found);
    eprintln!("{name}: after half-scale CRF 28, {hit:.2} of {total:.2} synthesized seconds found");
    assert!(
        hit >= 0.99 * total,
        "{name}: {hit:.2} of {total:.2} s after the attack"
    );
    let t0 = truth[0][0];
    let t1 = truth[truth.len() - 1][1];
    strip(
        &out,
        &[
            t0 - 0.2,
            t0 - 0.033,
            t0 + 0.034,
            t0 + 0.2,
            (t0 + t1) / 2.0,
            t1 - 0.05,
            t1 + 0.034,
            t1 + 0.2,
        ],
        name,
    );
}

#[test]
fn a_two_words_deleted() {
    check_edit("a-delete", |t| {
        t.replacen("Also, ", "", 1)
            .replacen(" other city", " city", 1)
    });
}

#[test]
fn b_phrase_moved() {
    check_edit("b-move", |t| {
        let phrase = " We've never been to Disneyland in any other city.";
        let rest = t.replacen(phrase, "", 1);
        rest.replacen(" It's a speed", &format!("{phrase} It's a speed"), 1)
    });
}

#[test]
fn c_one_word_inserted() {
    check_edit("c-insert", |t| {
        t.replacen("the first time", "the very first time", 1)
    });
}

#[test]
fn d_new_sentence() {
    check_edit("d-sentence", |t| {
        t.replacen("both of us.", "both of us. It was great fun.", 1)
    });
}

#[test]
fn no_option_exports_an_edit_without_consent_label_or_mark() {
    let Some(f) = fixture() else { return };
    let edited = f.text.replacen("the first time", "the very first time", 1);
    let (out, o) = render(f, "no-consent", &edited, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        common::stderr(&o).contains("consent"),
        "{}",
        common::stderr(&o)
    );
    assert!(!out.exists());
    let (out, o) = render(f, "blank-consent", &edited, &["--consent", "  "]);
    assert_eq!(o.status.code(), Some(1), "{}", common::stderr(&o));
    assert!(!out.exists());
    // Options that try to hide the watermark are refused by the parser or raised to the minimum.
    for flag in [
        "--no-watermark",
        "--watermark=off",
        "--no-label",
        "--invisible=off",
    ] {
        let (_, o) = render(f, "flag", &edited, &["--consent", CONSENT, flag]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{flag} was accepted: {}",
            common::stderr(&o)
        );
    }
    let (out, o) = render(
        f,
        "tiny-label",
        &edited,
        &[
            "--consent",
            CONSENT,
            "--label-size",
            "0",
            "--label-opacity",
            "0",
            "--label-corner",
            "top-left",
        ],
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v = verify(&out);
    assert_eq!(v["watermarked"], true);
    assert_eq!(v["metadata"]["synthetic_tag"], true);
    // The label is drawn: in a synthesized frame the top-left corner box differs from the source.
    let truth = provenance_ranges(&out);
    let t = (truth[0][0] + truth[0][1]) / 2.0;
    let fps = 30.0;
    let out_frame = rgba_at(&out, (t * fps) as u32);
    let (w, h) = (out_frame.0, out_frame.1);
    let label_h = (0.03 * h as f64) as u32;
    let src = rgba_at(&common::clip("clip-a.mp4").unwrap(), 0);
    let mut changed = 0;
    for y in 0..label_h * 2 {
        for x in 0..w / 3 {
            let i = ((y * w + x) * 4) as usize;
            let d: i32 = (0..3)
                .map(|k| (out_frame.2[i + k] as i32 - src.2[i + k] as i32).abs())
                .sum();
            if d > 60 {
                changed += 1;
            }
        }
    }
    assert!(
        changed > (label_h * label_h) as usize,
        "label not visible: {changed} pixels changed"
    );
}

fn rgba_at(path: &Path, i: u32) -> (u32, u32, Vec<u8>) {
    let mut r = VideoReader::open(path).unwrap();
    let f = r.frame_at(i).unwrap();
    let img = RgbaConverter::default().convert(&f, u32::MAX).unwrap();
    (img.width, img.height, img.pixels)
}

#[test]
fn original_clips_and_their_reencodes_carry_no_mark() {
    let dir = tempfile::tempdir().unwrap();
    for name in common::ALL_CLIPS {
        let Some(src) = common::clip(name) else {
            return;
        };
        let v = verify(&src);
        assert_eq!(v["watermarked"], false, "{name}: false positive {v}");
        let re = dir.path().join(format!("{name}.mp4"));
        attack(&src, &re);
        let v = verify(&re);
        assert_eq!(
            v["watermarked"], false,
            "{name} re-encoded: false positive {v}"
        );
        eprintln!(
            "{name}: max score {} (threshold {})",
            v["max_score"], v["threshold"]
        );
    }
}

#[test]
fn composite_keeps_every_pixel_outside_the_mask_and_reenact_reports_rmse() {
    let Some(f) = fixture() else { return };
    xdg();
    let project = Project::open(&f.project).unwrap();
    let rig = FaceRig::load(&f.project).unwrap();
    let gpu = GpuContext::headless().unwrap();
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let mut reader = VideoReader::open(project.source_path()).unwrap();
    let mut conv = RgbaConverter::default();
    let i = 200u32;
    let bg = conv
        .convert(&reader.frame_at(i).unwrap(), u32::MAX)
        .unwrap();
    let expression = rig.params.smoothed[i as usize].expression.clone();
    let mut composer = FrameComposer::new(&gpu, RendererKind::Composite, w, h).unwrap();
    let req = FrameRequest {
        background: i,
        background_rgba: &bg.pixels,
        expression: &expression,
        donor: None,
    };
    let out = composer
        .render(&rig, &req)
        .unwrap()
        .expect("a face at frame 200")
        .to_vec();
    let mask = composer.mask(&rig, &req).unwrap().unwrap();
    let (mut inside, mut changed_inside) = (0, 0);
    for p in 0..(w * h) as usize {
        let same = out[p * 4..p * 4 + 4] == bg.pixels[p * 4..p * 4 + 4];
        if mask[p] == 0 {
            assert!(same, "pixel {p} outside the mask changed");
        } else {
            inside += 1;
            changed_inside += usize::from(!same);
        }
    }
    assert!(inside > 10_000, "mask of {inside} pixels");
    assert!(
        changed_inside > inside / 2,
        "{changed_inside} of {inside} mask pixels re-rendered"
    );
    // Reenact a second of frames with both renderers; report the errors.
    for renderer in ["composite", "transfer"] {
        let o = common::run(common::retake().arg("reenact").arg(&f.project).args([
            "--renderer",
            renderer,
            "--frames",
            "150..180",
            "--json",
        ]));
        assert!(o.status.success(), "{}", common::stderr(&o));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        eprintln!("reenact {renderer}: {r}");
        assert_eq!(r["frames_rendered"], 30);
        let (mask, full) = (
            r["rmse_mask"].as_f64().unwrap(),
            r["rmse_full"].as_f64().unwrap(),
        );
        assert!(mask > 0.0 && mask < 0.2 && full < mask, "{renderer}: {r}");
    }
}

/// Benchmark (issue 8, acceptance 5): per-frame render time of `composite` and `transfer` at
/// clip-a's 1080x1920 on this machine's device (lavapipe without a GPU), and (c) end to end.
/// `cargo test --release --test export -- --ignored --nocapture` (part of `make bench`).
#[test]
#[ignore]
fn bench_render_speed_and_end_to_end() {
    let Some(f) = fixture() else { return };
    xdg();
    for renderer in ["composite", "transfer"] {
        let o = common::run(common::retake().arg("reenact").arg(&f.project).args([
            "--renderer",
            renderer,
            "--frames",
            "0..300",
            "--json",
        ]));
        assert!(o.status.success(), "{}", common::stderr(&o));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        println!(
            "bench {renderer}: {:.1} ms/frame over {} frames at 1080x1920 on {} (target ≤ 40); reenact RMSE mask {:.4}, mouth {:.4}, full {:.4}",
            r["render_ms"].as_f64().unwrap(),
            r["frames_rendered"],
            r["adapter"],
            r["rmse_mask"].as_f64().unwrap(),
            r["rmse_mouth"].as_f64().unwrap(),
            r["rmse_full"].as_f64().unwrap(),
        );
    }
    let t = std::time::Instant::now();
    let edited = f.text.replacen("the first time", "the very first time", 1);
    let (_, o) = render(f, "bench-c", &edited, &["--consent", CONSENT]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    println!(
        "bench (c) one new word, end to end (plan, render, watermark, encode): {:.1} s (target ≤ 30)\n  {}",
        t.elapsed().as_secs_f64(),
        common::stderr(&o).lines().last().unwrap_or("")
    );
}
