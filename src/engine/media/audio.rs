//! `AudioReader`: the audio track decoded and resampled to a chosen rate and channel count,
//! as interleaved `f32`, chunk by chunk (16 kHz mono for analysis, the source layout for
//! export).

use ff::util::channel_layout::ChannelLayout;
use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::error::open_input;
use super::MediaError;

/// Interleaved `f32` samples in `[-1, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct AudioSamples {
    pub sample_rate: u32,
    pub channels: u16,
    pub data: Vec<f32>,
}

impl AudioSamples {
    /// Number of sample frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.data.len() / self.channels.max(1) as usize
    }

    pub fn duration_s(&self) -> f64 {
        self.frames() as f64 / self.sample_rate.max(1) as f64
    }
}

pub struct AudioReader {
    path: PathBuf,
    input: ff::format::context::Input,
    decoder: ff::decoder::Audio,
    resampler: Option<ff::software::resampling::Context>,
    stream_index: usize,
    out_rate: u32,
    out_channels: u16,
    source_rate: u32,
    source_channels: u16,
    eof_sent: bool,
    flushed: bool,
    /// Where the video starts ([`video_start_s`]) and the audio stream's time base.
    video_start_s: f64,
    time_base: f64,
    /// The time of the first sample the decoder keeps, once its packet was read.
    first_s: Option<f64>,
    /// The first chunk, decoded to learn where the track starts, not yet handed out.
    held: Option<AudioSamples>,
    /// Whether the lead is known (the first chunk was decoded).
    placed: bool,
    /// Sample frames of silence still to hand out before the decoded audio (the track starts
    /// after the video), or decoded frames still to drop (it starts before).
    lead_silence: u64,
    lead_drop: u64,
}

/// When the best video stream of `input` shows its first frame, seconds (0 when unknown):
/// time 0 of a project. An audio track is placed against it by the time of its first
/// decoded sample (after the decoder's skipped priming), so a track that starts later (its
/// own edit list, `-itsoffset`) starts later in the project too.
pub(crate) fn video_start_s(input: &ff::format::context::Input) -> f64 {
    input
        .streams()
        .best(ff::media::Type::Video)
        .map(|s| (s.start_time(), f64::from(s.time_base())))
        .filter(|(t, _)| *t != ff::ffi::AV_NOPTS_VALUE)
        .map_or(0.0, |(t, tb)| t as f64 * tb)
}

impl AudioReader {
    /// Open the best audio stream of `path`, converting to `rate` Hz and `channels` channels
    /// (`None` keeps the source's). `Ok(None)` when the file has no audio.
    pub fn open(
        path: &Path,
        rate: Option<u32>,
        channels: Option<u16>,
    ) -> Result<Option<Self>, MediaError> {
        let input = open_input(path)?;
        let video_start_s = video_start_s(&input);
        let Some(stream) = input.streams().best(ff::media::Type::Audio) else {
            return Ok(None);
        };
        let stream_index = stream.index();
        let time_base = f64::from(stream.time_base());
        let decoder = ff::codec::context::Context::from_parameters(stream.parameters())
            .and_then(|c| c.decoder().audio())
            .map_err(|e| MediaError::decode(path, "the audio stream", e))?;
        let (source_rate, source_channels) = (decoder.rate(), decoder.channels());
        if source_rate == 0 || source_channels == 0 {
            return Err(MediaError::damaged(
                path,
                "the audio stream has no sample rate",
            ));
        }
        let out_rate = rate.unwrap_or(source_rate);
        Ok(Some(Self {
            path: path.to_path_buf(),
            input,
            decoder,
            resampler: None,
            stream_index,
            out_rate,
            out_channels: channels.unwrap_or(source_channels),
            source_rate,
            source_channels,
            eof_sent: false,
            flushed: false,
            video_start_s,
            time_base,
            first_s: None,
            held: None,
            placed: false,
            lead_silence: 0,
            lead_drop: 0,
        }))
    }

    pub fn source_rate(&self) -> u32 {
        self.source_rate
    }

    pub fn source_channels(&self) -> u16 {
        self.source_channels
    }

    pub fn out_rate(&self) -> u32 {
        self.out_rate
    }

    pub fn out_channels(&self) -> u16 {
        self.out_channels
    }

    /// The next chunk of converted samples, or `None` at the end of the track. Sample 0 is
    /// at the video's first frame ([`video_start_s`]).
    pub fn next_chunk(&mut self) -> Result<Option<AudioSamples>, MediaError> {
        let ch = usize::from(self.out_channels.max(1));
        if !self.placed {
            self.held = self.next_decoded()?;
            self.placed = true;
            let lead_s = self.first_s.map_or(0.0, |t| t - self.video_start_s);
            let lead = (lead_s * f64::from(self.out_rate)).round() as i64;
            self.lead_silence = lead.max(0) as u64;
            self.lead_drop = (-lead).max(0) as u64;
        }
        if self.lead_silence > 0 {
            let n = self.lead_silence.min(4096);
            self.lead_silence -= n;
            return Ok(Some(self.samples(vec![0.0; n as usize * ch])));
        }
        loop {
            let next = match self.held.take() {
                Some(c) => Some(c),
                None => self.next_decoded()?,
            };
            let Some(mut chunk) = next else {
                return Ok(None);
            };
            if self.lead_drop > 0 {
                let n = (self.lead_drop as usize).min(chunk.data.len() / ch);
                chunk.data.drain(..n * ch);
                self.lead_drop -= n as u64;
                if chunk.data.is_empty() {
                    continue;
                }
            }
            return Ok(Some(chunk));
        }
    }

