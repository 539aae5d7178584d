//! `SplicedMp4Writer`: an MP4 whose video is the source's own packets where the output
//! shows source frames unchanged, and freshly encoded frames (same codec, size, pixel
//! format and frame rate) between them: smart rendering.
//!
//! How the pieces join into one stream a decoder accepts:
//! - the output track keeps the source's codec record (`avcC`/`hvcC`); each encoded piece
//!   starts with an IDR that carries its own parameter sets in band (no global header),
//!   and each copied piece gets the source's parameter sets back in front of its first
//!   keyframe (an HEVC CRA there becomes a BLA, so decoding starts anew without its leading
//!   pictures, which the copy drops);
//! - encoder output (Annex B) is rewritten to the source's NAL length size;
//! - presentation times are output frame numbers; decode times are the packet's position
//!   minus a fixed delay at least as deep as any piece's reordering, so they increase
//!   across every splice and never pass the presentation time.
//!
//! Audio is encoded (AAC) from an [`AudioFeed`], interleaved as the video goes, so memory
//! stays flat however long the copied pieces are. Written atomically like [`super::Mp4Writer`].

use ffmpeg_next as ff;
use std::path::{Path, PathBuf};

use super::aac_track::AudioWorker;
use super::nal::{annexb_units, cra_as_bla, length_prefixed, NalCodec, SampleFormat};
use super::yuv::ToYuv420;
use super::{AudioReader, AudioSettings, CopySource, MediaError};
use crate::engine::atomic::PendingFile;
use crate::timeline::plan::audio_samples_for_frames;
use crate::timeline::Rational;

/// The least decode-time delay (frames) of the output: enough for the encoders' B-pyramid.
const MIN_DELAY: usize = 4;

/// Where the audio of a spliced output comes from.
pub trait AudioFeed {
    /// Interleaved samples from where the previous call stopped up to sample `until` (per
    /// channel); fewer, or none, at the end of the audio.
    fn take_until(&mut self, until: u64) -> Result<Vec<f32>, MediaError>;
}

/// Audio already in memory (an export's planned audio).
pub struct BufferFeed {
    data: std::sync::Arc<[f32]>,
    channels: usize,
    taken: usize,
}

impl BufferFeed {
    pub fn new(data: std::sync::Arc<[f32]>, channels: u16) -> Self {
        Self {
            data,
            channels: channels.max(1) as usize,
            taken: 0,
        }
    }
}

impl AudioFeed for BufferFeed {
    fn take_until(&mut self, until: u64) -> Result<Vec<f32>, MediaError> {
        let end = (until as usize)
            .saturating_mul(self.channels)
            .min(self.data.len());
        let out = self.data[self.taken.min(end)..end].to_vec();
        self.taken = self.taken.max(end);
        Ok(out)
    }
}

