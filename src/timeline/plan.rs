//! The synthesis plan: what every output frame and every output audio sample is made of,
//! after an edit of the transcript (paper sec. 3.4). Plain, serializable data — the GUI
//! shows it, tests inspect it, the renderer and `voice` execute it.
//!
//! Time: the output runs at `fps` for `frames.len()` frames; the audio has `audio_samples`
//! sample frames at `sample_rate`, always `round(frames.len() · sample_rate / fps)`, so audio
//! and video have the same length. Audio pieces tile the output without gaps (`out_start`
//! of each is the end of the one before); a piece may overlap its neighbours by its `lead`
//! and `tail` samples, where the two are cross-faded.
//!
//! Regions partition the output time: `Copy` stretches are the source, untouched (each
//! output frame's background is the next source frame); `Retimed` and `Synthesized` ones are
//! edited. A frame's `region` names the edited region it lies in, `None` in copy stretches.
//!
//! Must not compute anything beyond consistency checks, and must not do I/O.

use serde::{Deserialize, Serialize};

use super::{FrameIndex, Rational};

/// What an output region is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RegionKind {
    /// Source footage, untouched.
    Copy,
    /// Kept words rejoined (deletes, moves): retimed background, kept expressions.
    Retimed,
    /// Contains new words: expressions from matched corpus frames.
    Synthesized,
}

/// A matched corpus range used for new words (one search segment).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MatchedRange {
    /// Corpus phones `corpus_start..corpus_end` of the search result.
    pub corpus_start: usize,
    pub corpus_end: usize,
    /// Their source time, seconds.
    pub source_start_s: f64,
    pub source_end_s: f64,
    /// Where the matched query phones play in the output, seconds.
    pub out_start_s: f64,
    pub out_end_s: f64,
    /// Query phone labels of this segment.
    pub query: Vec<String>,
    /// Where each of those query phones plays in the output, `[start_s, end_s]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub query_out_s: Vec<[f64; 2]>,
    /// Corpus phone labels of this segment.
    pub corpus: Vec<String>,
}

/// One stretch of the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region {
    pub id: u32,
    /// Output time, seconds.
    pub start_s: f64,
    pub end_s: f64,
    pub kind: RegionKind,
    /// The source range shown as background (for `Copy`, the footage copied), seconds.
    pub source_start_s: f64,
    pub source_end_s: f64,
    /// Target (edited transcript) words `words[0]..words[1]` in this region.
    pub words: [usize; 2],
    /// Whether the background meets the neighbouring footage without a jump at both ends
    /// (false only when a move leaves no forward source range to retime).
    pub background_continuous: bool,
    /// Corpus ranges matched for new words (empty unless `Synthesized`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub matches: Vec<MatchedRange>,
}

/// A frame's expression vector δ (shared, cheap to clone).
pub type Expression = std::sync::Arc<[f32]>;

/// One output frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFrame {
    /// Source frame giving background pixels and head pose.
    pub background: FrameIndex,
    /// The edited region this frame is in; `None` in untouched footage.
    pub region: Option<u32>,
    /// How much of this frame's expression is a cross-fade: 0 away from seams, 1 at a seam.
    pub seam_weight: f32,
    /// Expression parameters δ; empty when the plan has no face parameters
    /// (see [`Plan::expressions_available`]), or in untouched footage where the source frame
    /// has no tracked face. Shared: in untouched footage it is the source frame's own vector
    /// (an hour's plan would otherwise copy 90 k of them on every keystroke).
    pub expression: Expression,
}

/// One own-voice unit: a contiguous corpus audio range, time-stretched (pitch kept).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VoiceUnit {
    /// Source sample frames `source_start..source_start + Σ source lengths`.
    pub source_start: u64,
    /// Phone by phone: `[source length, output length]` in sample frames; the unit is
    /// stretched so that each phone gets its output length.
    pub phones: Vec<[u64; 2]>,
}

impl VoiceUnit {
    pub fn source_len(&self) -> u64 {
        self.phones.iter().map(|p| p[0]).sum()
    }

    pub fn out_len(&self) -> u64 {
        self.phones.iter().map(|p| p[1]).sum()
    }
}

/// Where a piece's samples come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AudioSource {
    /// Source sample frames from `start` on (output sample `out_start` reads `start`; the lead
    /// reads the samples before it).
    Source { start: u64 },
    /// The speaker's own phones, stretched, in order, joined with `join` -sample cross-fades.
    OwnVoice { units: Vec<VoiceUnit>, join: u32 },
    /// Samples of `plan.takes[take]` (a TTS utterance or a recorded take of the new words)
    /// from sample frame `start` on.
    Take { take: u32, start: u64 },
    /// Silence (e.g. padding to a whole frame).
    Silence,
}

