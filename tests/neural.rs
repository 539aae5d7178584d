//! Issue 10 on clip-a: the training set written by the engine (composites by the same GPU
//! code as at synthesis, outside the mask identical to the real frame, held-out tail never
//! in `train`), training through `retake train` (the `tiny` preset, a few steps: the real
//! trainer in model_training/), the installed model run by ONNX Runtime recurrently through
//! `--renderer neural` (pixels outside the mask untouched), the contract check refusing a
//! model exported with another crop size, and `retake eval`'s JSON and strip. Also the
//! preview proxy: a composer at half the source size draws the face where a 2×2-averaged
//! full-size render has it.
//!
//! Needs the training venv (`installer/train_venv.sh`, run by `make test`); when
//! RETAKE_MEDIA is set (CI) a missing venv fails the test, otherwise it is skipped.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::PathBuf;
use std::sync::OnceLock;

struct Fixture {
    dir: PathBuf,
    project: PathBuf,
}

fn fixture() -> Option<&'static Fixture> {
    static F: OnceLock<Option<Fixture>> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let project = common::annotated("clip-a.mp4", &dir)?;
        Some(Fixture { dir, project })
    })
    .as_ref()
}

fn trainer() -> Option<PathBuf> {
    let p = retake::engine::train::trainer_python();
    if p.is_file() {
        return Some(p);
    }
    if std::env::var_os("RETAKE_MEDIA").is_some() {
        panic!(
            "RETAKE_MEDIA is set but the training venv is missing ({}); run installer/train_venv.sh",
            p.display()
        );
    }
    eprintln!("\n*** SKIPPED: no training venv at {} ***\n", p.display());
    None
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

fn read_png(path: &std::path::Path) -> (Vec<u8>, u32, u32, png::ColorType) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (buf, info.width, info.height, info.color_type)
}

#[test]
fn training_set_pairs_composites_with_real_frames_and_holds_out_the_tail() {
    let Some(f) = fixture() else { return };
    xdg();
    let out = f.dir.join("set-a");
    // Frames 470..490 straddle the held-out boundary (480 of 600).
    let o = common::run(
        common::retake()
            .args(["export-training-set"])
            .arg(&f.project)
            .arg(&out)
            .args(["--frames", "470..490", "--crop", "64", "--json"]),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "retake-training-set");
    assert_eq!(m["version"], 2);
    assert_eq!(m["crop_size"], 64);
    assert_eq!(m["history"], 2);
    assert_eq!(m["held_out_from"], 480);
    let gap = m["donor_min_gap"].as_u64().unwrap();
    assert!(gap >= 25, "donors at least a second away, got {gap}");
    let frames = m["frames"].as_array().unwrap();
    assert!(frames.len() >= 18, "{} frames with a face", frames.len());
    let mut checked_outside = 0usize;
    for e in frames {
        let i = e["index"].as_u64().unwrap();
        let split = e["split"].as_str().unwrap();
        assert_eq!(
            split,
            if i >= 480 { "held_out" } else { "train" },
            "frame {i}"
        );
        let (r, w, h, ct) = read_png(&out.join(e["composite"].as_str().unwrap()));
        assert_eq!((w, h, ct), (64, 64, png::ColorType::Rgb));
        // The transfer input's donor is a training frame, never this frame or a neighbour.
        let donor = e["donor"].as_u64().unwrap();
        assert!(
            donor < 480 && donor.abs_diff(i) >= gap,
            "frame {i}: donor {donor}"
        );
        let (xt, ..) = read_png(&out.join(e["transfer"].as_str().unwrap()));
        let (t, ..) = read_png(&out.join(e["target"].as_str().unwrap()));
        let (a, _, _, act) = read_png(&out.join(e["mask"].as_str().unwrap()));
        let (mouth, ..) = read_png(&out.join(e["mouth"].as_str().unwrap()));
        assert_eq!(act, png::ColorType::Grayscale);
        // Where the mask is zero in the whole neighbourhood, r_i is the real frame exactly;
        // inside it, it differs (the model's face).
        let (mut inside_diff, mut inside) = (0.0, 0usize);
        for y in 1..63usize {
            for x in 1..63usize {
                let p = y * 64 + x;
                let clear = (0..9).all(|k| a[(y + k / 3 - 1) * 64 + x + k % 3 - 1] == 0);
                if clear {
                    assert_eq!(
                        r[p * 3..p * 3 + 3],
                        t[p * 3..p * 3 + 3],
                        "frame {i} px {x},{y}"
                    );
                    assert_eq!(xt[p * 3..p * 3 + 3], t[p * 3..p * 3 + 3], "transfer {i}");
                    checked_outside += 1;
                } else if a[p] == 255 {
                    inside += 1;
                    inside_diff += (0..3)
                        .map(|k| (f64::from(r[p * 3 + k]) - f64::from(t[p * 3 + k])).abs())
                        .sum::<f64>();
                }
            }
        }
        assert!(
            inside > 200,
            "frame {i}: mask covers {inside} px of the crop"
        );
        assert!(
            inside_diff / inside as f64 > 3.0,
            "frame {i}: composite differs inside"
        );
        // The mouth weight is 1 (255) somewhere in the middle, 0 in a corner.
        assert_eq!(mouth[0], 0);
        assert!(mouth.contains(&255));
        let crop = &e["crop"];
        assert!(crop["size"].as_f64().unwrap() > 100.0, "{crop}");
    }
    assert!(checked_outside > 1000);
}

