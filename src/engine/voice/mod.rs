//! Audio for a plan (DESIGN step 10): the kept original audio and the speaker's own voice
//! for new words, rendered from the plan's [`AudioPiece`]s — source samples, own-voice units
//! time-stretched with WSOLA (pitch kept, [`wsola`]), equal-power cross-fades at every join
//! — plus the measurements planning needs: short-time energy (cuts at quiet points) and
//! loudness (own voice matched to its surroundings).
//!
//! Other voices (espeak-ng TTS timed by its own phoneme events, [`tts`]; a recorded take,
//! aligned) are prepared by [`take`]; their pieces play the take's samples.
//! Must not decide the plan; reads audio only in [`render_project`].

pub mod edit_audio;
pub mod sound_table;
pub mod take;
#[cfg(test)]
mod tests;
pub mod tts;
pub mod units;
pub mod wsola;

use std::ops::Range;

use crate::engine::media::{AudioReader, MediaError};
use crate::engine::project::Project;
use crate::timeline::plan::{AudioPiece, AudioSource, Plan};

#[derive(Debug, thiserror::Error)]
pub enum VoiceError {
    #[error("the plan wants {want_rate} Hz × {want_ch} channels, the source audio given is {got_rate} Hz × {got_ch}")]
    Layout {
        want_rate: u32,
        want_ch: u16,
        got_rate: u32,
        got_ch: u16,
    },
    #[error(transparent)]
    Media(#[from] MediaError),
}

/// Mono mix of interleaved audio.
pub fn mono(interleaved: &[f32], channels: u16) -> Vec<f32> {
    let ch = channels.max(1) as usize;
    interleaved
        .chunks_exact(ch)
        .map(|f| f.iter().sum::<f32>() / ch as f32)
        .collect()
}

/// The mono mix of interleaved audio, computed where it is read: a plan reads the mix near
/// its edits only, so a long video's mix is never made whole. Sample `i` is what [`mono`]
/// has at `i`.
#[derive(Debug, Clone, Copy)]
pub struct MonoView<'a> {
    interleaved: &'a [f32],
    channels: usize,
}

impl<'a> MonoView<'a> {
    pub fn new(interleaved: &'a [f32], channels: u16) -> Self {
        Self {
            interleaved,
            channels: usize::from(channels.max(1)),
        }
    }

    /// Sample frames.
    pub fn len(&self) -> usize {
        self.interleaved.len() / self.channels
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The mix over sample frames `range` (clamped to the audio).
    pub fn samples(&self, range: Range<usize>) -> impl Iterator<Item = f32> + 'a {
        let ch = self.channels;
        let (a, b) = (range.start.min(self.len()), range.end.min(self.len()));
        self.interleaved[a * ch..b.max(a) * ch]
            .chunks_exact(ch)
            .map(move |f| f.iter().sum::<f32>() / ch as f32)
    }
}

/// Short-time energy of a mono signal (or of a stretch of it), by prefix sums.
pub struct Energy {
    /// Prefix sums of squares from sample `offset`.
    prefix: Vec<f64>,
    offset: usize,
    /// Length of the whole signal (windows are clamped to it).
    len: usize,
    window: usize,
}

impl Energy {
    pub fn new(mono: &[f32], window: usize) -> Self {
        Self::near(MonoView::new(mono, 1), 0..mono.len(), window)
    }

    /// The energy of `mono` for positions in `around` only: reads the mix there and half a
    /// window each side (the same values as [`Energy::new`] of the whole mix gives there).
    pub fn near(mono: MonoView<'_>, around: Range<usize>, window: usize) -> Self {
        let window = window.max(1);
        let len = mono.len();
        let offset = around.start.saturating_sub(window / 2).min(len);
        let end = around.end.saturating_add(window.div_ceil(2) + 1).min(len);
        let mut prefix = Vec::with_capacity(end.saturating_sub(offset) + 1);
        prefix.push(0.0);
        let mut acc = 0.0f64;
        for s in mono.samples(offset..end) {
            acc += (s as f64) * (s as f64);
            prefix.push(acc);
        }
        Self {
            prefix,
            offset,
            len,
            window,
        }
    }

