//! Timeline interchange (issue 23): the edit handed to an NLE (Premiere, Resolve, Final Cut)
//! as a timeline that points at the original source file with frame-exact in and out points,
//! with each synthesized region rendered, watermarked and given its provenance record as a
//! media file of its own, beside the timeline, placed where it goes on the same track.
//! OpenTimelineIO JSON, FCPXML 1.8 and CMX3600 EDL ([`NleFormat`]).
//!
//! The source is never copied or re-encoded: the NLE plays it. The watermark rules are the
//! export's: every synthesized frame is in a region file, labelled and marked; no region is
//! written without a consent statement. The plan's audio crossfades at cuts are not in the
//! timeline (an NLE applies its own); the regions carry the plan's audio of their span.
//! Must not know about the CLI or the GUI.

mod doc;
mod edl;
mod fcpxml;
mod otio;

pub use doc::{file_url, relative_url, Doc, Media};

use std::path::{Path, PathBuf};

use crate::engine::compose::RendererKind;
use crate::engine::export::{
    edited_segments, FrameMaker, Made, MarkedWriter, Marker, OutputSpec, Planned, Provenance,
    ProvenanceInputs, WatermarkOptions,
};
use crate::engine::export::{project_id, required_consent, ExportError};
use crate::engine::job::JobContext;
use crate::engine::project::Project;
use crate::timeline::nle_clips::{clips, Shown};
use crate::timeline::plan::audio_samples_for_frames;

/// A timeline file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NleFormat {
    /// OpenTimelineIO JSON (`.otio`).
    Otio,
    /// Final Cut Pro XML 1.8 (`.fcpxml`).
    Fcpxml,
    /// CMX3600 edit decision list (`.edl`).
    Edl,
}

impl NleFormat {
    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "otio" => Some(Self::Otio),
            "fcpxml" => Some(Self::Fcpxml),
            "edl" => Some(Self::Edl),
            _ => None,
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Self::Otio => "otio",
            Self::Fcpxml => "fcpxml",
            Self::Edl => "edl",
        }
    }
}

/// What to write.
#[derive(Debug, Clone)]
pub struct TimelineRequest {
    pub out: PathBuf,
    pub format: NleFormat,
    /// Media referenced relative to the timeline's folder instead of by absolute URL.
    pub relative: bool,
    pub renderer: RendererKind,
    pub consent: Option<String>,
    pub watermark: WatermarkOptions,
    /// Who signs the C2PA manifest of each synthesized region's media file.
    pub signing: crate::engine::signing::IdentityChoice,
}

/// What was written.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TimelineSummary {
    pub out: PathBuf,
    pub format: NleFormat,
    pub frames: u64,
    pub duration_s: f64,
    /// Clips on the video track (source clips and regions).
    pub clips: usize,
    /// The rendered, watermarked media of each synthesized region, in order.
    pub regions: Vec<PathBuf>,
}