/// A file's audio, decoded as it is needed (an unedited render's copy).
pub struct ReaderFeed {
    reader: AudioReader,
    pending: Vec<f32>,
    done: bool,
    /// Samples (per channel) handed to the encoder so far.
    taken: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl ReaderFeed {
    pub fn new(reader: AudioReader) -> Self {
        Self {
            reader,
            pending: Vec::new(),
            done: false,
            taken: Default::default(),
        }
    }

    /// A counter of the samples (per channel) this feed has handed out, readable after the
    /// feed moved to the encoder's thread.
    pub fn taken(&self) -> std::sync::Arc<std::sync::atomic::AtomicU64> {
        self.taken.clone()
    }
}

impl AudioFeed for ReaderFeed {
    fn take_until(&mut self, until: u64) -> Result<Vec<f32>, MediaError> {
        let channels = self.reader.out_channels().max(1) as usize;
        let want = (until as usize).saturating_mul(channels);
        while self.pending.len() < want && !self.done {
            match self.reader.next_chunk()? {
                Some(chunk) => self.pending.extend_from_slice(&chunk.data),
                None => self.done = true,
            }
        }
        let n = want.min(self.pending.len());
        self.taken
            .fetch_add((n / channels) as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(self.pending.drain(..n).collect())
    }
}

/// The encoder of re-encoded pieces, by codec: visually lossless at a speed that keeps
/// one-word edits quick on two cores. x264 `ultrafast` at CRF 17 against `superfast`, clip-f
/// 20–40 s (508 frames, 2 cores): 1.23 s against 1.82 s, 49.9 dB against 50.2 dB PSNR to the
/// source, twice the bytes — in the re-encoded GOPs only.
fn encoder_for(codec: NalCodec) -> (&'static str, u8, &'static str) {
    match codec {
        NalCodec::H264 => ("libx264", 17, "ultrafast"),
        NalCodec::Hevc => ("libx265", 20, "ultrafast"),
    }
}

struct PieceEncoder {
    encoder: ff::encoder::Video,
    to_yuv: ToYuv420,
    sent: i64,
    received: i64,
}

/// The audio of a spliced output, written on a thread of its own as the video is.
pub enum SpliceAudio {
    /// Encoded (AAC) from a feed.
    Encode(AudioSettings, Box<dyn AudioFeed + Send>),
    /// The source's packets where unedited, the rest encoded in the source's codec.
    Copy(Box<super::audio_splice::AudioSplice>),
}

/// What the writer needs besides the source.
pub struct SpliceSettings {
    pub audio: Option<SpliceAudio>,
    pub metadata: Vec<(String, String)>,
}

pub struct SplicedMp4Writer {
    pending: PendingFile,
    dest: PathBuf,
    output: ff::format::context::Output,
    video_index: usize,
    fps: Rational,
    width: u32,
    height: u32,
    format: SampleFormat,
    /// Decode time = packet position − `delay` (frames).
    delay: i64,
    /// Video packets written so far (the next packet's decode position).
    written: i64,
    /// Output frames placed by finished pieces.
    placed: usize,
    audio: Option<(AudioWorker, u32)>,
    encoder: Option<PieceEncoder>,
    encoding: bool,
}

impl SplicedMp4Writer {
    /// Prepare writing `dest` with `source`'s video stream format.
    pub fn create(
        dest: &Path,
        source: &CopySource,
        settings: SpliceSettings,
    ) -> Result<Self, MediaError> {
        super::init();
        let pending = PendingFile::new(dest).map_err(|e| MediaError::Io {
            path: dest.to_path_buf(),
            source: e,
        })?;
        let mut output = ff::format::output_as(pending.temp_path(), "mp4")
            .map_err(|e| MediaError::encode(dest, e))?;
        let info = source.info();
        let fps = info.fps_rational;
        let params = source
            .stream_parameters()
            .ok_or_else(|| MediaError::encode(dest, "the source's video stream went away"))?;
        let frame_tb = ff::Rational::new(fps.den as i32, fps.num as i32);
        let video_index = {
            let mut stream = output
                .add_stream(None::<ff::Codec>)
                .map_err(|e| MediaError::encode(dest, e))?;
            stream.set_parameters(params);
            stream.set_time_base(frame_tb);
            stream.set_avg_frame_rate(ff::Rational::new(fps.num as i32, fps.den as i32));
            stream.index()
        };
        let audio = match settings.audio {
            Some(SpliceAudio::Encode(a, feed)) => Some((
                AudioWorker::spawn(&mut output, &a, dest, feed)?,
                a.sample_rate,
            )),
            Some(SpliceAudio::Copy(splice)) => {
                let rate = splice.packets.sample_rate();
                Some((AudioWorker::copying(&mut output, *splice, dest)?, rate))
            }
            None => None,
        };
        let mut meta = ff::Dictionary::new();
        for (k, v) in &settings.metadata {
            meta.set(k, v);
        }
        output.set_metadata(meta);
        let mut header_opts = ff::Dictionary::new();
        header_opts.set("movflags", "+faststart+use_metadata_tags");
        output
            .write_header_with(header_opts)
            .map_err(|e| MediaError::encode(dest, format!("writing the MP4 header: {e}")))?;
        Ok(Self {
            pending,
            dest: dest.to_path_buf(),
            output,
            video_index,
            fps,
            width: info.width,
            height: info.height,
            format: source.sample_format().clone(),
            delay: source.reorder_depth().max(MIN_DELAY) as i64,
            written: 0,
            placed: 0,
            audio,
            encoder: None,
            encoding: false,
        })
    }

    /// The file being written.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Output frames written by finished pieces.
    pub fn frames(&self) -> usize {
        self.placed
    }

