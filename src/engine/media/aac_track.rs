//! An AAC audio track of an MP4 being written: interleaved `f32` samples in, encoder-sized
//! frames out, packets muxed as they come. Shared by [`super::Mp4Writer`] (everything
//! encoded) and [`super::SplicedMp4Writer`] (video copied where it can be).

use ff::util::channel_layout::ChannelLayout;
use ffmpeg_next as ff;
use std::path::Path;

use super::{AudioSettings, MediaError};

pub(crate) struct AacTrack {
    encoder: ff::encoder::Audio,
    stream_index: usize,
    channels: usize,
    frame_size: usize,
    /// Samples waiting for a full encoder frame, one buffer per channel.
    fifo: Vec<Vec<f32>>,
    next_pts: i64,
}

impl AacTrack {
    /// Add the track's stream to `output` (before its header is written).
    pub(crate) fn open(
        output: &mut ff::format::context::Output,
        a: &AudioSettings,
        dest: &Path,
    ) -> Result<Self, MediaError> {
        let global_header = output
            .format()
            .flags()
            .contains(ff::format::Flags::GLOBAL_HEADER);
        let codec = ff::encoder::find(ff::codec::Id::AAC)
            .ok_or_else(|| MediaError::encode(dest, "FFmpeg was built without an AAC encoder"))?;
        let mut ctx = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .audio()
            .map_err(|e| MediaError::encode(dest, e))?;
        let layout = ChannelLayout::default(i32::from(a.channels));
        ctx.set_rate(a.sample_rate as i32);
        ctx.set_channel_layout(layout);
        ctx.set_format(ff::format::Sample::F32(ff::format::sample::Type::Planar));
        ctx.set_bit_rate(a.bit_rate);
        ctx.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        if global_header {
            ctx.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        // The "fast" coder: twice as fast as the default "twoloop" (71 s of stereo: 0.97 s
        // against 1.83 s here) at the same bit rate; exports re-encode all of the audio.
        let mut opts = ff::Dictionary::new();
        opts.set("aac_coder", "fast");
        let encoder = ctx
            .open_as_with(codec, opts)
            .map_err(|e| MediaError::encode(dest, format!("opening the AAC encoder: {e}")))?;
        let frame_size = (encoder.frame_size() as usize).max(1);
        let mut stream = output
            .add_stream(codec)
            .map_err(|e| MediaError::encode(dest, e))?;
        stream.set_parameters(&encoder);
        stream.set_time_base(ff::Rational::new(1, a.sample_rate as i32));
        Ok(Self {
            encoder,
            stream_index: stream.index(),
            channels: a.channels as usize,
            frame_size,
            fifo: vec![Vec::new(); a.channels as usize],
            next_pts: 0,
        })
    }

    /// Queue interleaved samples and encode every full frame.
    pub(crate) fn send(
        &mut self,
        output: &mut ff::format::context::Output,
        interleaved: &[f32],
        dest: &Path,
    ) -> Result<(), MediaError> {
        for (i, s) in interleaved.iter().enumerate() {
            self.fifo[i % self.channels].push(*s);
        }
        self.encode_frames(output, false, dest)
    }

    /// Encode what is left, flush the encoder and mux its last packets.
    pub(crate) fn finish(
        &mut self,
        output: &mut ff::format::context::Output,
        dest: &Path,
    ) -> Result<(), MediaError> {
        self.encode_frames(output, true, dest)?;
        self.encoder
            .send_eof()
            .map_err(|e| MediaError::encode(dest, e))?;
        self.drain(output, dest)
    }

    fn encode_frames(
        &mut self,
        output: &mut ff::format::context::Output,
        flush: bool,
        dest: &Path,
    ) -> Result<(), MediaError> {
        let mut sink = self.muxer(output, dest);
        self.encode_frames_to(flush, dest, &mut sink).map(|_| ())
    }

    fn drain(
        &mut self,
        output: &mut ff::format::context::Output,
        dest: &Path,
    ) -> Result<(), MediaError> {
        let mut sink = self.muxer(output, dest);
        self.drain_to(&mut sink).map(|_| ())
    }

    /// A packet sink that muxes into `output` (rescaled to the track's stream time base).
    fn muxer<'o>(
        &self,
        output: &'o mut ff::format::context::Output,
        dest: &'o Path,
    ) -> impl FnMut(ff::Packet) -> Result<bool, MediaError> + 'o {
        let (index, enc_tb) = (self.stream_index, self.encoder.time_base());
        let stream_tb = output
            .stream(index)
            .map(|s| s.time_base())
            .unwrap_or(enc_tb);
        move |mut packet: ff::Packet| {
            packet.set_stream(index);
            packet.rescale_ts(enc_tb, stream_tb);
            packet
                .write_interleaved(output)
                .map_err(|e| MediaError::encode(dest, e))?;
            Ok(true)
        }
    }

    /// Encode the full frames waiting (and the rest when `flush`), each packet to `sink`
    /// (which returns false to stop). Returns false when the sink stopped.
    fn encode_frames_to(
        &mut self,
        flush: bool,
        dest: &Path,
        sink: &mut dyn FnMut(ff::Packet) -> Result<bool, MediaError>,
    ) -> Result<bool, MediaError> {
        loop {
            let available = self.fifo.first().map_or(0, Vec::len);
            let n = if available >= self.frame_size {
                self.frame_size
            } else if flush && available > 0 {
                available
            } else {
                return Ok(true);
            };
            let layout = ChannelLayout::default(self.channels as i32);
            let mut frame = ff::frame::Audio::new(
                ff::format::Sample::F32(ff::format::sample::Type::Planar),
                n,
                layout,
            );
            frame.set_rate(self.encoder.rate());
            for (ch, buf) in self.fifo.iter_mut().enumerate() {
                let plane = frame.data_mut(ch);
                for (dst, s) in plane.chunks_exact_mut(4).zip(buf.drain(..n)) {
                    dst.copy_from_slice(&s.to_ne_bytes());
                }
            }
            frame.set_pts(Some(self.next_pts));
            self.next_pts += n as i64;
            self.encoder
                .send_frame(&frame)
                .map_err(|e| MediaError::encode(dest, e))?;
            if !self.drain_to(sink)? {
                return Ok(false);
            }
        }
    }

    fn drain_to(
        &mut self,
        sink: &mut dyn FnMut(ff::Packet) -> Result<bool, MediaError>,
    ) -> Result<bool, MediaError> {
        let mut packet = ff::Packet::empty();
        while self.encoder.receive_packet(&mut packet).is_ok() {
            if !sink(std::mem::replace(&mut packet, ff::Packet::empty()))? {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// Packets the worker has encoded, or why it stopped.
type Encoded = Result<ff::Packet, MediaError>;

/// Most packets (~1024 samples each) the worker runs ahead of the muxer: about 95 s of
/// 44.1 kHz audio, under 2 MB.
const AHEAD: usize = 4096;

/// Samples the worker takes from its feed at a time (per channel).
const CHUNK: u64 = 1 << 16;

/// The AAC track of an output, encoded on its own thread from an [`AudioFeed`] while the
/// caller copies and encodes video: the muxer takes the packets as the video reaches them.
pub(crate) struct AudioWorker {
    stream_index: usize,
    time_base: ff::Rational,
    rx: std::sync::mpsc::Receiver<Encoded>,
    pending: Option<ff::Packet>,
    done: bool,
    handle: Option<std::thread::JoinHandle<()>>,
}

/// What an audio thread runs: it hands each packet to the sink it is given (which says
/// false when the writer went away).
type Produce = Box<
    dyn FnOnce(&mut dyn FnMut(ff::Packet) -> Result<bool, MediaError>) -> Result<(), MediaError>
        + Send,
>;

impl AudioWorker {
    /// Add the track to `output` (before its header) and start encoding `feed`.
    pub(crate) fn spawn(
        output: &mut ff::format::context::Output,
        a: &AudioSettings,
        dest: &Path,
        mut feed: Box<dyn super::AudioFeed + Send>,
    ) -> Result<Self, MediaError> {
        let mut track = AacTrack::open(output, a, dest)?;
        let time_base = track.encoder.time_base();
        let stream_index = track.stream_index;
        let path = dest.to_path_buf();
        let produce: Produce = Box::new(move |send| {
            let mut taken = 0u64;
            loop {
                let samples = feed.take_until(taken + CHUNK)?;
                if samples.is_empty() {
                    break;
                }
                taken += (samples.len() / track.channels.max(1)) as u64;
                for (i, s) in samples.iter().enumerate() {
                    track.fifo[i % track.channels].push(*s);
                }
                if !track.encode_frames_to(false, &path, send)? {
                    return Ok(()); // the writer went away
                }
            }
            track.encode_frames_to(true, &path, send)?;
            track
                .encoder
                .send_eof()
                .map_err(|e| MediaError::encode(&path, e))?;
            track.drain_to(send)?;
            Ok(())
        });
        Self::start(stream_index, time_base, produce, dest)
    }

    /// Add a track with the source's audio format to `output` (before its header) and start
    /// writing `splice`'s copied and encoded packets.
    pub(crate) fn copying(
        output: &mut ff::format::context::Output,
        splice: super::audio_splice::AudioSplice,
        dest: &Path,
    ) -> Result<Self, MediaError> {
        let params = splice
            .packets
            .parameters()
            .ok_or_else(|| MediaError::encode(dest, "the source's audio stream went away"))?;
        let time_base = ff::Rational::new(1, splice.packets.sample_rate() as i32);
        let stream_index = {
            let mut stream = output
                .add_stream(None::<ff::Codec>)
                .map_err(|e| MediaError::encode(dest, e))?;
            stream.set_parameters(params);
            super::codec_record::clear_codec_tag(&mut stream);
            stream.set_time_base(time_base);
            stream.index()
        };
        let path = dest.to_path_buf();
        let produce: Produce = Box::new(move |send| splice.produce(&path, send));
        Self::start(stream_index, time_base, produce, dest)
    }

    fn start(
        stream_index: usize,
        time_base: ff::Rational,
        produce: Produce,
        dest: &Path,
    ) -> Result<Self, MediaError> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Encoded>(AHEAD);
        let handle = std::thread::Builder::new()
            .name("retake-audio".into())
            .spawn(move || {
                let mut send = |p: ff::Packet| Ok(tx.send(Ok(p)).is_ok());
                if let Err(e) = produce(&mut send) {
                    let _ = tx.send(Err(e));
                }
            })
            .map_err(|e| MediaError::encode(dest, format!("starting the audio encoder: {e}")))?;
        Ok(Self {
            stream_index,
            time_base,
            rx,
            pending: None,
            done: false,
            handle: Some(handle),
        })
    }

    /// Mux every packet that starts before sample `until` (all of them for `u64::MAX`).
    pub(crate) fn write_until(
        &mut self,
        output: &mut ff::format::context::Output,
        until: u64,
        dest: &Path,
    ) -> Result<(), MediaError> {
        let stream_tb = output
            .stream(self.stream_index)
            .map(|s| s.time_base())
            .unwrap_or(self.time_base);
        loop {
            let packet = match self.pending.take() {
                Some(p) => p,
                None if self.done => return Ok(()),
                None => match self.rx.recv() {
                    Ok(Ok(p)) => p,
                    Ok(Err(e)) => return Err(e),
                    Err(_) => {
                        self.done = true;
                        return Ok(());
                    }
                },
            };
            if packet.pts().is_some_and(|t| t >= 0 && t as u64 >= until) {
                self.pending = Some(packet);
                return Ok(());
            }
            let mut packet = packet;
            packet.set_stream(self.stream_index);
            packet.rescale_ts(self.time_base, stream_tb);
            packet
                .write_interleaved(output)
                .map_err(|e| MediaError::encode(dest, e))?;
        }
    }
}

impl Drop for AudioWorker {
    fn drop(&mut self) {
        // Unblock a worker waiting on a full channel, then wait for it.
        while self.rx.try_recv().is_ok() {}
        drop(std::mem::replace(
            &mut self.rx,
            std::sync::mpsc::sync_channel(0).1,
        ));
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