    /// Mean square over the window centred on sample `p` (within the stretch it was made for).
    pub fn at(&self, p: usize) -> f64 {
        let a = p.saturating_sub(self.window / 2).min(self.len);
        let b = (p + self.window.div_ceil(2)).min(self.len);
        let known = self.offset + self.prefix.len() - 1;
        let (a, b) = (a.clamp(self.offset, known), b.clamp(self.offset, known));
        if b <= a {
            return 0.0;
        }
        (self.prefix[b - self.offset] - self.prefix[a - self.offset]) / (b - a) as f64
    }

    /// The quietest position in `lo..=hi` (ties: nearest the middle); `None` without audio
    /// or for an empty range.
    pub fn quietest(&self, lo: usize, hi: usize) -> Option<usize> {
        if self.len == 0 || hi < lo {
            return None;
        }
        let mid = (lo + hi) / 2;
        (lo..=hi).min_by(|&a, &b| {
            self.at(a)
                .total_cmp(&self.at(b))
                .then(a.abs_diff(mid).cmp(&b.abs_diff(mid)))
        })
    }
}

/// RMS over the 20 ms blocks of `ranges` that are within 26 dB of the loudest block
/// (speech, not pauses); `None` when there is none.
fn speech_rms(mono: MonoView<'_>, ranges: &[Range<u64>], block: usize) -> Option<f64> {
    let mut blocks = Vec::new();
    for r in ranges {
        let (a, b) = (r.start as usize, (r.end as usize).min(mono.len()));
        let mut i = a;
        while i + block <= b {
            let ms = mono
                .samples(i..i + block)
                .map(|s| (s as f64) * (s as f64))
                .sum::<f64>()
                / block as f64;
            blocks.push(ms);
            i += block;
        }
    }
    let max = blocks.iter().copied().fold(0.0, f64::max);
    if max <= 0.0 {
        return None;
    }
    let loud: Vec<f64> = blocks.into_iter().filter(|&m| m >= max * 0.0025).collect();
    Some((loud.iter().sum::<f64>() / loud.len() as f64).sqrt())
}

/// Gain that brings the speech in `own` to the loudness of the speech in `around`
/// (source sample ranges of the mono mix), limited to ±6 dB; 1 when either is silent.
pub fn loudness_gain(mono: MonoView<'_>, around: &[Range<u64>], own: &[Range<u64>]) -> f32 {
    let block = 320.max(mono.len() / 100_000);
    match (
        speech_rms(mono, around, block),
        speech_rms(mono, own, block),
    ) {
        (Some(a), Some(o)) if o > 0.0 => (a / o).clamp(0.5, 2.0) as f32,
        _ => 1.0,
    }
}

/// Gain that brings speech of another recording (`other`, mono, range `own`) to the
/// loudness of the speech in `around` (source ranges of `mono`); TTS and takes may be far
/// off, so the limit is ±12 dB. 1 when either is silent.
pub fn loudness_gain_from(
    mono: MonoView<'_>,
    around: &[Range<u64>],
    other: &[f32],
    own: Range<u64>,
) -> f32 {
    let block = 320.max(mono.len() / 100_000);
    match (
        speech_rms(mono, around, block),
        speech_rms(MonoView::new(other, 1), &[own], block),
    ) {
        (Some(a), Some(o)) if o > 0.0 => (a / o).clamp(0.25, 4.0) as f32,
        _ => 1.0,
    }
}

/// Renders the plan's audio from the source audio (interleaved, at the plan's rate and
/// channel count): `plan.audio_samples · plan.channels` interleaved samples.
pub fn render(plan: &Plan, source: &[f32]) -> Vec<f32> {
    render_span(plan, source, 0, plan.audio_samples)
}