    /// Copy source frames `first..first + len` (a startable keyframe up to a cut) as the
    /// next output frames.
    pub fn copy(
        &mut self,
        source: &mut CopySource,
        first: u32,
        len: usize,
    ) -> Result<(), MediaError> {
        self.require_no_encoding("copy")?;
        let sets = self.format.parameter_sets.iter().map(Vec::as_slice);
        let mut prefix = Some(
            length_prefixed(sets, self.format.length_size)
                .map_err(|e| MediaError::encode(&self.dest, e))?,
        );
        let (start, length_size) = (self.placed as i64, self.format.length_size);
        let hevc = self.format.codec == NalCodec::Hevc;
        let dest = self.dest.clone();
        source.copy_packets(first, len, |packet, shown| {
            let data = packet.data().unwrap_or(&[]);
            let bytes = match prefix.take() {
                Some(mut bytes) => {
                    let at = bytes.len();
                    bytes.extend_from_slice(data);
                    if hevc {
                        cra_as_bla(&mut bytes[at..], length_size).map_err(|detail| {
                            MediaError::StreamCopy {
                                path: dest.clone(),
                                detail,
                            }
                        })?;
                    }
                    bytes
                }
                None => data.to_vec(),
            };
            let pts = start + (shown - first) as i64;
            self.write_video(&bytes, pts, packet.is_key())
        })?;
        self.placed += len;
        Ok(())
    }

    /// Start an encoded piece: the frames sent until [`Self::end_encode`].
    pub fn begin_encode(&mut self) -> Result<(), MediaError> {
        self.require_no_encoding("begin another encoded piece")?;
        self.encoding = true;
        Ok(())
    }

    /// Encode the next output frame (any pixel format; converted to yuv420p).
    pub fn send_frame(&mut self, frame: &ff::frame::Video) -> Result<(), MediaError> {
        if !self.encoding {
            return Err(MediaError::encode(
                &self.dest,
                "a frame was sent outside an encoded piece",
            ));
        }
        if self.encoder.is_none() {
            self.encoder = Some(self.open_encoder(frame)?);
        }
        let dest = self.dest.clone();
        let Some(e) = self.encoder.as_mut() else {
            return Err(MediaError::encode(&dest, "the encoder is not open"));
        };
        let mut yuv = e.to_yuv.convert(frame, &dest)?;
        yuv.set_pts(Some(e.sent));
        yuv.set_kind(ff::picture::Type::None);
        e.sent += 1;
        e.encoder
            .send_frame(&yuv)
            .map_err(|err| MediaError::encode(&dest, err))?;
        self.drain_encoder()
    }

    /// Encode the next output frame from RGBA8 pixels.
    pub fn send_rgba(&mut self, rgba: &[u8], w: u32, h: u32) -> Result<(), MediaError> {
        let frame = super::frame_from_rgba(rgba, w, h)?;
        self.send_frame(&frame)
    }

    /// Flush the encoded piece into the file.
    pub fn end_encode(&mut self) -> Result<(), MediaError> {
        if !self.encoding {
            return Ok(());
        }
        if let Some(e) = self.encoder.as_mut() {
            e.encoder
                .send_eof()
                .map_err(|err| MediaError::encode(&self.dest, err))?;
        }
        self.drain_encoder()?;
        let frames = match self.encoder.take() {
            Some(e) if e.received != e.sent => {
                return Err(MediaError::encode(
                    &self.dest,
                    format!(
                        "the encoder returned {} packets for {} frames",
                        e.received, e.sent
                    ),
                ))
            }
            Some(e) => e.sent as usize,
            None => 0,
        };
        self.placed += frames;
        self.encoding = false;
        Ok(())
    }

    /// Run `seal` on the finished file before it is moved into place (signing it); what it
    /// writes is what the destination gets.
    pub fn seal_with(&mut self, seal: crate::engine::atomic::Seal) {
        self.pending.seal_with(seal);
    }

    /// Send the rest of the audio, finish the file and move it into place.
    pub fn finish(mut self) -> Result<PathBuf, MediaError> {
        self.end_encode()?;
        if self.written == 0 {
            return Err(MediaError::encode(
                &self.dest,
                "no video frames were written",
            ));
        }
        let dest = self.dest.clone();
        if let Some((worker, _)) = self.audio.as_mut() {
            worker.write_until(&mut self.output, u64::MAX, &dest)?;
        }
        self.output
            .write_trailer()
            .map_err(|e| MediaError::encode(&dest, e))?;
        self.pending.commit().map_err(|e| MediaError::Io {
            path: dest.clone(),
            source: e,
        })?;
        Ok(dest)
    }

