//! Export: an edited transcript planned (`engine::blend`), every edited frame re-rendered on
//! the GPU (`engine::compose`), watermarked (`engine::watermark`: visible label, invisible
//! mark), encoded with the plan's audio (`engine::voice`) into an H.264/AAC MP4 tagged as
//! synthetic, with a provenance record beside it. Frames outside edited regions are the
//! decoded source frames, sent to the encoder untouched. Atomic (temp file, rename),
//! cancellable, with progress. The GUI's export and `retake --render` both call [`export`].
//!
//! There is no way to export an edited frame without the label and the mark, and no export
//! of an edit without a consent statement. Must not know about the CLI or the GUI.

mod frames;
mod provenance;
mod smart;
mod source;
pub mod verify;
mod writer;

use std::path::{Path, PathBuf};
use std::time::Instant;

pub(crate) use frames::{FrameMaker, Made};
pub use provenance::{
    manifest_facts, provenance_path, Inputs as ProvenanceInputs, Provenance, Reenactment,
    PROVENANCE_FORMAT,
};
pub use smart::{AudioReport, VideoMode, VideoReport};
pub use writer::{
    export_tags, project_id, LabelScope, MarkedWriter, Marker, OutputSpec, WatermarkOptions,
};

use crate::engine::blend::{PlanError, PlanOptions, Planner};
use crate::engine::compose::{ComposeError, FaceRig, RendererKind};
use crate::engine::face::FaceError;
use crate::engine::job::JobContext;
use crate::engine::media::MediaError;
use crate::engine::project::{Project, ProjectError};
use crate::engine::watermark::WatermarkError;
use crate::gpu::GpuError;
use crate::timeline::plan::{Plan, PlanFrame, RegionKind};
use crate::transcript::word_edit::EditedTranscript;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Compose(#[from] ComposeError),
    #[error(transparent)]
    Face(#[from] FaceError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(transparent)]
    Watermark(#[from] WatermarkError),
    #[error(transparent)]
    Sign(#[from] crate::engine::signing::SignError),
    #[error(
        "{}: exporting an edit needs a consent statement (--consent \"…\"): who is shown, and that they agreed to this synthetic edit; it is recorded in the provenance file",
        out.display()
    )]
    ConsentRequired { out: PathBuf },
    #[error(transparent)]
    Output(#[from] crate::engine::output_guard::OutputConflict),
    #[error("{}: {detail}", path.display())]
    Write { path: PathBuf, detail: String },
    #[error("export cancelled")]
    Cancelled,
}

impl From<crate::engine::job::Cancelled> for ExportError {
    fn from(_: crate::engine::job::Cancelled) -> Self {
        Self::Cancelled
    }
}

/// What to export.
#[derive(Debug, Clone)]
pub struct ExportRequest {
    pub out: PathBuf,
    pub renderer: RendererKind,
    /// Who is shown and that they agreed; required when the export contains edits.
    pub consent: Option<String>,
    pub watermark: WatermarkOptions,
    /// Re-encode every frame instead of copying unedited GOPs (smart rendering).
    pub reencode_all: bool,
    /// Who signs the C2PA manifest of an output with synthesized frames.
    pub signing: crate::engine::signing::IdentityChoice,
}

/// What an export renders: the edit of the open project and its plan, made by `planner`
/// (whose source audio the export plays). The editor passes the plan it already previews;
/// `--render` plans once with [`plan_for_export`].
pub struct Planned<'a> {
    pub edited: &'a EditedTranscript,
    pub planner: &'a Planner<'a>,
    pub plan: &'a Plan,
}

/// A planner for `project` (with its face parameters, and `voice` for new words) and the
/// plan of `edited`: what [`export`] takes when the caller has no plan yet.
pub fn plan_for_export(
    project: &Project,
    edited: &EditedTranscript,
    voice: crate::engine::blend::VoiceChoice,
    ctx: &JobContext,
) -> Result<(Planner<'static>, Plan), ExportError> {
    let face = crate::engine::blend::ProjectFaceParams::load(project.dir())?.map(|f| {
        std::sync::Arc::new(f) as std::sync::Arc<dyn crate::engine::blend::FrameParams + Send>
    });
    let options = PlanOptions {
        voice,
        mouth_prior: crate::engine::blend::MouthPrior::installed(),
        ..PlanOptions::default()
    };
    let planner = Planner::open_owned(project, face, options)?;
    let plan = planner.plan_edit(edited, ctx)?;
    Ok((planner, plan))
}

/// Seconds spent in each stage.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ExportTimings {
    pub plan_s: f64,
    pub donors_s: f64,
    /// GPU composite and read-back of edited frames.
    pub render_s: f64,
    /// Label and invisible mark.
    pub watermark_s: f64,
    /// Opening the source for copying (its keyframes and audio packets) and the audio's
    /// plan.
    pub sources_s: f64,
    /// Decoding, encoding and muxing (everything else in the frame loop).
    pub encode_s: f64,
    pub total_s: f64,
}

