//! Self-reenactment, the standard measurement of a renderer: every frame of a clip rendered
//! from its own tracked parameters, compared with the real frame. The answer never leaks:
//! `composite` uses no pixel inside the mask, and `transfer` takes its donor at least one
//! second away (or only among `train_frames`).

use std::collections::BTreeSet;
use std::ops::Range;

use serde::Serialize;

use crate::engine::compose::{
    collect_crops, ComposeError, DonorIndex, DonorPolicy, FaceRig, FrameComposer, FrameRequest,
    RendererKind, OUTER_LIPS,
};
use crate::engine::job::JobContext;
use crate::engine::media::{MediaError, RgbaConverter, VideoReader};
use crate::gpu::GpuContext;

/// What to reenact.
#[derive(Debug, Clone, Default)]
pub struct ReenactOptions {
    pub renderer: RendererKind,
    /// Source frames to render (default: all).
    pub frames: Option<Range<u32>>,
    /// Donors only from these frames (default: any frame ≥ 1 s away).
    pub train_frames: Option<Range<u32>>,
    /// Where the neural renderer's model is: the project folder and its source's SHA-256
    /// (required for `neural`).
    pub neural: Option<(std::path::PathBuf, String)>,
}

/// Errors of reenactment and export.
#[derive(Debug, thiserror::Error)]
pub enum ReenactError {
    #[error(transparent)]
    Compose(#[from] ComposeError),
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("{0}")]
    Invalid(String),
    #[error("cancelled")]
    Cancelled,
}

/// Mean errors over the rendered frames, RGB in [0, 1].
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReenactReport {
    pub renderer: RendererKind,
    pub adapter: String,
    pub frames_rendered: u32,
    /// Frames left as the source (no usable face, or no donor).
    pub frames_skipped: u32,
    /// RMSE inside the mask (pixels with mask > 0).
    pub rmse_mask: f64,
    /// RMSE over the whole frame.
    pub rmse_full: f64,
    /// RMSE in the mouth box (outer lips, grown by a quarter).
    pub rmse_mouth: f64,
    /// Mean render time per frame (GPU composite and read-back, and the generator for
    /// `neural`), milliseconds.
    pub render_ms: f64,
    /// Of that, the generator alone (ONNX Runtime), for `neural`.
    pub model_ms: Option<f64>,
}

#[derive(Default)]
struct Sums {
    se: f64,
    n: f64,
}

impl Sums {
    fn add(&mut self, a: &[u8], b: &[u8], i: usize) {
        for k in 0..3 {
            let d = (f64::from(a[i * 4 + k]) - f64::from(b[i * 4 + k])) / 255.0;
            self.se += d * d;
        }
        self.n += 3.0;
    }
    fn rmse(&self) -> f64 {
        if self.n > 0.0 {
            (self.se / self.n).sqrt()
        } else {
            0.0
        }
    }
}