    fn require_no_encoding(&self, what: &str) -> Result<(), MediaError> {
        if self.encoding {
            return Err(MediaError::encode(
                &self.dest,
                format!("cannot {what} inside an encoded piece"),
            ));
        }
        Ok(())
    }

    fn open_encoder(&self, first: &ff::frame::Video) -> Result<PieceEncoder, MediaError> {
        let dest = &self.dest;
        let (name, crf, preset) = encoder_for(self.format.codec);
        let codec = ff::encoder::find_by_name(name)
            .ok_or_else(|| MediaError::encode(dest, format!("FFmpeg was built without {name}")))?;
        let mut ctx = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(|e| MediaError::encode(dest, e))?;
        let (num, den) = (self.fps.num as i32, self.fps.den as i32);
        ctx.set_width(self.width);
        ctx.set_height(self.height);
        ctx.set_format(ff::format::Pixel::YUV420P);
        ctx.set_time_base(ff::Rational::new(den, num));
        ctx.set_frame_rate(Some(ff::Rational::new(num, den)));
        ctx.set_color_range(first.color_range());
        ctx.set_colorspace(first.color_space());
        // No global header: parameter sets go in band, in front of each IDR.
        let mut opts = ff::Dictionary::new();
        opts.set("crf", &crf.to_string());
        opts.set("preset", preset);
        if self.format.codec == NalCodec::Hevc {
            opts.set("x265-params", "repeat-headers=1:log-level=error");
        }
        let encoder = ctx
            .open_with(opts)
            .map_err(|e| MediaError::encode(dest, format!("opening {name}: {e}")))?;
        Ok(PieceEncoder {
            encoder,
            to_yuv: ToYuv420::new(self.width, self.height),
            sent: 0,
            received: 0,
        })
    }

    fn drain_encoder(&mut self) -> Result<(), MediaError> {
        let start = self.placed as i64;
        loop {
            let Some(e) = self.encoder.as_mut() else {
                return Ok(());
            };
            let mut packet = ff::Packet::empty();
            if e.encoder.receive_packet(&mut packet).is_err() {
                return Ok(());
            }
            e.received += 1;
            let units = annexb_units(packet.data().unwrap_or(&[]));
            let bytes = length_prefixed(units, self.format.length_size)
                .map_err(|err| MediaError::encode(&self.dest, err))?;
            let pts = start + packet.pts().unwrap_or(0);
            self.write_video(&bytes, pts, packet.is_key())?;
        }
    }

    /// Mux one video packet shown as output frame `pts`, then the audio up to it.
    fn write_video(&mut self, bytes: &[u8], pts: i64, key: bool) -> Result<(), MediaError> {
        let dts = self.written - self.delay;
        if pts < dts {
            return Err(MediaError::StreamCopy {
                path: self.dest.clone(),
                detail: format!(
                    "output frame {pts} would be decoded after it is shown (decode time {dts})"
                ),
            });
        }
        let frame_tb = ff::Rational::new(self.fps.den as i32, self.fps.num as i32);
        let stream_tb = self
            .output
            .stream(self.video_index)
            .map(|s| s.time_base())
            .unwrap_or(frame_tb);
        let mut packet = ff::Packet::copy(bytes);
        packet.set_stream(self.video_index);
        packet.set_pts(Some(pts));
        packet.set_dts(Some(dts));
        packet.set_duration(1);
        if key {
            packet.set_flags(ff::packet::Flags::KEY);
        }
        packet.rescale_ts(frame_tb, stream_tb);
        packet
            .write_interleaved(&mut self.output)
            .map_err(|e| MediaError::encode(&self.dest, e))?;
        self.written += 1;
        self.feed_audio()
    }

    fn feed_audio(&mut self) -> Result<(), MediaError> {
        let frames = self.written.max(0) as u64;
        let Some((worker, rate)) = self.audio.as_mut() else {
            return Ok(());
        };
        let until = audio_samples_for_frames(frames, *rate, self.fps);
        worker.write_until(&mut self.output, until, &self.dest)
    }
}
