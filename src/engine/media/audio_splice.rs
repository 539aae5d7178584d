//! The audio of a smart export: the source's own packets wherever the output plays source
//! audio unchanged on the source's packet grid, and short encoded pieces (the same codec,
//! rate and channels) around each edit — see `timeline::audio_copy` for which is which.
//!
//! An encoded piece starts its encoder a few packets early on the planned audio (which
//! there is the source audio the copy before it played), so the decoder's overlap across
//! the join adds up two encodings of the same sound, and the encoder's delay is taken out
//! so the piece's packets sit exactly on the grid. MP3 pieces are written without a bit
//! reservoir and the first copied MP3 frame after one is rebuilt to need nothing before it
//! ([`super::mp3_frame::self_contained`]).

use ff::util::channel_layout::ChannelLayout;
use ffmpeg_next as ff;
use std::path::Path;
use std::sync::Arc;

use super::audio_packets::{AudioPackets, SpliceCodec};
use super::MediaError;
use crate::timeline::audio_copy::AudioRun;

/// Packets each encoded piece runs its encoder before the first one it keeps.
const WARM_UP: usize = 2;

/// Packets read from the source at a time during a copy.
const CHUNK: usize = 256;

/// The most priming delay an encoder may have for [`span_for`]'s spans
/// (FFmpeg's AAC: 1024; LAME: 1105).
const MAX_DELAY: i64 = 4096;

/// Everything the audio thread needs to write a spliced track.
pub struct AudioSplice {
    pub packets: AudioPackets,
    pub runs: Vec<AudioRun>,
    /// The planned audio (nudged onto the grid) where it is encoded: each span's first
    /// sample frame and its interleaved samples ([`span_for`] of each encoded
    /// run), in order.
    pub spans: Vec<(i64, Arc<[f32]>)>,
}

/// Planned sample frames `[a, b)` an encoded run of `count` packets from sample `out` reads
/// (packets of `n` samples): its warm-up, its encoder's delay and a little after.
pub fn span_for(out: i64, count: usize, n: u64) -> (i64, i64) {
    let n = n as i64;
    (
        out - (WARM_UP as i64 + 1) * n,
        out + (count as i64 + 3) * n + MAX_DELAY,
    )
}

impl AudioSplice {
    /// Copied and encoded packets.
    pub fn counts(&self) -> (usize, usize) {
        self.runs.iter().fold((0, 0), |(c, e), r| match r {
            AudioRun::Copy { count, .. } => (c + count, e),
            AudioRun::Encode { count, .. } => (c, e + count),
        })
    }

    /// Write every run's packets, in order, to `send` (false: the writer went away).
    pub(crate) fn produce(
        mut self,
        dest: &Path,
        send: &mut dyn FnMut(ff::Packet) -> Result<bool, MediaError>,
    ) -> Result<(), MediaError> {
        let n = self.packets.frame() as i64;
        // Where the source the last run copied ends (None after an encoded run): a copy that
        // does not go on from there follows a splice.
        let mut copied_to: Option<i64> = None;
        let runs = std::mem::take(&mut self.runs);
        for (r, run) in runs.into_iter().enumerate() {
            match run {
                AudioRun::Copy { out, source, count } => {
                    let spliced = r > 0 && copied_to != Some(source);
                    let mut done = 0usize;
                    while done < count {
                        let take = CHUNK.min(count - done);
                        let first_after_encode = spliced && done == 0;
                        let before = if first_after_encode && self.is_mp3() {
                            8
                        } else {
                            0
                        };
                        let at = source + done as i64 * n;
                        let mut data = self.packets.read(at, take, before)?;
                        let history: Vec<Vec<u8>> = data.drain(..data.len() - take).collect();
                        if first_after_encode && self.is_mp3() {
                            let refs: Vec<&[u8]> = history.iter().map(Vec::as_slice).collect();
                            let md = super::mp3_frame::main_data(&refs);
                            data[0] = super::mp3_frame::self_contained(&data[0], &md).ok_or_else(
                                || MediaError::StreamCopy {
                                    path: dest.to_path_buf(),
                                    detail: format!(
                                        "the MP3 frame at sample {at} cannot be made to stand alone"
                                    ),
                                },
                            )?;
                        }
                        for (k, bytes) in data.iter().enumerate() {
                            let pts = out + (done + k) as i64 * n;
                            if !send(packet(bytes, pts, n))? {
                                return Ok(());
                            }
                        }
                        done += take;
                    }
                    copied_to = Some(source + count as i64 * n);
                }
                AudioRun::Encode { out, count } => {
                    for (k, bytes) in self.encode(out, count, dest)?.iter().enumerate() {
                        if !send(packet(bytes, out + k as i64 * n, n))? {
                            return Ok(());
                        }
                    }
                    copied_to = None;
                }
            }
        }
        Ok(())
    }

    /// Planned sample `s`, channel `c` (silence outside the spans: before the start and
    /// after the end).
    fn planned(&self, s: i64, c: usize, ch: usize) -> f32 {
        let k = self.spans.partition_point(|(a, _)| *a <= s);
        let Some((a, data)) = k.checked_sub(1).and_then(|k| self.spans.get(k)) else {
            return 0.0;
        };
        data.get((s - a) as usize * ch + c).copied().unwrap_or(0.0)
    }