/// Audio of new words from outside the corpus: a TTS utterance or a recorded take, at the
/// plan's rate and channel count.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExternalAudio {
    /// Where it came from (e.g. `espeak-ng (en)` or the recording's path).
    pub label: String,
    /// Length in sample frames.
    pub frames: u64,
    /// Interleaved samples (held in memory for rendering; not serialized).
    #[serde(skip)]
    pub samples: std::sync::Arc<Vec<f32>>,
}

/// One piece of the output audio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AudioPiece {
    /// Output sample frames `out_start..out_start + len` belong to this piece.
    pub out_start: u64,
    pub len: u64,
    /// Extra samples rendered before `out_start` (fading in over `fade_in` samples, which
    /// start at `out_start - lead`) and after the end (fading out over `fade_out` samples,
    /// which end at `out_start + len + tail`). Fades are equal-power.
    pub lead: u32,
    pub fade_in: u32,
    pub tail: u32,
    pub fade_out: u32,
    /// Linear gain (loudness match for own voice; 1 for source audio).
    pub gain: f32,
    pub source: AudioSource,
}

/// The whole plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Output frame rate (frames per second) and its exact form.
    pub fps: f64,
    pub fps_rational: Rational,
    /// Source frame rate, for reading `background` indices.
    pub source_fps: Rational,
    pub duration_s: f64,
    pub sample_rate: u32,
    pub channels: u16,
    /// Output audio length in sample frames (per channel).
    pub audio_samples: u64,
    /// Whether `frames[].expression` holds face parameters; false when none were given
    /// (then every `expression` is empty — none are invented).
    pub expressions_available: bool,
    /// Length of each expression vector (0 when unavailable).
    pub expression_dims: usize,
    pub regions: Vec<Region>,
    pub frames: Vec<PlanFrame>,
    pub audio: Vec<AudioPiece>,
    /// Output time `[start_s, end_s]` of every target (edited transcript) word.
    #[serde(default)]
    pub word_times: Vec<[f64; 2]>,
    /// Which voice speaks the new words (`own voice`, `espeak-ng TTS (en)`, a take's path).
    #[serde(default)]
    pub voice: String,
    /// How far expressions lead the sound in edited regions, seconds (estimated from the
    /// recording: the mouth moves before the sound it shapes).
    #[serde(default)]
    pub visual_lead_s: f64,
    /// The external audio `AudioSource::Take` pieces read.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub takes: Vec<ExternalAudio>,
}

/// A broken plan invariant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanCheckError {
    #[error(
        "{frames} frames at {fps} fps need {expected} audio samples at {rate} Hz, plan has {got}"
    )]
    Length {
        frames: usize,
        fps: String,
        rate: u32,
        expected: u64,
        got: u64,
    },
    #[error(
        "audio piece {index} starts at {got}, expected {expected} (pieces must tile the output)"
    )]
    Gap {
        index: usize,
        expected: u64,
        got: u64,
    },
    #[error("frame {frame}: {problem}")]
    Frame { frame: usize, problem: String },
    #[error("region {index}: {problem}")]
    Region { index: usize, problem: String },
}

/// `round(frames · rate / fps)` in integers.
pub fn audio_samples_for_frames(frames: u64, rate: u32, fps: Rational) -> u64 {
    let num = frames as u128 * rate as u128 * fps.den as u128;
    let den = fps.num.max(1) as u128;
    ((2 * num + den) / (2 * den)) as u64
}

