//! The per-person face model (issue 6, acceptance 3 and 4) on the real clips: the fitted
//! model reprojects to the tracked landmarks within 1.5 % of the inter-ocular distance (IOD),
//! mouth opening from δ alone follows the tracked one (r ≥ 0.95 on clip-a), the temporal
//! filter reduces frame-to-frame motion on still stretches and follows a mouth step within
//! one frame; frames without a face are flagged; `fit_video` stores and reloads a clip; the
//! mean shape triangulates with mouth and eyes open. (Storage format tests without clips are
//! unit tests in `src/engine/face/store.rs`.)
//!
//! Needs `installer/face_models.sh` (models, ONNX Runtime) when the clips are present.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use retake::engine::face::{
    fit_frames, fit_lighting_video_holding, fit_model, fit_video, refit_frames, smooth_landmarks,
    step_delay, track_video, triangulate, FaceError, FaceFrame, FaceModels, FaceParams, FacePaths,
    FaceTracker, FitOptions, FitVideoOptions, FrameFit, Lighting, Pose, RgbConverter, RgbView,
    SmoothOptions, TrackReport, TrackVideoOptions, TrackerOptions, LEFT_EYE_OUTER, LOWER_LIP_INNER,
    NUM_LANDMARKS, RIGHT_EYE_OUTER, UPPER_LIP_INNER,
};
use retake::engine::job::JobContext;
use retake::engine::media::VideoReader;

struct Fitted {
    report: TrackReport,
    params: FaceParams,
}

/// Track and fit `name` once per test process.
fn fitted(name: &str) -> Option<Arc<Fitted>> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<Fitted>>>> = OnceLock::new();
    let path = common::clip(name)?;
    let mut cache = CACHE.get_or_init(Default::default).lock().unwrap();
    if let Some(f) = cache.get(name) {
        return Some(f.clone());
    }
    let fps = VideoReader::open(&path).unwrap().info().fps;
    let report = track_video(&path, &TrackVideoOptions::default(), &JobContext::silent())
        .expect("tracking failed (run installer/face_models.sh first)");
    let start = std::time::Instant::now();
    let params = fit_frames(&report, fps, &FitVideoOptions::default()).unwrap();
    let total = params.model.variances.iter().sum::<f32>() / params.model.explained;
    let mut cum = 0.0;
    let k98 = params
        .model
        .variances
        .iter()
        .position(|v| {
            cum += v;
            cum >= 0.98 * total
        })
        .map_or(0, |k| k + 1);
    eprintln!(
        "{name}: {} frames, {} with a face, fit in {:.2} s, {} components explaining {:.2} % \
         (98 % needs {k98})",
        report.frames.len(),
        report.frames_with_face(),
        start.elapsed().as_secs_f64(),
        params.model.components(),
        100.0 * params.model.explained
    );
    let f = Arc::new(Fitted { report, params });
    cache.insert(name.to_owned(), f.clone());
    Some(f)
}

