//! The edited output's sound for playback, without rendering the whole output: where the
//! output plays source audio unchanged (one plan piece, gain 1, no fade or overlap —
//! [`crate::timeline::audio_copy::split`], the smart export's rule) it is read from the
//! source when played; only the rest is rendered. An edit of an hour-long video then
//! costs the editor the rendering of its edited seconds, not of the hour (1.3 GB of
//! samples at 48 kHz stereo, per keystroke). Sample for sample the same as
//! [`super::render`] (a test says so).

use crate::timeline::audio_copy::{split, AudioRun};
use crate::timeline::plan::{AudioPiece, ExternalAudio, Plan};

/// Granularity of the copied runs, in sample frames (a copied block lies wholly inside one
/// plain piece; the blocks around edits are rendered).
const BLOCK: u64 = 1024;

/// What the plan's audio needs besides its frames: cheap to clone out of a plan.
#[derive(Debug, Clone)]
pub struct AudioLayout {
    pub pieces: Vec<AudioPiece>,
    pub takes: Vec<ExternalAudio>,
    pub channels: u16,
    pub sample_rate: u32,
    /// Output length in sample frames.
    pub frames: u64,
}

impl AudioLayout {
    pub fn of(plan: &Plan) -> Self {
        Self {
            pieces: plan.audio.clone(),
            takes: plan.takes.clone(),
            channels: plan.channels,
            sample_rate: plan.sample_rate,
            frames: plan.audio_samples,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Run {
    /// Output frames `out..out + len` are source frames `source..`.
    Source { out: u64, len: u64, source: u64 },
    /// Output frames from `out` on, rendered (interleaved).
    Rendered { out: u64, samples: Vec<f32> },
}

impl Run {
    fn out(&self) -> u64 {
        match self {
            Run::Source { out, .. } | Run::Rendered { out, .. } => *out,
        }
    }
}

/// The output's sound: runs read from the source, and rendered runs.
#[derive(Debug, Clone, PartialEq)]
pub struct EditAudio {
    runs: Vec<Run>,
    frames: u64,
    channels: usize,
}

impl EditAudio {
    /// The sound of `layout` over `source` (interleaved, the plan's rate and channels).
    pub fn new(layout: &AudioLayout, source: &[f32]) -> Self {
        let frames = layout.frames;
        let runs = split(&layout.pieces, frames, BLOCK, 0, 0, 1, |_| true)
            .into_iter()
            .filter_map(|r| {
                let out = r.out().max(0) as u64;
                let end = (out + r.count() as u64 * BLOCK).min(frames);
                (end > out).then(|| match r {
                    AudioRun::Copy { source, .. } => Run::Source {
                        out,
                        len: end - out,
                        source: source.max(0) as u64,
                    },
                    AudioRun::Encode { .. } => Run::Rendered {
                        out,
                        samples: super::render_layout_span(
                            layout,
                            &layout.pieces,
                            source,
                            out,
                            end,
                        ),
                    },
                })
            })
            .collect();
        Self {
            runs,
            frames,
            channels: usize::from(layout.channels.max(1)),
        }
    }

    /// Output length in sample frames.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Interleaved samples rendered (the rest is read from the source when played).
    pub fn rendered_samples(&self) -> usize {
        self.runs
            .iter()
            .map(|r| match r {
                Run::Rendered { samples, .. } => samples.len(),
                Run::Source { .. } => 0,
            })
            .sum()
    }

    /// Channel `c` of output frame `frame` (0 past the end).
    pub fn sample(&self, source: &[f32], frame: u64, c: usize) -> f32 {
        let k = self.runs.partition_point(|r| r.out() <= frame);
        let Some(run) = k.checked_sub(1).and_then(|k| self.runs.get(k)) else {
            return 0.0;
        };
        let c = c.min(self.channels - 1);
        match run {
            Run::Source {
                out,
                len,
                source: s,
            } if frame < out + len => {
                let i = (s + frame - out) as usize * self.channels + c;
                source.get(i).copied().unwrap_or(0.0)
            }
            Run::Rendered { out, samples } => {
                let i = (frame - out) as usize * self.channels + c;
                samples.get(i).copied().unwrap_or(0.0)
            }
            Run::Source { .. } => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::plan::AudioSource;
    use proptest::prelude::*;

    fn piece(out_start: u64, len: u64, start: u64, fade: u32, gain: f32) -> AudioPiece {
        AudioPiece {
            out_start,
            len,
            lead: fade,
            fade_in: fade,
            tail: fade,
            fade_out: fade,
            gain,
            source: AudioSource::Source { start },
        }
    }

    fn layout(pieces: Vec<AudioPiece>, channels: u16) -> AudioLayout {
        let frames = pieces
            .iter()
            .map(|p| p.out_start + p.len)
            .max()
            .unwrap_or(0);
        AudioLayout {
            pieces,
            takes: Vec::new(),
            channels,
            sample_rate: 48_000,
            frames,
        }
    }

    fn whole(l: &AudioLayout, source: &[f32]) -> Vec<f32> {
        super::super::render_layout_span(l, &l.pieces, source, 0, l.frames)
    }

    proptest! {
        /// Cuts of a source (pieces with fades, some at another gain, some silent): every
        /// sample equals the whole render's, and most of a long plain piece is not rendered.
        #[test]
        fn reads_what_the_whole_render_has(
            cuts in proptest::collection::vec((1u64..20_000, 0u64..40_000, 0u32..300, prop::bool::ANY), 1..6),
            channels in 1u16..3,
        ) {
            let source: Vec<f32> = (0..60_000 * channels as usize)
                .map(|i| ((i as f32) * 0.013).sin())
                .collect();
            let mut out = 0;
            let pieces: Vec<AudioPiece> = cuts
                .iter()
                .map(|&(len, start, fade, loud)| {
                    let p = piece(out, len, start, fade, if loud { 1.0 } else { 0.7 });
                    out += len;
                    p
                })
                .collect();
            let l = layout(pieces, channels);
            let want = whole(&l, &source);
            let got = EditAudio::new(&l, &source);
            prop_assert_eq!(got.frames(), l.frames);
            for f in 0..l.frames {
                for c in 0..channels as usize {
                    let w = want[f as usize * channels as usize + c];
                    prop_assert_eq!(got.sample(&source, f, c), w, "frame {} channel {}", f, c);
                }
            }
            prop_assert_eq!(got.sample(&source, l.frames + 5, 0), 0.0);
        }
    }

    #[test]
    fn a_long_plain_stretch_is_read_not_rendered() {
        let source: Vec<f32> = (0..2_000_000).map(|i| (i % 97) as f32 / 97.0).collect();
        let l = layout(
            vec![
                piece(0, 1_000_000, 0, 0, 1.0),
                piece(1_000_000, 500_000, 1_200_000, 256, 1.0),
            ],
            1,
        );
        let audio = EditAudio::new(&l, &source);
        assert!(
            audio.rendered_samples() < 10_000,
            "{} samples rendered",
            audio.rendered_samples()
        );
        assert_eq!(audio.sample(&source, 123_456, 0), source[123_456]);
        assert_eq!(audio.sample(&source, 1_300_000, 0), source[1_500_000]);
    }
}