    fn next_decoded(&mut self) -> Result<Option<AudioSamples>, MediaError> {
        loop {
            let mut frame = ff::frame::Audio::empty();
            match self.decoder.receive_frame(&mut frame) {
                Ok(()) => {
                    let data = self.convert(&mut frame)?;
                    if !data.is_empty() {
                        return Ok(Some(self.samples(data)));
                    }
                }
                Err(ff::Error::Eof) => {
                    if self.flushed {
                        return Ok(None);
                    }
                    self.flushed = true;
                    let data = self.flush_resampler()?;
                    if !data.is_empty() {
                        return Ok(Some(self.samples(data)));
                    }
                    return Ok(None);
                }
                Err(ff::Error::Other { errno }) if errno == ff::ffi::EAGAIN => self.feed()?,
                Err(e) => return Err(MediaError::decode(&self.path, "audio", e)),
            }
        }
    }

    /// Decode the whole track (for analysis; 16 kHz mono is 64 kB per second).
    pub fn read_all(mut self) -> Result<AudioSamples, MediaError> {
        let mut data = Vec::new();
        while let Some(chunk) = self.next_chunk()? {
            data.extend_from_slice(&chunk.data);
        }
        Ok(self.samples(data))
    }

    fn samples(&self, data: Vec<f32>) -> AudioSamples {
        AudioSamples {
            sample_rate: self.out_rate,
            channels: self.out_channels,
            data,
        }
    }

    fn feed(&mut self) -> Result<(), MediaError> {
        let mut packet = ff::Packet::empty();
        loop {
            match super::read_packet::read_packet(&mut packet, &mut self.input) {
                Ok(()) if packet.stream() == self.stream_index => {
                    if self.first_s.is_none() {
                        // The first sample the decoder keeps: the packet's time plus the
                        // priming its side data asks to skip (the frames' own timestamps
                        // are not moved by it here).
                        let skip = super::audio_packets::trimming(&packet).0;
                        self.first_s = packet.pts().or(packet.dts()).map(|p| {
                            p as f64 * self.time_base
                                + f64::from(skip) / f64::from(self.source_rate)
                        });
                    }
                    return match self.decoder.send_packet(&packet) {
                        Ok(()) | Err(ff::Error::InvalidData) => Ok(()),
                        Err(e) => Err(MediaError::decode(&self.path, "an audio packet", e)),
                    };
                }
                Ok(()) => continue,
                Err(ff::Error::Eof) => {
                    if !self.eof_sent {
                        self.eof_sent = true;
                        self.decoder
                            .send_eof()
                            .map_err(|e| MediaError::decode(&self.path, "the end of audio", e))?;
                    }
                    return Ok(());
                }
                Err(e) => {
                    return Err(MediaError::damaged(
                        &self.path,
                        format!("reading an audio packet: {e}"),
                    ))
                }
            }
        }
    }

    fn out_format() -> ff::format::Sample {
        ff::format::Sample::F32(ff::format::sample::Type::Packed)
    }

    fn convert(&mut self, frame: &mut ff::frame::Audio) -> Result<Vec<f32>, MediaError> {
        // Not cloned: ffmpeg-next's clone allocates by layout, which may be empty here.
        if frame.channel_layout().is_empty() {
            // PCM in WAV often declares no layout; the decoder still knows the channel count.
            frame.set_channel_layout(ChannelLayout::default(i32::from(self.source_channels)));
        }
        if self.resampler.is_none() {
            let r = ff::software::resampling::Context::get(
                frame.format(),
                frame.channel_layout(),
                frame.rate(),
                Self::out_format(),
                ChannelLayout::default(i32::from(self.out_channels)),
                self.out_rate,
            )
            .map_err(|e| MediaError::decode(&self.path, "audio (resampler)", e))?;
            self.resampler = Some(r);
        }
        let capacity =
            frame.samples() * self.out_rate as usize / frame.rate().max(1) as usize + 256;
        let mut out = self.out_frame(capacity);
        if let Some(r) = self.resampler.as_mut() {
            r.run(frame, &mut out)
                .map_err(|e| MediaError::decode(&self.path, "audio (resampling)", e))?;
        }
        Ok(self.interleaved(&out))
    }

    fn flush_resampler(&mut self) -> Result<Vec<f32>, MediaError> {
        let mut data = Vec::new();
        while self.resampler.is_some() {
            let mut out = self.out_frame(4096);
            let Some(r) = self.resampler.as_mut() else {
                break;
            };
            r.flush(&mut out)
                .map_err(|e| MediaError::decode(&self.path, "audio (resampler flush)", e))?;
            if out.samples() == 0 {
                break;
            }
            data.extend(self.interleaved(&out));
        }
        Ok(data)
    }

    fn out_frame(&self, capacity: usize) -> ff::frame::Audio {
        let mut out = ff::frame::Audio::new(
            Self::out_format(),
            capacity,
            ChannelLayout::default(i32::from(self.out_channels)),
        );
        out.set_rate(self.out_rate);
        out
    }

    fn interleaved(&self, out: &ff::frame::Audio) -> Vec<f32> {
        let n = out.samples() * self.out_channels as usize;
        let bytes = out.data(0);
        bytes
            .chunks_exact(4)
            .take(n)
            .map(|b| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
}
