//! The source's audio packets, for an export that copies the sound where it is unedited:
//! which codecs can be spliced (AAC-LC; MPEG-1 Layer III), where each packet's samples fall
//! in the decoded audio the plan reads (the decoder's sample count, not the container's
//! timestamps: a concatenation's joins overlap them), and the packets themselves.

use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::error::open_input;
use super::MediaError;

/// The audio codecs a splice can continue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpliceCodec {
    /// AAC Low Complexity (1024 samples a packet).
    AacLc,
    /// MPEG-1 Layer III (1152 samples a packet), bit rate in bit/s (its first frame's).
    Mp3 { bit_rate: u32 },
}

/// One source packet.
#[derive(Debug, Clone, Copy)]
struct Entry {
    /// Its container timestamp (stream time base), to find it again.
    pts: i64,
    /// Where its first sample falls in the decoded audio (negative: priming the decoder
    /// drops).
    at: i64,
    /// Whether all its samples are played (no start or end trimming).
    whole: bool,
}

pub struct AudioPackets {
    path: PathBuf,
    input: ff::format::context::Input,
    stream_index: usize,
    codec: SpliceCodec,
    sample_rate: u32,
    channels: u16,
    frame: u64,
    entries: Vec<Entry>,
    /// Index of the entry the demuxer returns next, when known.
    cursor: Option<usize>,
}

/// The (start, end) trimming a packet's side data asks of the decoder.
pub(super) fn trimming(packet: &ff::Packet) -> (u32, u32) {
    for sd in packet.side_data() {
        if sd.kind() == ff::packet::side_data::Type::SkipSamples {
            let d = sd.data();
            if d.len() >= 8 {
                let start = u32::from_le_bytes([d[0], d[1], d[2], d[3]]);
                let end = u32::from_le_bytes([d[4], d[5], d[6], d[7]]);
                return (start, end);
            }
        }
    }
    (0, 0)
}

impl AudioPackets {
    /// The audio of `path` ready for splicing, or why it cannot be (`Ok(Err)`: the export
    /// encodes all of the audio instead). `rate`/`channels` are the plan's.
    pub fn open(path: &Path, rate: u32, channels: u16) -> Result<Result<Self, String>, MediaError> {
        let mut input = open_input(path)?;
        let video_start_s = super::audio::video_start_s(&input);
        let Some(stream) = input.streams().best(ff::media::Type::Audio) else {
            return Ok(Err("it has no audio".into()));
        };
        let time_base = f64::from(stream.time_base());
        let stream_index = stream.index();
        let params = stream.parameters();
        let (profile, src_rate, src_channels) = super::codec_record::audio_facts(&params);
        let id = params.id();
        drop(params);
        if src_rate as u32 != rate || src_channels as u16 != channels {
            return Ok(Err(format!(
                "its audio is {src_rate} Hz × {src_channels}, the plan's {rate} Hz × {channels}"
            )));
        }
        let (codec, frame) = match id {
            ff::codec::Id::AAC if profile == ff::ffi::FF_PROFILE_AAC_LOW => {
                (SpliceCodec::AacLc, 1024)
            }
            ff::codec::Id::AAC => {
                return Ok(Err(
                    "its AAC is not the Low Complexity profile (HE-AAC cannot be continued)".into(),
                ))
            }
            ff::codec::Id::MP3 => (SpliceCodec::Mp3 { bit_rate: 0 }, 1152),
            other => {
                return Ok(Err(format!(
                    "its {} audio cannot be continued",
                    other.name()
                )))
            }
        };
        let mut entries = Vec::new();
        let mut at = 0i64;
        let mut mp3_rate = None;
        let mut packet = ff::Packet::empty();
        loop {
            match super::read_packet::read_packet(&mut packet, &mut input) {
                Ok(()) if packet.stream() == stream_index => {
                    let Some(pts) = packet.pts().or(packet.dts()) else {
                        return Ok(Err("an audio packet has no timestamp".into()));
                    };
                    if let SpliceCodec::Mp3 { .. } = codec {
                        let Some(h) = packet.data().and_then(super::mp3_frame::Header::parse)
                        else {
                            return Ok(Err("its MP3 is not MPEG-1 Layer III throughout".into()));
                        };
                        mp3_rate.get_or_insert(h.bitrate());
                    }
                    let (skip, discard) = trimming(&packet);
                    entries.push(Entry {
                        pts,
                        at: at - i64::from(skip),
                        whole: skip == 0 && discard == 0,
                    });
                    at += frame as i64 - i64::from(skip) - i64::from(discard);
                }
                Ok(()) => {}
                Err(ff::Error::Eof) => break,
                Err(e) => {
                    return Err(MediaError::damaged(
                        path,
                        format!("reading an audio packet: {e}"),
                    ))
                }
            }
        }
        // The encoder of MP3 pieces takes the frames' own rate (the stream's is an average).
        let codec = match (codec, mp3_rate) {
            (SpliceCodec::Mp3 { .. }, Some(r)) => SpliceCodec::Mp3 { bit_rate: r },
            (c, _) => c,
        };
        if entries.windows(2).any(|w| w[1].pts <= w[0].pts) {
            return Ok(Err("its audio timestamps do not increase".into()));
        }
        // Where its first sample plays against the video: `AudioReader` places a track that
        // starts later (or earlier: a concatenation's MP3 whose priming is not marked) by it,
        // so the index moves the same way and sample `s` here is sample `s` of the decoded
        // audio.
        if let Some(first) = entries.first() {
            let start_s = first.pts as f64 * time_base - first.at as f64 / f64::from(rate);
            let lead = ((start_s - video_start_s) * f64::from(rate)).round() as i64;
            for e in &mut entries {
                e.at += lead;
            }
        }
        Ok(Ok(Self {
            path: path.to_path_buf(),
            input,
            stream_index,
            codec,
            sample_rate: rate,
            channels,
            frame,
            entries,
            cursor: None,
        }))
    }