#[test]
fn train_tiny_then_render_neural_and_refuse_a_mismatching_model() {
    let Some(f) = fixture() else { return };
    let Some(python) = trainer() else { return };
    xdg();
    // A copy of the project so the installed model does not change other tests' default.
    let project = f.dir.join("neural.retake");
    copy_dir(&f.project, &project);
    let o = common::run(common::retake().arg("train").arg(&project).args([
        "--preset", "tiny", "--steps", "2", "--frames", "440..500", "--device", "cpu", "--json",
    ]));
    assert!(o.status.success(), "train: {}", common::stderr(&o));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(s["steps"].as_u64().unwrap() >= 2, "{s}");
    let sidecar = project.join("renderer/model.json");
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&sidecar).unwrap()).unwrap();
    assert_eq!(side["format"], "retake-neural-renderer");
    assert_eq!(side["crop_size"], 32);
    // Installed under its content's name, which the sidecar gives (the sidecar is written
    // last: a stopped install leaves the previous model whole).
    let onnx = side["onnx"].as_str().unwrap();
    assert!(
        onnx.starts_with("model-") && onnx.ends_with(".onnx"),
        "{onnx}"
    );
    assert!(project.join("renderer").join(onnx).is_file());

    // Reenact with the neural renderer: frames are rendered through ONNX Runtime.
    let o = common::run(common::retake().arg("reenact").arg(&project).args([
        "--renderer",
        "neural",
        "--frames",
        "100..110",
        "--json",
    ]));
    assert!(o.status.success(), "reenact neural: {}", common::stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["renderer"], "neural");
    assert_eq!(r["frames_rendered"], 10, "{r}");
    // Only the mask is written: the full-frame error is far below the mask's.
    let (full, mask) = (
        r["rmse_full"].as_f64().unwrap(),
        r["rmse_mask"].as_f64().unwrap(),
    );
    assert!(full < mask / 3.0, "full {full} mask {mask}");

    // An export picks neural by default now, and says so.
    let text =
        std::fs::read_to_string(common::media_dir().join("clip-a.transcript.auto.txt")).unwrap();
    let edited = text.replacen("Also, this", "This", 1);
    assert_ne!(edited, text, "the transcript has the word to delete");
    let t = f.dir.join("neural-edit.txt");
    std::fs::write(&t, &edited).unwrap();
    let out = f.dir.join("neural-edit.mp4");
    let o = common::run(
        common::retake()
            .args(["--render", "--project"])
            .arg(&project)
            .arg("--transcript")
            .arg(&t)
            .arg("--out")
            .arg(&out)
            .args(["--consent", "test: clip-a speaker, internal", "--json"]),
    );
    assert!(o.status.success(), "render: {}", common::stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["renderer"], "neural", "{summary}");
    assert!(summary["synthesized_frames"].as_u64().unwrap() > 0);

    // A model exported at crop 16 whose sidecar claims 32 is refused, naming model.json.
    let bad = f.dir.join("bad-model");
    let sha = side["training_set"]["source_sha256"].as_str().unwrap();
    let o = std::process::Command::new(&python)
        .env(
            "PYTHONPATH",
            retake::engine::train::trainer_source().expect("model_training/src"),
        )
        .args([
            "-m",
            "retake_train",
            "make-test-model",
            "--crop",
            "16",
            "--sidecar-crop",
            "32",
        ])
        .arg("--out")
        .arg(&bad)
        .args(["--source-sha256", sha])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "make-test-model: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = match retake::engine::neural::NeuralModel::load(&bad.join("model.json"), sha, 1) {
        Ok(_) => panic!("a model with another crop size was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("model.json") && e.contains("crop size"), "{e}");
    // And a model for another video is refused.
    let e = match retake::engine::neural::NeuralModel::load(&sidecar, &"0".repeat(64), 1) {
        Ok(_) => panic!("a model of another video was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("another video"), "{e}");

    // eval: every renderer measured on the held-out tail, with a strip.
    let report = f.dir.join("eval");
    let o = common::run(
        common::retake()
            .arg("eval")
            .arg(&project)
            .arg("--out")
            .arg(&report)
            .args(["--max-frames", "12", "--json"]),
    );
    assert!(o.status.success(), "eval: {}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for name in ["composite", "transfer", "neural"] {
        let s = &v["renderers"][name];
        for k in [
            "rmse_full",
            "rmse_mouth",
            "psnr",
            "ssim",
            "sharpness_mouth",
            "ms_per_frame",
        ] {
            assert!(s[k].as_f64().is_some_and(f64::is_finite), "{name}.{k}: {s}");
        }
        // Relative to the real frames' sharpness: transfer warps real mouths, so it is
        // about as sharp as the footage (clip-f: 0.72); the composite's mesh edges are
        // far sharper (9.8), a barely trained generator softer.
        let sharp = s["sharpness_mouth"].as_f64().unwrap();
        assert!(sharp > 0.0, "{name}: sharpness {sharp}");
        if name == "transfer" {
            assert!(sharp > 0.3 && sharp < 2.0, "{name}: sharpness {sharp}");
        }
        assert!(s["rmse_mouth"].as_f64().unwrap() > 0.0);
        assert!(s["lip_aperture_error"].as_f64().is_some(), "{name}: {s}");
        assert_eq!(s["frames"], 12, "{name}");
    }
    assert_eq!(v["held_out"][0], 480);
    let (strip, w, h, _) = read_png(&report.join("eval-strip.png"));
    assert_eq!((w, h), (4 * 256, 28 + 3 * 256));
    // Every tile has content (not the empty background).
    for row in 0..3u32 {
        for col in 0..4u32 {
            let (x, y) = (col * 256 + 128, 28 + row * 256 + 128);
            let p = ((y * w + x) * 4) as usize;
            assert_ne!(strip[p..p + 3], [24, 24, 24], "tile {row},{col}");
        }
    }
    assert!(report.join("eval.md").is_file());
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

fn half_size(rgba: &[u8], w: u32, h: u32) -> Vec<u8> {
    let (hw, hh) = (w / 2, h / 2);
    let mut out = Vec::with_capacity((hw * hh * 4) as usize);
    for y in 0..hh {
        for x in 0..hw {
            for k in 0..4 {
                let at = |dx: u32, dy: u32| {
                    u32::from(rgba[(((2 * y + dy) * w + 2 * x + dx) * 4 + k) as usize])
                };
                out.push(((at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1) + 2) / 4) as u8);
            }
        }
    }
    out
}

#[test]
fn a_half_size_preview_proxy_draws_the_face_where_the_full_render_has_it() {
    use retake::engine::compose::{FaceRig, FrameComposer, FrameRequest, RendererKind};
    let Some(f) = fixture() else { return };
    let rig = FaceRig::load(&f.project).unwrap();
    let mut reader =
        retake::engine::media::VideoReader::open(&common::clip("clip-a.mp4").unwrap()).unwrap();
    let (w, h) = (reader.info().width, reader.info().height);
    let i = 300;
    let frame = reader.frame_at(i).unwrap();
    let full_bg = retake::engine::media::RgbaConverter::default()
        .convert(&frame, u32::MAX)
        .unwrap();
    let half_bg = half_size(&full_bg.pixels, w, h);
    let expression = rig.params.smoothed[i as usize].expression.clone();
    let gpu = retake::gpu::GpuContext::headless().unwrap();
    let render = |composer: &mut FrameComposer, bg: &[u8]| {
        let req = FrameRequest {
            background: i,
            background_rgba: bg,
            expression: &expression,
            donor: None,
        };
        composer.render(&rig, &req).unwrap().unwrap().to_vec()
    };
    let mut full = FrameComposer::new(&gpu, RendererKind::Composite, w, h).unwrap();
    let reference = half_size(&render(&mut full, &full_bg.pixels), w, h);
    let (hw, hh) = (w / 2, h / 2);
    let scale = [hw as f32 / w as f32, hh as f32 / h as f32];
    let mut proxy = FrameComposer::new(&gpu, RendererKind::Composite, hw, hh)
        .unwrap()
        .with_scale(scale);
    let mut unscaled = FrameComposer::new(&gpu, RendererKind::Composite, hw, hh).unwrap();
    let diff = |a: &[u8]| {
        let changed = reference
            .iter()
            .zip(&half_bg)
            .zip(a)
            .filter(|((r, b), _)| r.abs_diff(**b) > 8)
            .map(|((r, _), x)| f64::from(r.abs_diff(*x)))
            .collect::<Vec<_>>();
        (
            changed.len(),
            changed.iter().sum::<f64>() / changed.len().max(1) as f64,
        )
    };
    let (n, good) = diff(&render(&mut proxy, &half_bg));
    let (_, bad) = diff(&render(&mut unscaled, &half_bg));
    eprintln!(
        "{n} channel values differ from the background; mean abs diff: proxy {good:.2}, without the scale {bad:.2}"
    );
    assert!(
        n > 1_000,
        "the face changes {n} channel values of the half frame"
    );
    assert!(
        good < 8.0 && bad > 3.0 * good,
        "mean abs difference where the face is drawn: proxy {good:.1}, without the scale {bad:.1}"
    );
}