/// What was written.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExportSummary {
    pub out: PathBuf,
    pub provenance: Option<PathBuf>,
    pub frames: u32,
    pub duration_s: f64,
    pub audio_samples: u64,
    /// Edited frames (re-rendered or retimed), all watermarked.
    pub synthesized_frames: u32,
    /// Edited frames the renderer could not redraw (no face there): kept as background.
    pub kept_frames: u32,
    /// Output time ranges of edited regions, seconds.
    pub synthetic_ranges: Vec<[f64; 2]>,
    pub renderer: RendererKind,
    pub adapter: Option<String>,
    /// What was copied and what re-encoded.
    pub video: VideoReport,
    pub timings: ExportTimings,
}

/// Removes the provenance record beside `out` left by an earlier export to the same path
/// (its `output.file` is `out`'s name): `out` was just replaced by a video without
/// synthesized frames, which it does not describe.
pub fn remove_stale_provenance(out: &Path) {
    let path = provenance_path(out);
    // `x.mp4` and `x.mov` share `x.provenance.json`: only a record of this file goes.
    let describes_out = std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .is_some_and(|r| {
            r.pointer("/output/file").and_then(|f| f.as_str())
                == out.file_name().and_then(|n| n.to_str())
        });
    if describes_out {
        let _ = std::fs::remove_file(&path);
    }
}

/// Output frames of edited regions, as contiguous runs `[first, end)` — one watermark
/// segment each.
pub fn edited_segments(plan: &Plan) -> Vec<(usize, usize)> {
    let edited = |f: &PlanFrame| {
        f.region
            .and_then(|r| plan.regions.iter().find(|x| x.id == r))
            .is_some_and(|r| r.kind != RegionKind::Copy)
    };
    let mut out: Vec<(usize, usize)> = Vec::new();
    for (i, f) in plan.frames.iter().enumerate() {
        if !edited(f) {
            continue;
        }
        match out.last_mut() {
            Some((_, end)) if *end == i => *end = i + 1,
            _ => out.push((i, i + 1)),
        }
    }
    out
}

/// The renderer an export uses unless told otherwise: the project's trained neural
/// renderer when it has one, else `transfer`.
pub fn default_renderer(project_dir: &Path) -> RendererKind {
    if crate::engine::neural::has_trained_model(project_dir) {
        RendererKind::Neural
    } else {
        RendererKind::Transfer
    }
}