fn iod(l: &[[f32; 3]]) -> f64 {
    let (a, b) = (l[RIGHT_EYE_OUTER], l[LEFT_EYE_OUTER]);
    f64::from((a[0] - b[0]).hypot(a[1] - b[1]))
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

#[test]
fn model_reprojects_to_the_tracked_landmarks() {
    for name in ["clip-a.mp4", "clip-b.mp4", "clip-c.mp4"] {
        let Some(f) = fitted(name) else { continue };
        let model = &f.params.model;
        assert!((32..=64).contains(&model.components()), "{name}");
        let mut errors = Vec::new();
        for (frame, fit) in f.report.frames.iter().zip(&f.params.fits) {
            assert_eq!(frame.index, fit.index);
            if !frame.face {
                assert!(!fit.usable, "{name}: frame {} has no face", frame.index);
                continue;
            }
            // Recompute the residual here rather than trusting the stored one.
            let projected = model.project(&fit.pose, &fit.expression);
            let sum: f64 = projected
                .iter()
                .zip(&frame.landmarks)
                .map(|(p, q)| f64::from((p[0] - q[0]).hypot(p[1] - q[1])))
                .sum();
            let err = sum / NUM_LANDMARKS as f64 / iod(&frame.landmarks);
            assert!((err - f64::from(fit.residual)).abs() < 1e-4, "{name}");
            errors.push(err);
        }
        assert!(!errors.is_empty(), "{name}: no face tracked");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let max = errors.iter().copied().fold(0.0, f64::max);
        let usable = f.params.fits.iter().filter(|f| f.usable).count();
        eprintln!(
            "{name}: reprojection error mean {:.3} %, max {:.3} % of IOD over {} frames \
             ({usable} usable)",
            100.0 * mean,
            100.0 * max,
            errors.len()
        );
        assert!(mean <= 0.015, "{name}: mean reprojection error {mean}");
    }
}

#[test]
fn mouth_opening_from_expression_alone_follows_the_tracked_one() {
    let Some(f) = fitted("clip-a.mp4") else {
        return;
    };
    let (mut from_delta, mut tracked, mut tracked_iod) = (Vec::new(), Vec::new(), Vec::new());
    for (frame, fit) in f.report.frames.iter().zip(&f.params.fits) {
        if !fit.usable {
            continue;
        }
        // δ alone: mean shape + basis·δ, no pose.
        from_delta.push(f64::from(f.params.model.mouth_opening(&fit.expression)));
        let (a, b) = (
            frame.landmarks[UPPER_LIP_INNER],
            frame.landmarks[LOWER_LIP_INNER],
        );
        let d = f64::from((a[0] - b[0]).hypot(a[1] - b[1]));
        tracked.push(d);
        tracked_iod.push(d / iod(&frame.landmarks));
    }
    assert!(from_delta.len() > 500, "{} usable frames", from_delta.len());
    let r = pearson(&from_delta, &tracked);
    let r_iod = pearson(&from_delta, &tracked_iod);
    eprintln!(
        "clip-a: mouth opening from δ vs tracked (pixels) r = {r:.4}, vs tracked / IOD \
         r = {r_iod:.4}, over {} frames",
        tracked.len()
    );
    assert!(r >= 0.95, "r = {r}");
}

fn options() -> SmoothOptions {
    SmoothOptions::default()
}

/// The engine entry end to end on the shortest clip: track, fit, filter, save, load.
#[test]
fn fit_video_tracks_fits_and_stores_a_clip() {
    let Some(path) = common::clip("clip-e.mpg") else {
        return;
    };
    let result = fit_video(&path, &FitVideoOptions::default(), &JobContext::silent()).unwrap();
    let p = &result.params;
    assert_eq!(p.fits.len(), result.report.frames.len());
    assert_eq!(p.smoothed.len(), p.fits.len());
    assert!((p.fps - 25.0).abs() < 1e-6, "{}", p.fps);
    let usable = p.fits.iter().filter(|f| f.usable).count();
    let mean = p
        .fits
        .iter()
        .filter(|f| f.usable)
        .map(|f| f.residual)
        .sum::<f32>()
        / usable as f32;
    eprintln!(
        "clip-e: {} frames, {usable} usable, {} components ({:.2} %), mean residual {:.3} % IOD",
        p.fits.len(),
        p.model.components(),
        100.0 * p.model.explained,
        100.0 * mean
    );
    assert!(usable == p.fits.len() && mean <= 0.015);
    let dir = tempfile::tempdir().unwrap();
    p.save(&dir.path().join("face")).unwrap();
    let back = FaceParams::load(&dir.path().join("face")).unwrap();
    assert!(&back == p);
    // β and γ: the SH-shaded albedo reproduces the pixels under the mesh.
    let l = result.lighting.as_ref().expect("clip-e is frontal");
    assert_eq!(l.gamma.len(), p.fits.len());
    let errors: Vec<f32> = l.error.iter().copied().filter(|e| e.is_finite()).collect();
    let mean_err = errors.iter().sum::<f32>() / errors.len() as f32;
    let step: f32 = l
        .gamma
        .windows(2)
        .filter_map(|w| Some((w[0]?, w[1]?)))
        .map(|(a, b)| a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f32>() / 27.0)
        .sum::<f32>()
        / (l.gamma.len() - 1) as f32;
    eprintln!(
        "clip-e lighting: mean colour error {:.2} / 255 over {} frames, mean |Δγ| per frame {:.4}",
        255.0 * mean_err,
        errors.len(),
        step
    );
    assert_eq!(errors.len(), p.fits.len());
    assert!(255.0 * mean_err < 20.0, "{mean_err}");
    l.save(&dir.path().join("face")).unwrap();
    assert!(&Lighting::load(&dir.path().join("face")).unwrap() == l);
    // A long video's lighting (more usable frames than are held): β from an evenly spaced
    // sample of the frontal frames, then γ frame by frame in a second pass. Made to happen
    // here by holding 12 of the 75 frames; it must light the face as the full fit does.
    let sampled = fit_lighting_video_holding(&path, p, 12, &JobContext::silent())
        .unwrap()
        .expect("clip-e is frontal");
    assert_eq!(sampled.gamma.len(), l.gamma.len());
    assert_ne!(
        sampled.albedo, l.albedo,
        "β came from the sample, not all frames"
    );
    let albedo_diff = sampled
        .albedo
        .iter()
        .zip(&l.albedo)
        .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).abs()).sum::<f32>() / 3.0)
        .sum::<f32>()
        / l.albedo.len() as f32;
    let sampled_err: Vec<f32> = sampled
        .error
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let sampled_mean = sampled_err.iter().sum::<f32>() / sampled_err.len() as f32;
    eprintln!(
        "clip-e lighting from 12 held frames: mean |Δβ| {:.2} / 255, colour error {:.2} / 255 (all frames: {:.2})",
        255.0 * albedo_diff,
        255.0 * sampled_mean,
        255.0 * mean_err
    );
    assert_eq!(sampled_err.len(), errors.len(), "every frame has its γ");
    assert!(255.0 * albedo_diff < 3.0, "{albedo_diff}");
    assert!(
        sampled_mean <= mean_err * 1.05,
        "{sampled_mean} vs {mean_err}"
    );
}