    pub fn codec(&self) -> SpliceCodec {
        self.codec
    }

    /// Samples per packet.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    pub fn channels(&self) -> u16 {
        self.channels
    }

    /// Where the first packet's samples start in the decoded audio (≤ 0).
    pub fn first(&self) -> i64 {
        self.entries.first().map_or(0, |e| e.at.min(0))
    }

    fn index_at(&self, at: i64) -> Option<usize> {
        let i = self.entries.partition_point(|e| e.at < at);
        (self.entries.get(i)?.at == at).then_some(i)
    }

    /// Whether a packet whose samples all play starts at decoded sample `at` (the first
    /// packet may be priming the decoder drops).
    pub fn has(&self, at: i64) -> bool {
        self.index_at(at)
            .is_some_and(|i| self.entries[i].whole || (i == 0 && at < 0))
    }

    /// Decoded samples of all packets.
    pub fn samples(&self) -> u64 {
        self.entries
            .last()
            .map_or(0, |e| (e.at + self.frame as i64).max(0) as u64)
    }

    /// Every packet as one copy, when they follow each other without a gap or overlap
    /// (an unedited render: the output's audio is the source's, trimming and all but the
    /// last packet's end trim, which plays out in full).
    pub fn whole_run(&self) -> Option<crate::timeline::audio_copy::AudioRun> {
        let first = self.entries.first()?.at;
        let n = self.frame as i64;
        let last = self.entries.len() - 1;
        let contiguous = self
            .entries
            .iter()
            .enumerate()
            .all(|(k, e)| e.at == first + k as i64 * n && (e.whole || k == 0 || k == last));
        contiguous.then_some(crate::timeline::audio_copy::AudioRun::Copy {
            out: first,
            source: first,
            count: self.entries.len(),
        })
    }

    /// The start of the packet that holds decoded sample `s` (for the grid near `s`).
    pub fn packet_start(&self, s: i64) -> i64 {
        let i = self.entries.partition_point(|e| e.at <= s);
        self.entries.get(i.saturating_sub(1)).map_or(0, |e| e.at)
    }

    /// The stream's codec parameters (for the output's track).
    pub fn parameters(&self) -> Option<ff::codec::Parameters> {
        self.input.stream(self.stream_index).map(|s| s.parameters())
    }

    /// The data of the `count` packets that start at decoded sample `at`, and of the
    /// `before` packets before them (first), in order.
    pub fn read(
        &mut self,
        at: i64,
        count: usize,
        before: usize,
    ) -> Result<Vec<Vec<u8>>, MediaError> {
        let Some(first) = self.index_at(at) else {
            return Err(self.mismatch(format!("no audio packet starts at sample {at}")));
        };
        let from = first.saturating_sub(before);
        let want = first + count - from;
        if self.cursor != Some(from) {
            let ts = self.entries[from].pts;
            let ok = super::codec_record::seek_stream(&mut self.input, self.stream_index, ts);
            if !ok {
                return Err(self.mismatch(format!("seeking the audio to {ts} failed")));
            }
        }
        let mut out = Vec::with_capacity(want);
        let mut packet = ff::Packet::empty();
        while out.len() < want {
            match super::read_packet::read_packet(&mut packet, &mut self.input) {
                Ok(()) if packet.stream() == self.stream_index => {
                    let pts = packet.pts().or(packet.dts()).unwrap_or(i64::MIN);
                    let expected = self.entries[from + out.len()].pts;
                    if pts < expected && out.is_empty() {
                        continue; // the seek landed before it
                    }
                    if pts != expected {
                        self.cursor = None;
                        return Err(self.mismatch(format!(
                            "audio packet at {pts} where {expected} was expected"
                        )));
                    }
                    out.push(packet.data().unwrap_or(&[]).to_vec());
                }
                Ok(()) => {}
                Err(ff::Error::Eof) => {
                    self.cursor = None;
                    return Err(self.mismatch("the audio ended early".into()));
                }
                Err(e) => {
                    self.cursor = None;
                    return Err(MediaError::damaged(
                        &self.path,
                        format!("reading an audio packet: {e}"),
                    ));
                }
            }
        }
        self.cursor = Some(from + want);
        Ok(out)
    }

    fn mismatch(&self, detail: String) -> MediaError {
        MediaError::StreamCopy {
            path: self.path.clone(),
            detail,
        }
    }
}