/// Render, watermark and encode the planned edit of `project` to `req.out`.
pub fn export(
    project: &Project,
    planned: Planned<'_>,
    req: &ExportRequest,
    ctx: &JobContext,
) -> Result<ExportSummary, ExportError> {
    let t_start = Instant::now();
    let mut timings = ExportTimings::default();
    let Planned {
        edited,
        planner,
        plan,
    } = planned;
    crate::engine::output_guard::check_output(
        &req.out,
        crate::engine::output_guard::OutputKind::Video,
        &[("source video", project.source_path())],
        Some(project.dir()),
    )?;
    let segments = edited_segments(plan);
    let consent = required_consent(req.consent.as_deref(), edited, &segments, &req.out)?;
    let synthetic_ranges: Vec<[f64; 2]> = segments
        .iter()
        .map(|&(a, b)| [a as f64 / plan.fps, b as f64 / plan.fps])
        .collect();
    // Loaded (or made) before any rendering: a refused certificate fails the export now.
    let sealer = crate::engine::signing::Sealer::new(
        std::sync::Arc::new(req.signing.load()?),
        manifest_facts(
            project,
            &req.out,
            &synthetic_ranges,
            consent.unwrap_or_default(),
            req.renderer,
            &plan.voice,
            "edited",
        ),
        &req.out,
    );
    ctx.report(0.02, "planned");
    let rig = load_rig(project, &segments)?;
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let marker = Marker::new(w, h, project, segments.len(), &req.watermark)?;
    // The plan's audio whole, rendered only where it is encoded whole (a smart export that
    // copies the sound renders just the pieces around its edits).
    let audio_cell: std::cell::OnceCell<std::sync::Arc<[f32]>> = std::cell::OnceCell::new();
    let whole_audio = || {
        audio_cell
            .get_or_init(|| crate::engine::voice::render(plan, &planner.clip().audio).into())
            .clone()
    };
    let silent = planner.clip().audio.is_empty();
    let t_sources = Instant::now();
    let path = smart::choose(
        project.source_path(),
        plan,
        &frames::frame_segments(plan.frames.len(), &segments),
        req.reencode_all,
        marker.labels_whole_video(),
    )?;
    // The smart writer starts encoding the audio on its own thread at once, while the donors
    // are decoded and the GPU is set up.
    let mut audio_report = smart::AudioReport::default();
    let smart = match path {
        smart::VideoPath::Smart { source, pieces } => {
            let has_sound = !silent && plan.sample_rate > 0;
            let encode_all = |audio: std::sync::Arc<[f32]>| {
                let feed = crate::engine::media::BufferFeed::new(audio, plan.channels);
                crate::engine::media::SpliceAudio::Encode(
                    crate::engine::media::AudioSettings {
                        sample_rate: plan.sample_rate,
                        channels: plan.channels,
                        bit_rate: 96_000 * plan.channels as usize,
                    },
                    Box::new(feed),
                )
            };
            let sound = if !has_sound {
                None
            } else {
                match smart::splice_audio(project.source_path(), plan, &planner.clip().audio)? {
                    Ok((splice, report)) => {
                        audio_report = report;
                        Some(crate::engine::media::SpliceAudio::Copy(Box::new(splice)))
                    }
                    Err(why) => {
                        audio_report.encoded_s =
                            plan.audio_samples as f64 / f64::from(plan.sample_rate.max(1));
                        audio_report.note = Some(format!(
                            "the audio was encoded whole (AAC): {}: {why}",
                            project.source_path().display()
                        ));
                        Some(encode_all(whole_audio()))
                    }
                }
            };
            let output = smart::SmartOutput {
                out: &req.out,
                tags: export_tags(&req.out, project, plan.fps, &segments),
                audio: sound,
                sealer: sealer.clone(),
            };
            timings.sources_s = t_sources.elapsed().as_secs_f64();
            let writer = smart::open_writer(output, &source)?;
            Ok((writer, source, pieces))
        }
        smart::VideoPath::Full { note } => Err(note),
    };
    let mut maker = frames::FrameMaker::new(
        project,
        rig.as_ref(),
        &marker,
        plan,
        &segments,
        req.renderer,
        ctx,
    )?;
    timings.donors_s = maker.donors_s;
    // Every frame and all of the audio (AAC) encoded, with `note` saying why.
    let full = |maker: &mut frames::FrameMaker<'_>, note: String| {
        let out = write_full(
            project,
            plan,
            &segments,
            req,
            maker,
            (&whole_audio(), silent),
            sealer.clone(),
            ctx,
        )?;
        let mut report = VideoReport::full(plan.frames.len(), plan.fps, note);
        if !silent {
            report.audio.encoded_s = plan.audio_samples as f64 / f64::from(plan.sample_rate.max(1));
        }
        Ok::<_, ExportError>((out, report))
    };
    let (finished, video) = match smart {
        Ok((writer, mut source, pieces)) => {
            match smart::write(writer, &mut source, &pieces, &mut maker, plan, (w, h), ctx) {
                Ok(out) => {
                    let mut report = VideoReport::of_pieces(&pieces, plan.fps, None);
                    report.audio = audio_report;
                    (out, report)
                }
                Err(ExportError::Media(e @ MediaError::StreamCopy { .. })) => {
                    // The source's packets were not what the copy expected: the old way.
                    maker.kept = 0;
                    full(
                        &mut maker,
                        format!("smart rendering stopped ({e}); every frame re-encoded"),
                    )?
                }
                Err(e) => return Err(e),
            }
        }
        Err(note) => full(&mut maker, note)?,
    };
    timings.render_s = maker.render_s;
    timings.watermark_s = maker.watermark_s;
    let kept = maker.kept;
    let composer = maker.composer.take();
    ctx.report(0.98, "finishing");
    timings.total_s = t_start.elapsed().as_secs_f64();
    timings.encode_s = (timings.total_s
        - timings.plan_s
        - timings.sources_s
        - timings.donors_s
        - timings.render_s
        - timings.watermark_s)
        .max(0.0);
    let provenance = if segments.is_empty() {
        remove_stale_provenance(&finished);
        None
    } else {
        let record = Provenance::new(provenance::Inputs {
            project,
            edited,
            plan,
            out: &finished,
            renderer: req.renderer,
            consent: consent.unwrap_or_default(),
            watermark: &req.watermark,
            project_id: project_id(project),
            synthetic_ranges: &synthetic_ranges,
            mouth_prior: planner.options.mouth_prior.as_deref(),
        })
        .map_err(|detail| ExportError::Write {
            path: finished.clone(),
            detail,
        })?;
        Some(record.write_beside(&finished)?)
    };
    ctx.report(1.0, "done");
    Ok(ExportSummary {
        out: finished,
        provenance,
        frames: plan.frames.len() as u32,
        duration_s: plan.duration_s,
        audio_samples: plan.audio_samples,
        synthesized_frames: segments.iter().map(|(a, b)| (b - a) as u32).sum(),
        kept_frames: kept,
        synthetic_ranges,
        renderer: req.renderer,
        adapter: composer.map(|mut c| c.compositor_mut().adapter().to_owned()),
        video,
        timings,
    })
}