/// The plan's audio over output sample frames `from..to` only, as [`render`] has it there
/// (`(to − from) · channels` interleaved samples): a smart export encodes just the audio
/// around its edits, so its work does not grow with the video's length.
pub fn render_span(plan: &Plan, source: &[f32], from: u64, to: u64) -> Vec<f32> {
    render_pieces_span(plan, &plan.audio, source, from, to)
}

/// [`render_span`] of `pieces` in place of the plan's own (a smart export's, nudged onto
/// the packet grid); the plan gives the layout, the takes and the length.
pub fn render_pieces_span(
    plan: &Plan,
    pieces: &[AudioPiece],
    source: &[f32],
    from: u64,
    to: u64,
) -> Vec<f32> {
    let layout = edit_audio::AudioLayout {
        pieces: Vec::new(),
        takes: plan.takes.clone(),
        channels: plan.channels,
        sample_rate: plan.sample_rate,
        frames: plan.audio_samples,
    };
    render_layout_span(&layout, pieces, source, from, to)
}

/// [`render_pieces_span`] with the plan's audio facts in `layout` (its own pieces unused).
fn render_layout_span(
    layout: &edit_audio::AudioLayout,
    pieces: &[AudioPiece],
    source: &[f32],
    from: u64,
    to: u64,
) -> Vec<f32> {
    let ch = layout.channels.max(1) as usize;
    let to = to.min(layout.frames).max(from);
    let mut out = vec![0f32; (to - from) as usize * ch];
    for piece in pieces {
        let start = piece.out_start as i64 - piece.lead as i64;
        let n = piece.lead as i64 + piece.len as i64 + piece.tail as i64;
        // The part of the piece's buffer inside the span.
        let (lo, hi) = ((from as i64 - start).max(0), (to as i64 - start).min(n));
        if hi <= lo {
            continue;
        }
        let samples = render_piece(piece, source, &layout.takes, ch, layout.sample_rate, lo..hi);
        for (i, frame) in samples.chunks_exact(ch).enumerate() {
            let o = (start + lo + i as i64 - from as i64) as usize * ch;
            for (c, s) in frame.iter().enumerate() {
                out[o + c] += s;
            }
        }
    }
    out
}

/// Equal-power gain `i` samples into a fade of `n` (rising).
fn rise(i: usize, n: usize) -> f32 {
    (std::f32::consts::FRAC_PI_2 * (i as f32 + 0.5) / n as f32).sin()
}

/// Samples `part` of one piece's buffer (which spans `out_start - lead .. out_start + len +
/// tail`), with gain and fades.
fn render_piece(
    p: &AudioPiece,
    source: &[f32],
    takes: &[crate::timeline::plan::ExternalAudio],
    ch: usize,
    rate: u32,
    part: Range<i64>,
) -> Vec<f32> {
    let n = p.lead as usize + p.len as usize + p.tail as usize;
    let (a, m) = (
        part.start.max(0) as usize,
        (part.end - part.start).max(0) as usize,
    );
    let mut buf = match &p.source {
        AudioSource::Source { start } => {
            read_from(source, *start as i64 - p.lead as i64 + a as i64, m, ch)
        }
        AudioSource::OwnVoice { units, join } => {
            let mut b = vec![0f32; n * ch];
            let voice = own_voice(units, *join as usize, source, ch, rate);
            let off = p.lead as usize * ch;
            for (d, s) in b[off..].iter_mut().zip(&voice) {
                *d = *s;
            }
            b[a * ch..(a + m) * ch].to_vec()
        }
        AudioSource::Take { take, start } => {
            let samples = takes
                .get(*take as usize)
                .map(|t| t.samples.as_slice())
                .unwrap_or(&[]);
            read_from(samples, *start as i64 - p.lead as i64 + a as i64, m, ch)
        }
        AudioSource::Silence => vec![0f32; m * ch],
    };
    let (fi, fo) = (p.fade_in as usize, p.fade_out as usize);
    for (k, frame) in buf.chunks_exact_mut(ch).enumerate() {
        let i = a + k;
        let mut g = p.gain;
        if i < fi {
            g *= rise(i, fi);
        }
        if fo > 0 && i + fo >= n {
            g *= rise(n - 1 - i, fo);
        }
        frame.iter_mut().for_each(|s| *s *= g);
    }
    buf
}