/// Render `opts.frames` of the clip behind `rig` from their own parameters; `sink` gets each
/// output frame (the rendered one, or the source where it could not be rendered) in order,
/// with the real frame and whether it was rendered.
pub fn reenact(
    video: &std::path::Path,
    rig: &FaceRig,
    gpu: &GpuContext,
    opts: &ReenactOptions,
    ctx: &JobContext,
    mut sink: impl FnMut(u32, &[u8], &[u8], bool) -> Result<(), ReenactError>,
) -> Result<ReenactReport, ReenactError> {
    let mut reader = VideoReader::open(video)?;
    let info = reader.info().clone();
    let (w, h) = (info.width, info.height);
    let range = opts.frames.clone().unwrap_or(0..info.frames);
    if range.start >= range.end || range.end > info.frames {
        return Err(ReenactError::Invalid(format!(
            "{}: frames {}..{} are outside the clip's 0..{}",
            video.display(),
            range.start,
            range.end,
            info.frames
        )));
    }
    let policy =
        DonorPolicy::a_second_apart(info.fps, opts.train_frames.clone().map(|r| r.collect()));
    if let Some(t) = opts
        .train_frames
        .clone()
        .filter(|_| matches!(opts.renderer, RendererKind::Transfer | RendererKind::Neural))
    {
        // The farthest pair of a rendered and an allowed donor frame must be a second apart.
        let far = (range.end - 1)
            .abs_diff(t.start)
            .max(t.end.saturating_sub(1).abs_diff(range.start));
        let gap = info.fps.round().max(1.0) as u32;
        if t.is_empty() || far < gap {
            return Err(ReenactError::Invalid(format!(
                "--train-frames {}..{}: no frame of it is a second ({gap} frames) from the rendered frames {}..{}, so no frame could be rendered (donors must be a second away from the frame they render); choose training frames farther away",
                t.start, t.end, range.start, range.end
            )));
        }
    }
    let index = DonorIndex::new(rig);
    let mut donors = vec![None; (range.end - range.start) as usize];
    let mut crops = Default::default();
    // The neural renderer takes the transfer image as an input: it needs the same donors.
    if matches!(opts.renderer, RendererKind::Transfer | RendererKind::Neural) {
        ctx.report(0.0, "choosing donors");
        let mut needed = BTreeSet::new();
        for i in range.clone() {
            let Some(fit) = rig.params.smoothed.get(i as usize).filter(|f| f.usable) else {
                continue;
            };
            let d = index.choose(rig, &fit.expression, i, &policy);
            donors[(i - range.start) as usize] = d;
            needed.extend(d);
        }
        crops = collect_crops(video, rig, &needed, ctx)?;
    }
    let mut composer = match (&opts.renderer, &opts.neural) {
        (RendererKind::Neural, Some((dir, sha))) => {
            let model =
                crate::engine::neural::load_for_project(dir, sha).map_err(ComposeError::from)?;
            FrameComposer::with_neural(gpu, model, w, h)?
        }
        _ => FrameComposer::new(gpu, opts.renderer, w, h)?,
    };
    let mut report = ReenactReport {
        renderer: opts.renderer,
        adapter: composer.compositor_mut().adapter().to_owned(),
        ..Default::default()
    };
    let (mut mask_s, mut full_s, mut mouth_s) = (Sums::default(), Sums::default(), Sums::default());
    let mut render_time = 0.0;
    let mut conv = RgbaConverter::default();
    let first = reader.frame_at(range.start)?;
    let mut pending = Some(first);
    for i in range.clone() {
        if ctx.cancel_token().is_cancelled() {
            return Err(ReenactError::Cancelled);
        }
        let frame = match pending.take() {
            Some(f) => f,
            None => reader.frame_at(i)?,
        };
        let real = conv.convert(&frame, u32::MAX)?;
        let expression = rig
            .params
            .smoothed
            .get(i as usize)
            .filter(|f| f.usable)
            .map(|f| f.expression.clone());
        let donor = donors[(i - range.start) as usize].and_then(|d| crops.get(&d));
        let Some(expression) = expression else {
            report.frames_skipped += 1;
            composer.reset_history();
            sink(i, &real.pixels, &real.pixels, false)?;
            continue;
        };
        let req = FrameRequest {
            background: i,
            background_rgba: &real.pixels,
            expression: &expression,
            donor,
        };
        let t0 = std::time::Instant::now();
        let rendered = composer.render(rig, &req)?.map(<[u8]>::to_vec);
        render_time += t0.elapsed().as_secs_f64();
        let Some(out) = rendered else {
            report.frames_skipped += 1;
            sink(i, &real.pixels, &real.pixels, false)?;
            continue;
        };
        let mask = composer.mask(rig, &req)?.unwrap_or_default();
        let mouth = rig.observed(i).and_then(|p| {
            crate::engine::compose::bounds_of(OUTER_LIPS.iter().map(|&l| p.pixels[l]), 0.25, w, h)
        });
        for p in 0..(w * h) as usize {
            full_s.add(&out, &real.pixels, p);
            if mask.get(p).is_some_and(|&m| m > 0) {
                mask_s.add(&out, &real.pixels, p);
            }
        }
        if let Some([x0, y0, x1, y1]) = mouth {
            for y in y0..y1 {
                for x in x0..x1 {
                    mouth_s.add(&out, &real.pixels, (y * w + x) as usize);
                }
            }
        }
        report.frames_rendered += 1;
        sink(i, &out, &real.pixels, true)?;
        ctx.report(
            (i - range.start) as f32 / (range.end - range.start) as f32,
            "rendering",
        );
    }
    report.rmse_mask = mask_s.rmse();
    report.rmse_full = full_s.rmse();
    report.rmse_mouth = mouth_s.rmse();
    report.render_ms = 1000.0 * render_time / f64::from(report.frames_rendered.max(1));
    report.model_ms = composer.model_ms();
    Ok(report)
}