fn write_error(path: &Path, detail: impl Into<String>) -> ExportError {
    ExportError::Write {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// Write the timeline of the planned edit of `project` and its region media.
pub fn export_timeline(
    project: &Project,
    planned: Planned<'_>,
    req: &TimelineRequest,
    ctx: &JobContext,
) -> Result<TimelineSummary, ExportError> {
    let Planned {
        edited,
        planner,
        plan,
    } = planned;
    crate::engine::output_guard::check_output(
        &req.out,
        crate::engine::output_guard::OutputKind::Other,
        &[("source video", project.source_path())],
        Some(project.dir()),
    )?;
    let segments = edited_segments(plan);
    let consent = required_consent(req.consent.as_deref(), edited, &segments, &req.out)?;
    let out_abs = absolute(&req.out);
    let folder = out_abs
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("/"));
    let stem = out_abs
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "timeline".into());
    let reference = |p: &Path| match req.relative {
        true => relative_url(&folder, p),
        false => file_url(p),
    };

    // The frames: source frames, or a frame of a synthesized segment.
    let mut in_segment = vec![None; plan.frames.len()];
    for (s, &(a, b)) in segments.iter().enumerate() {
        in_segment[a..b].iter_mut().for_each(|x| *x = Some(s));
    }
    let shown: Vec<Shown> = plan
        .frames
        .iter()
        .zip(&in_segment)
        .map(|(f, s)| match s {
            Some(s) => Shown::Synthesized(*s),
            None => Shown::Source(f.background.0),
        })
        .collect();
    let clip_list = clips(&shown);

    // Region media: rendered and marked exactly as an export renders them.
    let (w, h) = (project.meta.media.width, project.meta.media.height);
    let silent = planner.clip().audio.is_empty() || plan.sample_rate == 0;
    let audio_spec = (!silent).then_some((plan.sample_rate, plan.channels));
    let mut regions = Vec::new();
    if !segments.is_empty() {
        let identity = std::sync::Arc::new(req.signing.load()?);
        let rig = crate::engine::export::load_rig(project, &segments)?;
        let marker = Marker::new(w, h, project, segments.len(), &req.watermark)?;
        let mut maker = FrameMaker::new(
            project,
            rig.as_ref(),
            &marker,
            plan,
            &segments,
            req.renderer,
            ctx,
        )?;
        let audio = crate::engine::voice::render(plan, &planner.clip().audio);
        let channels = plan.channels.max(1) as usize;
        for (s, &(a, b)) in segments.iter().enumerate() {
            ctx.check_cancelled()?;
            let path = folder.join(format!("{stem}.synthesized-{:02}.mp4", s + 1));
            crate::engine::output_guard::check_output(
                &path,
                crate::engine::output_guard::OutputKind::Video,
                &[("source video", project.source_path())],
                Some(project.dir()),
            )?;
            let len = b - a;
            let sealer = crate::engine::signing::Sealer::new(
                identity.clone(),
                crate::engine::export::manifest_facts(
                    project,
                    &path,
                    &[[0.0, len as f64 / plan.fps]],
                    consent.unwrap_or_default(),
                    req.renderer,
                    &plan.voice,
                    "edited",
                ),
                &path,
            );
            let mut writer = MarkedWriter::with_spec(
                &path,
                project,
                &OutputSpec {
                    fps: plan.fps_rational,
                    width: w,
                    height: h,
                    audio: audio_spec,
                    segments: &[(0, len)],
                },
                &req.watermark,
                sealer,
            )?;
            let sample = |k: usize| {
                audio_samples_for_frames(k as u64, plan.sample_rate, plan.fps_rational) as usize
                    * channels
            };
            let span = &audio[sample(a).min(audio.len())..sample(b).min(audio.len())];
            for k in a..b {
                match maker.make(plan, k)? {
                    Made::Source(f) => writer.send_frame(&f)?,
                    Made::Rgba(p) => writer.send_rgba(&p, w, h)?,
                }
                writer.send_audio_until(span, k + 1 - a)?;
            }
            let written = writer.finish(span)?;
            let ranges = [[0.0, len as f64 / plan.fps]];
            Provenance::new(ProvenanceInputs {
                project,
                edited,
                plan,
                out: &written,
                renderer: req.renderer,
                consent: consent.unwrap_or_default(),
                watermark: &req.watermark,
                project_id: project_id(project),
                synthetic_ranges: &ranges,
                mouth_prior: planner.options.mouth_prior.as_deref(),
            })
            .map_err(|detail| write_error(&written, detail))?
            .write_beside(&written)?;
            regions.push(written);
            ctx.report((s + 1) as f32 / segments.len() as f32 * 0.95, "regions");
        }
    }

    let source_abs = absolute(project.source_path());
    let media_audio = project
        .meta
        .media
        .audio
        .as_ref()
        .map(|a| (a.sample_rate, a.channels));
    let doc = Doc {
        name: stem.clone(),
        fps: plan.fps_rational,
        width: w,
        height: h,
        source: Media {
            name: source_abs
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "source".into()),
            url: reference(&source_abs),
            frames: u64::from(project.meta.media.frames),
            audio: media_audio,
        },
        regions: regions
            .iter()
            .zip(&segments)
            .map(|(p, &(a, b))| Media {
                name: p
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                url: reference(&absolute(p)),
                frames: (b - a) as u64,
                audio: audio_spec,
            })
            .collect(),
        clips: &clip_list,
    };
    let text = match req.format {
        NleFormat::Otio => otio::write(&doc),
        NleFormat::Fcpxml => fcpxml::write(&doc),
        NleFormat::Edl => edl::write(&doc),
    }
    .map_err(|e| write_error(&req.out, e))?;
    crate::engine::atomic::write_atomic(&req.out, text.as_bytes())
        .map_err(|e| write_error(&req.out, e.to_string()))?;
    ctx.report(1.0, "done");
    Ok(TimelineSummary {
        out: req.out.clone(),
        format: req.format,
        frames: doc.frames(),
        duration_s: doc.frames() as f64 / plan.fps,
        clips: clip_list.len(),
        regions,
    })
}