/// Mean frame-to-frame 2D landmark motion over `frames[1..]`, as a fraction of `iod`.
fn motion(frames: &[Vec<[f32; 3]>], iod: f64, keep: impl Fn(usize) -> bool) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for w in frames.windows(2) {
        for (i, (p, q)) in w[0].iter().zip(&w[1]).enumerate() {
            if keep(i) {
                sum += f64::from((p[0] - q[0]).hypot(p[1] - q[1]));
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64 / iod
}

/// A still stretch: the first frame of clip-c repeated 60 times with fresh pixel noise
/// (±6 of 255, as sensor noise), tracked in video mode. The head does not move, so all
/// landmark motion is tracker jitter.
#[test]
fn filter_reduces_jitter_of_a_still_face() {
    let Some(path) = common::clip("clip-c.mp4") else {
        return;
    };
    let f = fitted("clip-c.mp4").unwrap();
    let mut reader = VideoReader::open(&path).unwrap();
    let (_, frame) = reader.next_frame().unwrap().unwrap();
    let mut conv = RgbConverter::default();
    let rgb = conv.convert(&frame).unwrap();
    let (w, h) = (rgb.width, rgb.height);
    let mut clean = Vec::new();
    for y in 0..h as usize {
        clean.extend_from_slice(&rgb.data[y * rgb.stride..y * rgb.stride + w as usize * 3]);
    }
    let models = FaceModels::load(&FacePaths::locate(), 1).unwrap();
    let mut tracker = FaceTracker::new(models, TrackerOptions::default());
    let mut state = 0x1234_5678_9abc_def1u64;
    let mut frames = Vec::new();
    for index in 0..60 {
        let noisy: Vec<u8> = clean
            .iter()
            .map(|&v| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (i32::from(v) + (state % 13) as i32 - 6).clamp(0, 255) as u8
            })
            .collect();
        let view = RgbView::packed(w, h, &noisy).unwrap();
        let fr = tracker.process(index, &view).unwrap();
        assert!(fr.face, "frame {index}");
        frames.push(fr);
    }
    let usable = vec![true; frames.len()];
    let filtered = smooth_landmarks(&frames, &usable, 25.0, options().landmarks);
    let quality: Vec<FrameFit> = frames
        .iter()
        .map(|fr| FrameFit {
            index: fr.index,
            face: true,
            score: fr.score,
            usable: true,
            residual: 0.0,
            pose: Pose::default(),
            expression: vec![0.0; f.params.model.components()],
        })
        .collect();
    let refit = refit_frames(&f.params.model, &filtered, &quality);
    let iod0 = iod(&frames[0].landmarks);
    let tracked: Vec<_> = frames.iter().map(|fr| fr.landmarks.clone()).collect();
    let smooth: Vec<_> = filtered.iter().map(|fr| fr.landmarks.clone()).collect();
    let mesh: Vec<_> = refit
        .iter()
        .map(|r| f.params.model.project(&r.pose, &r.expression))
        .collect();
    let all = |_: usize| true;
    let lips = |i: usize| i == UPPER_LIP_INNER || i == LOWER_LIP_INNER;
    let (m_raw, m_smooth, m_mesh) = (
        motion(&tracked[10..], iod0, all),
        motion(&smooth[10..], iod0, all),
        motion(&mesh[10..], iod0, all),
    );
    eprintln!(
        "still clip-c frame + noise: frame-to-frame motion (% IOD) tracked {:.4}, filtered \
         landmarks {:.4}, refitted mesh {:.4} ({:.0} % less); inner lips {:.4} -> {:.4}",
        100.0 * m_raw,
        100.0 * m_smooth,
        100.0 * m_mesh,
        100.0 * (1.0 - m_mesh / m_raw),
        100.0 * motion(&tracked[10..], iod0, lips),
        100.0 * motion(&mesh[10..], iod0, lips),
    );
    assert!(m_raw > 0.0, "the noise must make the tracker jitter");
    assert!(m_mesh <= 0.5 * m_raw, "{m_mesh} vs {m_raw}");
}

/// On the real clips the filtered mesh stays on the tracked face: the filter removes
/// jitter, not motion (mean distance ≤ 1 % of the IOD).
#[test]
fn filtered_mesh_stays_on_the_tracked_face() {
    for name in ["clip-a.mp4", "clip-b.mp4", "clip-c.mp4"] {
        let Some(f) = fitted(name) else { continue };
        let model = &f.params.model;
        let usable: Vec<bool> = f.params.fits.iter().map(|f| f.usable).collect();
        let filtered =
            smooth_landmarks(&f.report.frames, &usable, f.params.fps, options().landmarks);
        let fits = refit_frames(model, &filtered, &f.params.fits);
        let (mut dev, mut n) = (0.0, 0);
        for (frame, fit) in f.report.frames.iter().zip(&fits).filter(|(_, f)| f.usable) {
            let mesh = model.project(&fit.pose, &fit.expression);
            let d: f64 = mesh
                .iter()
                .zip(&frame.landmarks)
                .map(|(p, q)| f64::from((p[0] - q[0]).hypot(p[1] - q[1])))
                .sum();
            dev += d / NUM_LANDMARKS as f64 / iod(&frame.landmarks);
            n += 1;
        }
        let dev = dev / n as f64;
        eprintln!(
            "{name}: filtered mesh off the tracked landmarks by {:.3} % IOD on average",
            100.0 * dev
        );
        assert!(dev <= 0.01, "{name}: {dev}");
    }
}

/// A synthetic mouth step (closed to the widest opening of clip-a and back, at clip-a's real
/// pose) through the filter and the refit: the mouth opening from δ and in pixels crosses
/// half-way within one frame.
#[test]
fn filtered_mouth_follows_a_synthetic_step_within_one_frame() {
    let Some(f) = fitted("clip-a.mp4") else {
        return;
    };
    let model = &f.params.model;
    let usable: Vec<&FrameFit> = f.params.fits.iter().filter(|f| f.usable).collect();
    let opening = |fit: &FrameFit| model.mouth_opening(&fit.expression);
    let closed = usable
        .iter()
        .min_by(|a, b| opening(a).total_cmp(&opening(b)));
    let open = usable
        .iter()
        .max_by(|a, b| opening(a).total_cmp(&opening(b)));
    let (closed, open) = (*closed.unwrap(), *open.unwrap());
    let half = FrameFit {
        expression: closed
            .expression
            .iter()
            .zip(&open.expression)
            .map(|(a, b)| 0.5 * (a + b))
            .collect(),
        ..closed.clone()
    };
    for (from, to) in [(closed, open), (open, closed), (closed, &half)] {
        let frames: Vec<FaceFrame> = (0..60)
            .map(|i| {
                let e = if i < 30 {
                    &from.expression
                } else {
                    &to.expression
                };
                FaceFrame {
                    index: i,
                    face: true,
                    score: 1.0,
                    landmarks: model.project(&closed.pose, e),
                    detected: false,
                    roi: None,
                }
            })
            .collect();
        let filtered = smooth_landmarks(&frames, &[true; 60], 30.0, options().landmarks);
        let quality: Vec<FrameFit> = frames
            .iter()
            .map(|fr| FrameFit {
                index: fr.index,
                ..closed.clone()
            })
            .collect();
        let fits = refit_frames(model, &filtered, &quality);
        let in_delta: Vec<f64> = fits.iter().map(|f| f64::from(opening(f))).collect();
        let in_pixels: Vec<f64> = filtered
            .iter()
            .map(|fr| {
                let (a, b) = (fr.landmarks[UPPER_LIP_INNER], fr.landmarks[LOWER_LIP_INNER]);
                f64::from((a[0] - b[0]).hypot(a[1] - b[1]))
            })
            .collect();
        let d = step_delay(&in_delta, 30).unwrap();
        let p = step_delay(&in_pixels, 30).unwrap();
        let (a, b) = (in_delta[29], in_delta[59]);
        let ninety = (30..60)
            .find(|&i| (in_delta[i] - a) / (b - a) >= 0.9)
            .unwrap()
            - 30;
        eprintln!(
            "clip-a synthetic mouth step {a:.3} -> {b:.3} IOD: half-way after {d} frame(s) \
             (from δ), {p} (pixels), 90 % after {ninety}; δ opening around the step {:?}",
            in_delta[29..34]
                .iter()
                .map(|x| (x * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>()
        );
        assert!(d <= 1 && p <= 1, "delay {d} / {p} frames");
    }
}

/// A clip with a stretch of frames without a face (the tracker's output blanked, as for
/// black frames spliced in): those frames are flagged, the others still fit, and the
/// filter neither carries values across the gap nor crashes.
#[test]
fn frames_without_a_face_are_flagged() {
    let Some(f) = fitted("clip-c.mp4") else {
        return;
    };
    let mut frames = f.report.frames.clone();
    for fr in &mut frames[100..110] {
        fr.face = false;
        fr.score = 0.01;
        fr.landmarks.clear();
    }
    frames[110].score = 0.2; // tracked, but below the presence threshold
    let report = TrackReport {
        frames,
        ..f.report.clone()
    };
    let params = fit_frames(&report, f.params.fps, &FitVideoOptions::default()).unwrap();
    for (i, (raw, smooth)) in params.fits.iter().zip(&params.smoothed).enumerate() {
        let gap = (100..=110).contains(&i);
        assert_eq!(raw.usable, !gap, "frame {i}");
        assert_eq!(smooth.usable, !gap, "frame {i}");
        if !gap {
            assert!(raw.residual < 0.015 && smooth.residual < 0.015, "frame {i}");
        }
    }
    assert!(params.fits[105].residual.is_infinite());
    // After the gap the filter restarts from the tracked landmarks.
    let after = &params.smoothed[111];
    let projected = params.model.project(&after.pose, &after.expression);
    let err = retake::engine::face::residual_iod(&projected, &report.frames[111].landmarks);
    assert!(err < 0.005, "{err}");
    let none: Vec<FaceFrame> = report
        .frames
        .iter()
        .map(|fr| FaceFrame {
            face: false,
            landmarks: Vec::new(),
            ..fr.clone()
        })
        .collect();
    let err = fit_model(&none, &FitOptions::default()).unwrap_err();
    assert!(
        matches!(err, FaceError::NoUsableFace { frames: 250, .. }),
        "{err}"
    );
}

/// Acceptance 5 (the fitting half): clip-e with 10 black frames spliced in after frame 30
/// tracks and fits to the end; the black frames are flagged, the frames around them fit.
#[test]
fn black_frames_spliced_into_a_clip_are_flagged() {
    use retake::engine::media::{Mp4Writer, VideoSettings};
    let Some(path) = common::clip("clip-e.mpg") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let spliced = dir.path().join("spliced.mp4");
    let mut reader = VideoReader::open(&path).unwrap();
    let info = reader.info().clone();
    let settings = VideoSettings {
        width: info.width,
        height: info.height,
        fps: info.fps_rational,
        crf: 12,
        preset: "ultrafast".into(),
    };
    let mut writer = Mp4Writer::create(&spliced, settings, None, Vec::new()).unwrap();
    let mut sent = 0;
    while let Some((index, frame)) = reader.next_frame().unwrap() {
        if index == 30 {
            for _ in 0..10 {
                let mut black = frame.clone();
                for plane in 0..black.planes() {
                    let fill = if plane == 0 { 16 } else { 128 };
                    black.data_mut(plane).iter_mut().for_each(|v| *v = fill);
                }
                writer.send_video_frame(&black).unwrap();
                sent += 1;
            }
        }
        writer.send_video_frame(&frame).unwrap();
        sent += 1;
    }
    writer.finish().unwrap();
    let result = fit_video(&spliced, &FitVideoOptions::default(), &JobContext::silent()).unwrap();
    let fits = &result.params.fits;
    assert_eq!(fits.len(), sent);
    let flagged: Vec<usize> = (0..fits.len()).filter(|&i| !fits[i].usable).collect();
    eprintln!(
        "clip-e with black frames 30..40: {} frames, flagged {flagged:?}",
        fits.len()
    );
    assert_eq!(flagged, (30..40).collect::<Vec<_>>());
    assert!(fits[30..40].iter().all(|f| !f.face));
    assert!(result.params.smoothed[40].residual < 0.015);
    let l = result.lighting.unwrap();
    assert!(l.gamma[30..40].iter().all(|g| g.is_none()));
    assert!(l.gamma[40].is_some());
}

/// β and γ on the clips: the SH-shaded albedo reproduces the pixels under the mesh within
/// 20 levels of 255 on average on every usable frame's visible vertices.
#[test]
fn lighting_reproduces_the_pixels_under_the_mesh() {
    for name in ["clip-a.mp4", "clip-b.mp4", "clip-c.mp4"] {
        let Some(f) = fitted(name) else { continue };
        let path = common::clip(name).unwrap();
        let l = retake::engine::face::fit_lighting_video(&path, &f.params, &JobContext::silent())
            .unwrap()
            .expect("frontal frames");
        let usable = f.params.fits.iter().filter(|f| f.usable).count();
        let errors: Vec<f32> = l.error.iter().copied().filter(|e| e.is_finite()).collect();
        assert_eq!(errors.len(), usable, "{name}");
        let mean = 255.0 * errors.iter().sum::<f32>() / errors.len() as f32;
        let max = 255.0 * errors.iter().copied().fold(0.0, f32::max);
        eprintln!("{name}: lighting colour error mean {mean:.2}, max {max:.2} of 255");
        assert!(mean < 20.0, "{name}: {mean}");
    }
}

/// Mesh triangles of clip-c's mean shape: every landmark used, consistently oriented,
/// manifold, and no triangle closing the mouth (13–14) or an eye (159–145, 386–374).
#[test]
fn mean_shape_triangulates_with_mouth_and_eyes_open() {
    let Some(f) = fitted("clip-c.mp4") else {
        return;
    };
    let mean = &f.params.model.mean;
    let tris = triangulate(&f.params.model);
    eprintln!("clip-c mean shape: {} triangles", tris.len());
    assert!(
        tris.len() > 800 && tris.len() < 2 * NUM_LANDMARKS,
        "{}",
        tris.len()
    );
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &tris {
        let [a, b, c] = t.map(|i| mean[i as usize]);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(area > 0.0, "{t:?}");
        for (i, j) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry((i.min(j), i.max(j))).or_default() += 1;
        }
        for (p, q) in [(13, 14), (159, 145), (386, 374)] {
            assert!(!(t.contains(&p) && t.contains(&q)), "{t:?} closes {p}-{q}");
        }
    }
    assert!(edges.values().all(|&n| n <= 2));
    assert!((0..NUM_LANDMARKS as u32).all(|i| tris.iter().any(|t| t.contains(&i))));
}