/// `n` sample frames of interleaved `samples` (`ch` channels) from frame `first` on; frames
/// outside it are silence.
fn read_from(samples: &[f32], first: i64, n: usize, ch: usize) -> Vec<f32> {
    let mut b = vec![0f32; n * ch];
    let avail = (samples.len() / ch) as i64;
    let (lo, hi) = (first.max(0), (first + n as i64).min(avail));
    if hi > lo {
        let d = (lo - first) as usize * ch;
        b[d..d + (hi - lo) as usize * ch]
            .copy_from_slice(&samples[lo as usize * ch..hi as usize * ch]);
    }
    b
}

/// Own-voice units stretched to their phone lengths and joined with `join`-sample
/// equal-power cross-fades (each unit but the last runs `join` samples longer, into the next:
/// its last phone is stretched that much more).
fn own_voice(
    units: &[crate::timeline::plan::VoiceUnit],
    join: usize,
    source: &[f32],
    ch: usize,
    rate: u32,
) -> Vec<f32> {
    let total: usize = units.iter().map(|u| u.out_len() as usize).sum();
    let mut out = vec![0f32; (total + join) * ch];
    let mut at = 0usize;
    for (k, u) in units.iter().enumerate() {
        let len = u.out_len() as usize;
        let next = units.get(k + 1).map(|n| n.out_len() as usize);
        let j_out = next.map_or(0, |nl| join.min(len / 2).min(nl / 2));
        let j_in = if k == 0 {
            0
        } else {
            join.min(len / 2).min(units[k - 1].out_len() as usize / 2)
        };
        let a = (u.source_start as usize * ch).min(source.len());
        let b = ((u.source_start + u.source_len()) as usize * ch).min(source.len());
        let mut input = source[a..b].to_vec();
        input.resize(u.source_len() as usize * ch, 0.0);
        // The cross-fade into the next unit is this unit's own ending, stretched a little
        // (reading on past its samples would repeat its last window, doubling a burst).
        let mut phones = u.phones.clone();
        if let Some(last) = phones.last_mut() {
            last[1] += j_out as u64;
        }
        let y = wsola::stretch(&input, ch, &phones, rate);
        let m = y.len() / ch;
        for (i, frame) in y.chunks_exact(ch).enumerate() {
            let mut g = 1.0;
            if i < j_in {
                g *= rise(i, j_in);
            }
            if j_out > 0 && i + j_out >= m {
                g *= rise(m - 1 - i, j_out);
            }
            for (c, s) in frame.iter().enumerate() {
                out[(at + i) * ch + c] += g * s;
            }
        }
        at += len;
    }
    out.truncate(total * ch);
    out
}

/// The plan's audio from the project's source video (decoded at the plan's rate and
/// channel count).
pub fn render_project(plan: &Plan, project: &Project) -> Result<Vec<f32>, VoiceError> {
    let path = project.source_path();
    let source = match AudioReader::open(path, Some(plan.sample_rate), Some(plan.channels))? {
        Some(r) => {
            let a = r.read_all()?;
            if a.sample_rate != plan.sample_rate || a.channels != plan.channels {
                return Err(VoiceError::Layout {
                    want_rate: plan.sample_rate,
                    want_ch: plan.channels,
                    got_rate: a.sample_rate,
                    got_ch: a.channels,
                });
            }
            a.data
        }
        None => Vec::new(),
    };
    Ok(render(plan, &source))
}