    fn is_mp3(&self) -> bool {
        matches!(self.packets.codec(), SpliceCodec::Mp3 { .. })
    }

    /// `count` packets of the planned audio from output sample `out`, on the grid.
    fn encode(&self, out: i64, count: usize, dest: &Path) -> Result<Vec<Vec<u8>>, MediaError> {
        let mut encoder = open_encoder(&self.packets, dest)?;
        let n = self.packets.frame() as i64;
        let ch = self.packets.channels().max(1) as usize;
        let delay = super::codec_record::initial_padding(&encoder);
        if !(0..=MAX_DELAY).contains(&delay) {
            return Err(MediaError::StreamCopy {
                path: dest.to_path_buf(),
                detail: format!("the audio encoder's delay is {delay} samples"),
            });
        }
        let frame_size = (encoder.frame_size() as usize).max(1);
        // Input sample i is planned sample i + start: packet WARM_UP decodes to `out`.
        let start = out - WARM_UP as i64 * n + delay;
        let wanted = WARM_UP + count;
        let end = out + count as i64 * n + delay + 2 * n;
        let layout = ChannelLayout::default(ch as i32);
        let mut packets: Vec<Vec<u8>> = Vec::with_capacity(wanted + 4);
        let drain = |e: &mut ff::encoder::Audio, packets: &mut Vec<Vec<u8>>| {
            let mut p = ff::Packet::empty();
            while e.receive_packet(&mut p).is_ok() {
                packets.push(p.data().unwrap_or(&[]).to_vec());
            }
        };
        let mut at = start;
        let mut pts = 0i64;
        while at < end && packets.len() < wanted {
            let len = frame_size.min((end - at) as usize);
            let mut frame = ff::frame::Audio::new(
                ff::format::Sample::F32(ff::format::sample::Type::Planar),
                len,
                layout,
            );
            frame.set_rate(self.packets.sample_rate());
            for c in 0..ch {
                let plane = frame.data_mut(c);
                for (i, dst) in plane.chunks_exact_mut(4).take(len).enumerate() {
                    let v = self.planned(at + i as i64, c, ch);
                    dst.copy_from_slice(&v.to_ne_bytes());
                }
            }
            frame.set_pts(Some(pts));
            pts += len as i64;
            encoder
                .send_frame(&frame)
                .map_err(|e| MediaError::encode(dest, e))?;
            drain(&mut encoder, &mut packets);
            at += len as i64;
        }
        if packets.len() < wanted {
            encoder
                .send_eof()
                .map_err(|e| MediaError::encode(dest, e))?;
            drain(&mut encoder, &mut packets);
        }
        if packets.len() < wanted {
            return Err(MediaError::StreamCopy {
                path: dest.to_path_buf(),
                detail: format!(
                    "the audio encoder gave {} packets for a piece of {wanted}",
                    packets.len()
                ),
            });
        }
        Ok(packets.drain(WARM_UP..wanted).collect())
    }
}

/// An audio packet of `n` samples shown at sample `pts` (time base 1/rate).
fn packet(bytes: &[u8], pts: i64, n: i64) -> ff::Packet {
    let mut p = ff::Packet::copy(bytes);
    p.set_pts(Some(pts));
    p.set_dts(Some(pts));
    p.set_duration(n);
    p
}

/// An encoder whose packets continue `source`'s stream: the same codec, rate, channels
/// and bit rate (MP3 without a bit reservoir).
fn open_encoder(source: &AudioPackets, dest: &Path) -> Result<ff::encoder::Audio, MediaError> {
    let ch = source.channels().max(1);
    let (codec, bit_rate, opts) = match source.codec() {
        SpliceCodec::AacLc => {
            let codec = ff::encoder::find(ff::codec::Id::AAC).ok_or_else(|| {
                MediaError::encode(dest, "FFmpeg was built without an AAC encoder")
            })?;
            (codec, 96_000 * ch as usize, ff::Dictionary::new())
        }
        SpliceCodec::Mp3 { bit_rate } => {
            let codec = ff::encoder::find_by_name("libmp3lame")
                .ok_or_else(|| MediaError::encode(dest, "FFmpeg was built without libmp3lame"))?;
            let mut opts = ff::Dictionary::new();
            opts.set("reservoir", "0");
            (codec, bit_rate as usize, opts)
        }
    };
    let mut ctx = ff::codec::context::Context::new_with_codec(codec)
        .encoder()
        .audio()
        .map_err(|e| MediaError::encode(dest, e))?;
    ctx.set_rate(source.sample_rate() as i32);
    ctx.set_channel_layout(ChannelLayout::default(i32::from(ch)));
    ctx.set_format(ff::format::Sample::F32(ff::format::sample::Type::Planar));
    ctx.set_bit_rate(bit_rate);
    ctx.set_time_base(ff::Rational::new(1, source.sample_rate() as i32));
    ctx.open_as_with(codec, opts)
        .map_err(|e| MediaError::encode(dest, format!("opening the audio encoder: {e}")))
}
