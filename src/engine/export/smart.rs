//! Smart rendering: an export copies the source's packets wherever the output shows source
//! frames unchanged in whole GOPs, and decodes, renders and encodes only the rest (the
//! GOPs around each edit). Which path an export takes, why, and what it copied.
//!
//! The full re-encode remains for what cannot be copied: another codec (MPEG-4 Part 2,
//! MPEG-1), 10-bit or 4:2:2 pixels, a variable frame rate, `--label-scope whole` (every
//! frame is labelled), `--reencode-all`, or an output with no whole GOP unedited.

use std::path::{Path, PathBuf};

use super::frames::{FrameMaker, Made};
use super::ExportError;
use crate::engine::job::JobContext;
use crate::engine::media::{
    AudioSettings, BufferFeed, CopySource, MediaError, SpliceSettings, SplicedMp4Writer,
};
use crate::timeline::copy_ranges::{counts, split, Piece};
use crate::timeline::plan::Plan;

/// How the video of an export was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VideoMode {
    /// Unedited GOPs copied as packets, the rest encoded in the source's codec.
    Smart,
    /// Every frame decoded and encoded (H.264).
    Full,
}

/// What smart rendering copied and re-encoded, in output seconds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VideoReport {
    pub mode: VideoMode,
    pub copied_s: f64,
    pub reencoded_s: f64,
    pub copied_ranges: Vec<[f64; 2]>,
    pub reencoded_ranges: Vec<[f64; 2]>,
    /// Why the export re-encoded everything, or more than the edit's GOPs.
    pub note: Option<String>,
}

/// The path an export takes.
pub(super) enum VideoPath {
    Smart {
        source: Box<CopySource>,
        pieces: Vec<Piece>,
    },
    Full {
        note: String,
    },
}

/// Choose the path for `plan` (whose frames in `in_segment` are synthesized).
pub(super) fn choose(
    source_path: &Path,
    plan: &Plan,
    in_segment: &[Option<usize>],
    reencode_all: bool,
    labels_whole_video: bool,
) -> Result<VideoPath, ExportError> {
    if reencode_all {
        return Ok(VideoPath::Full {
            note: "--reencode-all: every frame re-encoded".into(),
        });
    }
    if labels_whole_video {
        return Ok(VideoPath::Full {
            note: "the label is on every frame (--label-scope whole), so every frame is re-encoded"
                .into(),
        });
    }
    let opened = match CopySource::open(source_path) {
        // Its keyframes were not where the index said: the old way, not an error.
        Err(MediaError::StreamCopy { detail, .. }) => Ok(Err(detail)),
        other => other,
    };
    let source = match opened? {
        Ok(s) => s,
        Err(why) => {
            return Ok(VideoPath::Full {
                note: format!(
                    "{}: {why}, so its packets cannot be copied; every frame re-encoded",
                    source_path.display()
                ),
            })
        }
    };
    let shown: Vec<Option<u32>> = plan
        .frames
        .iter()
        .zip(in_segment)
        .map(|(f, s)| s.is_none().then_some(f.background.0))
        .collect();
    let pieces = split(&shown, source.key_points(), source.info().frames);
    if counts(&pieces).0 == 0 {
        let keys: Vec<String> = source
            .key_points()
            .iter()
            .map(|k| k.frame.to_string())
            .collect();
        return Ok(VideoPath::Full {
            note: format!(
                "no whole GOP of the source is unedited (keyframes at frames {}), so the re-encoded span is the whole output",
                keys.join(", ")
            ),
        });
    }
    Ok(VideoPath::Smart {
        source: Box::new(source),
        pieces,
    })
}

impl VideoReport {
    /// The report of pieces `pieces` of an output at `fps`.
    pub fn of_pieces(pieces: &[Piece], fps: f64, note: Option<String>) -> VideoReport {
        let secs = |r: std::ops::Range<usize>| [r.start as f64 / fps, r.end as f64 / fps];
        let (copied, encoded) = counts(pieces);
        VideoReport {
            mode: VideoMode::Smart,
            copied_s: copied as f64 / fps,
            reencoded_s: encoded as f64 / fps,
            copied_ranges: pieces
                .iter()
                .filter(|p| matches!(p, Piece::Copy { .. }))
                .map(|p| secs(p.out_range()))
                .collect(),
            reencoded_ranges: pieces
                .iter()
                .filter(|p| matches!(p, Piece::Encode { .. }))
                .map(|p| secs(p.out_range()))
                .collect(),
            note,
        }
    }

    /// The report of a full re-encode of `frames` frames.
    pub fn full(frames: usize, fps: f64, note: String) -> VideoReport {
        VideoReport {
            mode: VideoMode::Full,
            copied_s: 0.0,
            reencoded_s: frames as f64 / fps,
            copied_ranges: Vec::new(),
            reencoded_ranges: vec![[0.0, frames as f64 / fps]],
            note: Some(note),
        }
    }
}

/// What the smart writer needs.
pub(super) struct SmartOutput<'a> {
    pub out: &'a Path,
    pub tags: Vec<(String, String)>,
    /// Interleaved planned audio and its settings, when the output has sound.
    pub audio: Option<(AudioSettings, std::sync::Arc<[f32]>)>,
}

/// The writer of a smart export (its audio starts encoding on its own thread now).
pub(super) fn open_writer(
    output: SmartOutput<'_>,
    source: &CopySource,
) -> Result<SplicedMp4Writer, ExportError> {
    let audio = output.audio.map(|(settings, data)| {
        let feed = BufferFeed::new(data, settings.channels);
        (
            settings,
            Box::new(feed) as Box<dyn crate::engine::media::AudioFeed + Send>,
        )
    });
    Ok(SplicedMp4Writer::create(
        output.out,
        source,
        SpliceSettings {
            audio,
            metadata: output.tags,
        },
    )?)
}

/// Write `pieces` with `writer`: copies from `source`, the rest made by `maker`.
pub(super) fn write(
    mut writer: SplicedMp4Writer,
    source: &mut CopySource,
    pieces: &[Piece],
    maker: &mut FrameMaker<'_>,
    plan: &Plan,
    (w, h): (u32, u32),
    ctx: &JobContext,
) -> Result<PathBuf, ExportError> {
    let total = plan.frames.len().max(1) as f32;
    for piece in pieces {
        ctx.check_cancelled()?;
        match *piece {
            Piece::Copy { source: s, len, .. } => writer.copy(source, s, len)?,
            Piece::Encode { out, len } => {
                writer.begin_encode()?;
                for k in out..out + len {
                    ctx.check_cancelled()?;
                    match maker.make(plan, k)? {
                        Made::Source(frame) => writer.send_frame(&frame)?,
                        Made::Rgba(pixels) => writer.send_rgba(&pixels, w, h)?,
                    }
                    if k % 10 == 0 {
                        ctx.report(0.15 + 0.83 * k as f32 / total, "rendering");
                    }
                }
                writer.end_encode()?;
            }
        }
        ctx.report(
            0.15 + 0.83 * piece.out_range().end as f32 / total,
            "rendering",
        );
    }
    if writer.frames() != plan.frames.len() {
        return Err(MediaError::StreamCopy {
            path: writer.dest().to_path_buf(),
            detail: format!(
                "{} frames written for a plan of {}",
                writer.frames(),
                plan.frames.len()
            ),
        }
        .into());
    }
    Ok(writer.finish()?)
}
