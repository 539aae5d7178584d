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
    span_for, AudioPackets, AudioSplice, CopySource, MediaError, SpliceAudio, SpliceSettings,
    SplicedMp4Writer,
};
use crate::timeline::audio_copy::{align_to_packets, split, AudioRun};
use crate::timeline::copy_ranges::{self, counts, Piece};
use crate::timeline::plan::{AudioSource, Plan};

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
    /// What happened to the sound.
    pub audio: AudioReport,
}

/// What smart rendering copied and encoded of the audio, in output seconds.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct AudioReport {
    pub copied_s: f64,
    pub encoded_s: f64,
    /// The most any stretch of source audio was moved against its video to put its
    /// packets on the output's grid (under half a packet).
    pub max_shift_ms: f64,
    /// Why the audio was encoded whole.
    pub note: Option<String>,
    /// Each copied stretch: `[output start, output end, source start]`, in samples.
    pub copied_runs: Vec<[i64; 3]>,
    /// Each encoded stretch, output seconds.
    pub encoded_ranges: Vec<[f64; 2]>,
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
    let pieces = copy_ranges::split(&shown, source.key_points(), source.info().frames);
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
            audio: AudioReport::default(),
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
            audio: AudioReport::default(),
        }
    }
}

/// What the smart writer needs.
pub(super) struct SmartOutput<'a> {
    pub out: &'a Path,
    pub tags: Vec<(String, String)>,
    /// The sound, when the output has sound.
    pub audio: Option<SpliceAudio>,
    /// Signs the finished file (its C2PA manifest).
    pub sealer: crate::engine::signing::Sealer,
}

/// The audio of `plan` as copies of `source_path`'s packets and encoded pieces, or why
/// it must be encoded whole. `clip_audio` is the source's decoded audio (the plan's rate
/// and channels).
pub(super) fn splice_audio(
    source_path: &Path,
    plan: &Plan,
    clip_audio: &[f32],
) -> Result<Result<(AudioSplice, AudioReport), String>, ExportError> {
    let packets = match AudioPackets::open(source_path, plan.sample_rate, plan.channels) {
        Ok(Ok(p)) => p,
        Ok(Err(why)) => return Ok(Err(why)),
        // Packets not as the index said: encode the audio instead.
        Err(MediaError::StreamCopy { detail, .. }) => return Ok(Err(detail)),
        Err(e) => return Err(e.into()),
    };
    let n = packets.frame();
    let first = packets.first();
    let aligned = align_to_packets(&plan.audio, n, first, |s| packets.packet_start(s as i64));
    let runs = split(
        &aligned,
        plan.audio_samples,
        n,
        first,
        1,
        MIN_AUDIO_COPY,
        |s| packets.has(s),
    );
    let rate = f64::from(plan.sample_rate.max(1));
    let secs = |packets: usize| packets as f64 * n as f64 / rate;
    let max_shift = plan
        .audio
        .iter()
        .zip(&aligned)
        .filter_map(|(p, q)| match (&p.source, &q.source) {
            (AudioSource::Source { start: a }, AudioSource::Source { start: b }) => {
                Some(a.abs_diff(*b))
            }
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let spans = runs
        .iter()
        .filter_map(|r| match *r {
            AudioRun::Encode { out, count } => {
                let (a, b) = span_for(out, count, n);
                let a = a.max(0);
                let b = b.min(plan.audio_samples as i64).max(a);
                let data = crate::engine::voice::render_pieces_span(
                    plan, &aligned, clip_audio, a as u64, b as u64,
                );
                Some((a, std::sync::Arc::<[f32]>::from(data)))
            }
            AudioRun::Copy { .. } => None,
        })
        .collect();
    let splice = AudioSplice {
        packets,
        runs,
        spans,
    };
    let (copied, encoded) = splice.counts();
    if copied == 0 {
        return Ok(Err("no stretch of it is unedited".into()));
    }
    let n_i = n as i64;
    let report = AudioReport {
        copied_s: secs(copied),
        encoded_s: secs(encoded),
        max_shift_ms: max_shift as f64 * 1000.0 / rate,
        note: None,
        copied_runs: splice
            .runs
            .iter()
            .filter_map(|r| match *r {
                AudioRun::Copy { out, source, count } => {
                    Some([out, out + count as i64 * n_i, source])
                }
                AudioRun::Encode { .. } => None,
            })
            .collect(),
        encoded_ranges: splice
            .runs
            .iter()
            .filter_map(|r| match *r {
                AudioRun::Encode { out, count } => Some([
                    out.max(0) as f64 / rate,
                    (out + count as i64 * n_i) as f64 / rate,
                ]),
                AudioRun::Copy { .. } => None,
            })
            .collect(),
    };
    Ok(Ok((splice, report)))
}

/// The shortest stretch of source audio worth copying between two encoded pieces
/// (packets; ~0.2 s).
const MIN_AUDIO_COPY: usize = 8;

/// The writer of a smart export (its audio starts on its own thread now).
pub(super) fn open_writer(
    output: SmartOutput<'_>,
    source: &CopySource,
) -> Result<SplicedMp4Writer, ExportError> {
    let mut writer = SplicedMp4Writer::create(
        output.out,
        source,
        SpliceSettings {
            audio: output.audio,
            metadata: output.tags,
        },
    )?;
    writer.seal_with(output.sealer.into_seal());
    Ok(writer)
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