/// The consent statement (trimmed), which an edit, or an output with synthesized
/// `segments`, cannot be written without.
pub(crate) fn required_consent<'a>(
    consent: Option<&'a str>,
    edited: &EditedTranscript,
    segments: &[(usize, usize)],
    out: &Path,
) -> Result<Option<&'a str>, ExportError> {
    let consent = consent.map(str::trim).filter(|c| !c.is_empty());
    if (edited.is_edited() || !segments.is_empty()) && consent.is_none() {
        return Err(ExportError::ConsentRequired {
            out: out.to_path_buf(),
        });
    }
    Ok(consent)
}

/// The face rig of `project`, required when the edit has synthesized `segments`.
pub(crate) fn load_rig(
    project: &Project,
    segments: &[(usize, usize)],
) -> Result<Option<FaceRig>, ExportError> {
    match FaceRig::load(project.dir()) {
        Ok(r) => Ok(Some(r)),
        Err(ComposeError::NoFace { .. }) if segments.is_empty() => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// Every output frame made and encoded (H.264), with the audio interleaved.
#[allow(clippy::too_many_arguments)]
fn write_full(
    project: &Project,
    plan: &Plan,
    segments: &[(usize, usize)],
    req: &ExportRequest,
    maker: &mut frames::FrameMaker<'_>,
    (audio, silent): (&[f32], bool),
    sealer: crate::engine::signing::Sealer,
    ctx: &JobContext,
) -> Result<PathBuf, ExportError> {
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let mut out = MarkedWriter::create(
        &req.out,
        project,
        plan,
        segments,
        &req.watermark,
        silent,
        sealer,
    )?;
    let total = plan.frames.len().max(1);
    for k in 0..plan.frames.len() {
        ctx.check_cancelled()?;
        match maker.make(plan, k)? {
            frames::Made::Source(frame) => out.send_frame(&frame)?,
            frames::Made::Rgba(pixels) => out.send_rgba(&pixels, w, h)?,
        }
        out.send_audio_until(audio, k + 1)?;
        if k % 10 == 0 {
            ctx.report(0.15 + 0.83 * k as f32 / total as f32, "rendering");
        }
    }
    Ok(out.finish(audio)?)
}
