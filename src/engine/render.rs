//! The render path shared by `retake --render` and the editor's export: from a project and
//! an edited transcript to an MP4.
//!
//! The unedited transcript renders as a faithful re-encode of the source (no synthesized
//! frames, so no watermark); an edited one goes through `engine::export` (plan, GPU render,
//! mandatory watermark, provenance), which needs a consent statement.

use std::path::{Path, PathBuf};

use crate::engine::export::VideoReport;
use crate::engine::job::{Cancelled, JobContext};
use crate::engine::media::{
    AudioPackets, AudioReader, AudioSettings, AudioSplice, CopySource, MediaError, Mp4Writer,
    ReaderFeed, SpliceAudio, SpliceSettings, SplicedMp4Writer, VideoReader, VideoSettings,
};
use crate::engine::project::{Project, ProjectError};
use crate::timeline::copy_ranges::{counts, split, Piece};
use crate::transcript;
use crate::transcript::word_edit::EditedTranscript;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Project(#[from] ProjectError),
    #[error(transparent)]
    Media(#[from] MediaError),
    #[error("{}: {detail}", path.display())]
    Transcript { path: PathBuf, detail: String },
    #[error(transparent)]
    Export(#[from] crate::engine::export::ExportError),
    #[error(transparent)]
    Output(#[from] crate::engine::output_guard::OutputConflict),
    #[error("render cancelled")]
    Cancelled(#[from] Cancelled),
}

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderRequest {
    pub project: PathBuf,
    pub transcript: PathBuf,
    pub out: PathBuf,
    pub renderer: crate::engine::compose::RendererKind,
    /// Who speaks new words.
    pub voice: crate::engine::blend::VoiceChoice,
    /// Required when the transcript is edited.
    pub consent: Option<String>,
    pub watermark: crate::engine::export::WatermarkOptions,
    /// Re-encode every frame instead of copying unedited GOPs.
    pub reencode_all: bool,
    /// Who signs the C2PA manifest.
    pub signing: crate::engine::signing::IdentityChoice,
}

/// What a render did.
#[derive(Debug, Clone, PartialEq)]
pub enum RenderOutcome {
    /// The transcript was unedited: the source's video copied (or re-encoded).
    Unedited(Box<RenderSummary>),
    /// An edit, exported with its watermark.
    Exported(Box<crate::engine::export::ExportSummary>),
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    pub out: PathBuf,
    pub frames: u32,
    pub audio_samples: usize,
    /// What was copied and what re-encoded.
    pub video: VideoReport,
}

/// Quality of re-encoded (copied) footage: visually lossless H.264.
const COPY_CRF: u8 = 16;

pub fn render(req: &RenderRequest, ctx: &JobContext) -> Result<RenderOutcome, RenderError> {
    ctx.report(0.0, "opening project");
    let project = Project::open(&req.project)?;
    let text = read_transcript_text(&req.transcript)?;
    require_words(&req.transcript, &text)?;
    let edited = EditedTranscript::of_text(&project.transcript.words, &text);
    crate::engine::output_guard::check_output(
        &req.out,
        crate::engine::output_guard::OutputKind::Video,
        &[
            ("source video", project.source_path()),
            ("edited transcript", &req.transcript),
        ],
        Some(&req.project),
    )?;
    if !edited.is_edited() {
        let summary = copy_unedited(project.source_path(), &req.out, req.reencode_all, ctx)?;
        crate::engine::export::remove_stale_provenance(&req.out);
        return Ok(RenderOutcome::Unedited(Box::new(summary)));
    }
    let t = std::time::Instant::now();
    let (planner, plan) = crate::engine::export::plan_for_export(
        &project,
        &edited,
        req.voice.clone(),
        &ctx.sub(0.0, 0.08),
    )?;
    let plan_s = t.elapsed().as_secs_f64();
    let mut summary = crate::engine::export::export(
        &project,
        crate::engine::export::Planned {
            edited: &edited,
            planner: &planner,
            plan: &plan,
        },
        &crate::engine::export::ExportRequest {
            out: req.out.clone(),
            renderer: req.renderer,
            consent: req.consent.clone(),
            watermark: req.watermark.clone(),
            reencode_all: req.reencode_all,
            signing: req.signing.clone(),
        },
        &ctx.sub(0.08, 1.0),
    )?;
    summary.timings.plan_s = plan_s;
    summary.timings.total_s += plan_s;
    Ok(RenderOutcome::Exported(Box::new(summary)))
}

/// Read a transcript file (plain text, SRT, WebVTT or Whisper JSON) as its words' text,
/// with errors that name it (and the line, for a malformed subtitle or JSON file).
pub fn read_transcript_text(path: &Path) -> Result<String, RenderError> {
    let bytes = std::fs::read(path).map_err(|e| RenderError::Transcript {
        path: path.to_path_buf(),
        detail: match e.kind() {
            std::io::ErrorKind::NotFound => "file not found".into(),
            std::io::ErrorKind::IsADirectory => {
                "is a folder; expected a plain-text transcript".into()
            }
            _ => e.to_string(),
        },
    })?;
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        return Err(RenderError::Transcript {
            path: path.to_path_buf(),
            detail: format!(
                "expected plain UTF-8 text, found a NUL byte at offset {at} (a UTF-16 file? save it as UTF-8)"
            ),
        });
    }
    let text = String::from_utf8(bytes).map_err(|e| RenderError::Transcript {
        path: path.to_path_buf(),
        detail: format!(
            "expected UTF-8 text, found invalid bytes at offset {}",
            e.utf8_error().valid_up_to()
        ),
    })?;
    words_of_transcript_file(path, text)
}

/// The words of a transcript file as text: subtitles (`.srt`, `.vtt`) and Whisper JSON
/// (`.json`) by their format (the aligner re-times their words), anything else as plain text.
fn words_of_transcript_file(path: &Path, text: String) -> Result<String, RenderError> {
    use crate::transcript::interchange::{import_srt, import_vtt, import_whisper_json};
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_lowercase);
    let imported = match ext.as_deref() {
        Some("srt") => import_srt(&text),
        Some("vtt") => import_vtt(&text),
        Some("json") => import_whisper_json(&text),
        _ => return Ok(text),
    };
    let imported = imported.map_err(|e| RenderError::Transcript {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    Ok(imported
        .words
        .iter()
        .map(|w| w.text.as_str())
        .collect::<Vec<_>>()
        .join(" "))
}

/// Refuses a transcript `text` (read from `path`) without a single word (punctuation alone
/// is none): there is nothing to align, or (as an edit) nothing left to render.
pub fn require_words(path: &Path, text: &str) -> Result<(), RenderError> {
    let spoken = transcript::words_from_text(text)
        .iter()
        .any(|w| !transcript::match_key(&w.text).is_empty());
    if !spoken {
        return Err(RenderError::Transcript {
            path: path.to_path_buf(),
            detail: "has no words (a transcript, or an edit, needs at least one)".into(),
        });
    }
    Ok(())
}

/// The unedited `source` as `out`: its video packets copied (a stream copy, with any frames
/// before the first startable keyframe of a trimmed file re-encoded), its audio encoded as
/// AAC. Sources whose video cannot be copied, and `reencode_all`, re-encode every frame.
pub fn copy_unedited(
    source: &Path,
    out: &Path,
    reencode_all: bool,
    ctx: &JobContext,
) -> Result<RenderSummary, RenderError> {
    let full = |note: String| reencode(source, out, note, ctx);
    if reencode_all {
        return full("--reencode-all: every frame re-encoded".into());
    }
    let opened = match CopySource::open(source) {
        Err(MediaError::StreamCopy { detail, .. }) => Ok(Err(detail)),
        other => other,
    };
    let mut copy = match opened? {
        Ok(c) => c,
        Err(why) => {
            return full(format!(
                "{}: {why}, so its packets cannot be copied; every frame re-encoded",
                source.display()
            ))
        }
    };
    let frames = copy.info().frames;
    let fps = copy.info().fps;
    let shown: Vec<Option<u32>> = (0..frames).map(Some).collect();
    let pieces = split(&shown, copy.key_points(), frames);
    if counts(&pieces).0 == 0 {
        return full("no keyframe a copy can start from; every frame re-encoded".into());
    }
    match write_copy(source, out, &mut copy, &pieces, ctx) {
        Ok(audio_samples) => Ok(RenderSummary {
            out: out.to_path_buf(),
            frames,
            audio_samples,
            video: VideoReport::of_pieces(&pieces, fps, None),
        }),
        Err(RenderError::Media(e @ MediaError::StreamCopy { .. })) => {
            full(format!("stream copy stopped ({e}); every frame re-encoded"))
        }
        Err(e) => Err(e),
    }
}

/// The source's audio packets copied whole, when its codec and packets allow.
fn copied_audio(
    source: &Path,
    info: Option<&crate::engine::media::AudioInfo>,
) -> Result<Option<AudioSplice>, RenderError> {
    let Some(info) = info else {
        return Ok(None);
    };
    let packets = match AudioPackets::open(source, info.sample_rate, info.channels) {
        Ok(Ok(p)) => p,
        Ok(Err(_)) | Err(MediaError::StreamCopy { .. }) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    Ok(packets.whole_run().map(|run| AudioSplice {
        packets,
        runs: vec![run],
        spans: Vec::new(),
    }))
}

fn write_copy(
    source: &Path,
    out: &Path,
    copy: &mut CopySource,
    pieces: &[Piece],
    ctx: &JobContext,
) -> Result<usize, RenderError> {
    let mut taken = None;
    let mut copied = 0u64;
    let audio = match copied_audio(source, copy.info().audio.as_ref())? {
        Some(splice) => {
            copied = splice.packets.samples();
            Some(SpliceAudio::Copy(Box::new(splice)))
        }
        None => AudioReader::open(source, None, None)?.map(|a| {
            let settings = AudioSettings {
                sample_rate: a.out_rate(),
                channels: a.out_channels(),
                bit_rate: 96_000 * a.out_channels() as usize,
            };
            let feed = ReaderFeed::new(a);
            taken = Some(feed.taken());
            SpliceAudio::Encode(
                settings,
                Box::new(feed) as Box<dyn crate::engine::media::AudioFeed + Send>,
            )
        }),
    };
    let mut writer = SplicedMp4Writer::create(
        out,
        copy,
        SpliceSettings {
            audio,
            metadata: vec![(
                "comment".into(),
                "retake: source video copied, no synthesized frames".into(),
            )],
        },
    )?;
    // Opened only when a piece must be encoded (a trim starting mid-GOP): opening indexes
    // the whole file.
    let mut video: Option<VideoReader> = None;
    let total = copy.info().frames.max(1) as f32;
    for piece in pieces {
        ctx.check_cancelled()?;
        match *piece {
            Piece::Copy { source: s, len, .. } => writer.copy(copy, s, len)?,
            Piece::Encode { out: first, len } => {
                writer.begin_encode()?;
                let reader = match video.as_mut() {
                    Some(r) => r,
                    None => video.insert(VideoReader::open(source)?),
                };
                for i in first..first + len {
                    writer.send_frame(&reader.frame_at(i as u32)?)?;
                }
                writer.end_encode()?;
            }
        }
        ctx.report(piece.out_range().end as f32 / total, "copying");
    }
    ctx.report(1.0, "finishing");
    writer.finish()?;
    // Every sample was taken: finishing waits for the encoder's last packet.
    Ok(taken.map_or(copied as usize, |t| {
        t.load(std::sync::atomic::Ordering::Relaxed) as usize
    }))
}

/// Re-encode `source` to `out` frame for frame, with its audio at the source rate; `note`
/// says why it was not copied.
fn reencode(
    source: &Path,
    out: &Path,
    note: String,
    ctx: &JobContext,
) -> Result<RenderSummary, RenderError> {
    let mut video = VideoReader::open(source)?;
    let info = video.info().clone();
    let mut audio = AudioReader::open(source, None, None)?;
    let audio_settings = audio.as_ref().map(|a| AudioSettings {
        sample_rate: a.out_rate(),
        channels: a.out_channels(),
        bit_rate: 96_000 * a.out_channels() as usize,
    });
    let mut writer = Mp4Writer::create(
        out,
        VideoSettings {
            width: info.width & !1,
            height: info.height & !1,
            fps: info.fps_rational,
            crf: COPY_CRF,
            preset: "medium".into(),
        },
        audio_settings,
        vec![(
            "comment".into(),
            "retake: re-encoded source, no synthesized frames".into(),
        )],
    )?;
    let total = info.frames.max(1);
    let mut frames = 0u32;
    let mut audio_samples = 0usize;
    let mut audio_done = audio.is_none();
    while let Some((_, frame)) = video.next_frame()? {
        ctx.check_cancelled()?;
        writer.send_video_frame(&frame)?;
        frames += 1;
        // Keep audio up to the video's time, so the muxer's interleaving buffer stays small.
        let video_time = frames as f64 / info.fps;
        while !audio_done {
            let Some(reader) = audio.as_mut() else { break };
            if audio_samples as f64 / reader.out_rate() as f64 >= video_time {
                break;
            }
            match reader.next_chunk()? {
                Some(chunk) => {
                    audio_samples += chunk.frames();
                    writer.send_audio(&chunk.data)?;
                }
                None => audio_done = true,
            }
        }
        ctx.report(frames as f32 / total as f32, "encoding");
    }
    if let Some(reader) = audio.as_mut() {
        while let Some(chunk) = reader.next_chunk()? {
            audio_samples += chunk.frames();
            writer.send_audio(&chunk.data)?;
        }
    }
    ctx.report(1.0, "finishing");
    let out = writer.finish()?;
    Ok(RenderSummary {
        out,
        frames,
        audio_samples,
        video: VideoReport::full(frames as usize, info.fps, note),
    })
}