impl Plan {
    /// Checks the invariants stated in the module doc.
    pub fn check(&self) -> Result<(), PlanCheckError> {
        let expected = audio_samples_for_frames(
            self.frames.len() as u64,
            self.sample_rate,
            self.fps_rational,
        );
        if expected != self.audio_samples {
            return Err(PlanCheckError::Length {
                frames: self.frames.len(),
                fps: format!("{}/{}", self.fps_rational.num, self.fps_rational.den),
                rate: self.sample_rate,
                expected,
                got: self.audio_samples,
            });
        }
        let mut at = 0;
        for (index, p) in self.audio.iter().enumerate() {
            if p.out_start != at {
                return Err(PlanCheckError::Gap {
                    index,
                    expected: at,
                    got: p.out_start,
                });
            }
            at += p.len;
        }
        if at != self.audio_samples {
            return Err(PlanCheckError::Gap {
                index: self.audio.len(),
                expected: self.audio_samples,
                got: at,
            });
        }
        let dims = if self.expressions_available {
            self.expression_dims
        } else {
            0
        };
        for (frame, f) in self.frames.iter().enumerate() {
            // Untouched footage without a tracked face keeps an empty expression.
            let faceless_copy = f.region.is_none() && f.expression.is_empty();
            if f.expression.len() != dims && !faceless_copy {
                return Err(PlanCheckError::Frame {
                    frame,
                    problem: format!(
                        "expression has {} values, expected {dims}",
                        f.expression.len()
                    ),
                });
            }
            if !(0.0..=1.0).contains(&f.seam_weight) {
                return Err(PlanCheckError::Frame {
                    frame,
                    problem: format!("seam weight {} outside [0, 1]", f.seam_weight),
                });
            }
            if let Some(r) = f.region {
                if !self
                    .regions
                    .iter()
                    .any(|g| g.id == r && g.kind != RegionKind::Copy)
                {
                    return Err(PlanCheckError::Frame {
                        frame,
                        problem: format!("region {r} is not an edited region of the plan"),
                    });
                }
            }
        }
        let mut t = 0.0;
        for (index, r) in self.regions.iter().enumerate() {
            if (r.start_s - t).abs() > 1e-6 || r.end_s < r.start_s {
                return Err(PlanCheckError::Region {
                    index,
                    problem: format!(
                        "covers {}..{} s, expected to start at {t} s",
                        r.start_s, r.end_s
                    ),
                });
            }
            t = r.end_s;
        }
        Ok(())
    }

    /// The edited regions (not `Copy`).
    pub fn edited_regions(&self) -> impl Iterator<Item = &Region> {
        self.regions.iter().filter(|r| r.kind != RegionKind::Copy)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn audio_length_rounds_to_nearest_sample() {
        let ntsc = Rational::new(30000, 1001).unwrap();
        assert_eq!(audio_samples_for_frames(30, 48_000, ntsc), 48_048);
        assert_eq!(audio_samples_for_frames(1, 44_100, ntsc), 1471); // 1471.47
        let pal = Rational::new(25, 1).unwrap();
        assert_eq!(audio_samples_for_frames(25, 16_000, pal), 16_000);
    }

    fn tiny() -> Plan {
        let fps = Rational::new(25, 1).unwrap();
        Plan {
            fps: 25.0,
            fps_rational: fps,
            source_fps: fps,
            duration_s: 0.08,
            sample_rate: 1000,
            channels: 1,
            audio_samples: 80,
            expressions_available: false,
            expression_dims: 0,
            regions: vec![Region {
                id: 0,
                start_s: 0.0,
                end_s: 0.08,
                kind: RegionKind::Copy,
                source_start_s: 0.0,
                source_end_s: 0.08,
                words: [0, 0],
                background_continuous: true,
                matches: Vec::new(),
            }],
            word_times: Vec::new(),
            visual_lead_s: 0.0,
            voice: String::new(),
            takes: Vec::new(),
            frames: vec![
                PlanFrame {
                    background: FrameIndex(0),
                    region: None,
                    seam_weight: 0.0,
                    expression: Expression::from([]),
                };
                2
            ],
            audio: vec![AudioPiece {
                out_start: 0,
                len: 80,
                lead: 0,
                fade_in: 0,
                tail: 0,
                fade_out: 0,
                gain: 1.0,
                source: AudioSource::Source { start: 0 },
            }],
        }
    }

    #[test]
    fn check_finds_each_broken_invariant() {
        let ok = tiny();
        assert_eq!(ok.check(), Ok(()));
        let mut p = tiny();
        p.audio_samples = 81;
        assert!(matches!(p.check(), Err(PlanCheckError::Length { .. })));
        let mut p = tiny();
        p.audio[0].len = 79;
        assert!(matches!(p.check(), Err(PlanCheckError::Gap { .. })));
        let mut p = tiny();
        p.frames[1].region = Some(0); // a copy region is not an edited one
        assert!(matches!(p.check(), Err(PlanCheckError::Frame { .. })));
        let mut p = tiny();
        p.frames[0].expression = vec![0.0].into();
        assert!(matches!(p.check(), Err(PlanCheckError::Frame { .. })));
    }

    #[test]
    fn serializes_with_the_documented_field_names() {
        let v = serde_json::to_value(tiny()).unwrap();
        for k in [
            "fps",
            "duration_s",
            "sample_rate",
            "audio_samples",
            "regions",
            "frames",
        ] {
            assert!(v.get(k).is_some(), "{k}");
        }
        assert_eq!(v["regions"][0]["kind"], "copy");
        assert_eq!(v["frames"][0]["background"], 0);
        assert!(v["frames"][0]["region"].is_null());
        let back: Plan = serde_json::from_value(v).unwrap();
        assert_eq!(back, tiny());
    }
}
