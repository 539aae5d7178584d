//! Audio playback for the viewer: the source's audio, or the edited output's (the plan's
//! audio: its edited parts rendered by `engine::voice`, the rest read from the source as it
//! plays), through the default output device (cpal). Without a
//! device the editor plays silently and says so. The audio callback never blocks: it skips
//! a buffer (silence) when the UI thread holds the state.

use std::sync::{Arc, Mutex};

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

use crate::engine::project::audio_cache::SourceAudio as Samples;
use crate::engine::voice::edit_audio::EditAudio;

/// What is playing.
struct Shared {
    /// The source's samples (mapped from the project's audio cache).
    samples: Arc<Samples>,
    /// The edited output's sound over `samples` (the source's), when an edit plays.
    edit: Option<Arc<EditAudio>>,
    channels: usize,
    rate: u32,
    /// Position in source sample frames.
    pos: f64,
    playing: bool,
}

pub struct AudioOut {
    stream: Option<cpal::Stream>,
    shared: Arc<Mutex<Shared>>,
    device_rate: u32,
    /// One line for the viewer: the device, or why there is no sound.
    pub status: String,
}

impl AudioOut {
    /// The default output device, or a silent player saying why there is none.
    pub fn open() -> Self {
        let shared = Arc::new(Mutex::new(Shared {
            samples: Arc::new(Vec::new().into()),
            edit: None,
            channels: 1,
            rate: 48_000,
            pos: 0.0,
            playing: false,
        }));
        match build_stream(&shared) {
            Ok((stream, rate, name)) => Self {
                stream: Some(stream),
                shared,
                device_rate: rate,
                status: format!("audio: {name}"),
            },
            Err(why) => Self {
                stream: None,
                shared,
                device_rate: 48_000,
                status: format!("no audio output ({why}): playing silently"),
            },
        }
    }

    pub fn available(&self) -> bool {
        self.stream.is_some()
    }

    /// Replace what plays (interleaved `samples` at `rate` with `channels`), keeping the time.
    pub fn set_clip(&self, samples: Arc<Samples>, rate: u32, channels: u16) {
        self.set(samples, None, rate, channels);
    }

    /// Play the edited output `edit`, read over the source's `samples`, keeping the time.
    pub fn set_edit(&self, edit: Arc<EditAudio>, samples: Arc<Samples>, rate: u32, channels: u16) {
        self.set(samples, Some(edit), rate, channels);
    }

    fn set(&self, samples: Arc<Samples>, edit: Option<Arc<EditAudio>>, rate: u32, channels: u16) {
        if let Ok(mut s) = self.shared.lock() {
            let t = s.pos / f64::from(s.rate.max(1));
            s.samples = samples;
            s.edit = edit;
            s.rate = rate.max(1);
            s.channels = usize::from(channels.max(1));
            s.pos = t * f64::from(s.rate);
        }
    }

    /// Play from `t` seconds.
    pub fn play_from(&self, t: f64) {
        if let Ok(mut s) = self.shared.lock() {
            s.pos = t.max(0.0) * f64::from(s.rate);
            s.playing = true;
        }
    }

    pub fn pause(&self) {
        if let Ok(mut s) = self.shared.lock() {
            s.playing = false;
        }
    }

    pub fn is_playing(&self) -> bool {
        self.shared.lock().map(|s| s.playing).unwrap_or(false)
    }

    /// Where the audio is, seconds (the clock the video follows while playing).
    pub fn position_s(&self) -> Option<f64> {
        let s = self.shared.lock().ok()?;
        (self.available() && s.playing).then(|| s.pos / f64::from(s.rate.max(1)))
    }

    pub fn device_rate(&self) -> u32 {
        self.device_rate
    }
}

fn build_stream(shared: &Arc<Mutex<Shared>>) -> Result<(cpal::Stream, u32, String), String> {
    let host = cpal::default_host();
    let device = host
        .default_output_device()
        .ok_or_else(|| "no output device".to_string())?;
    let name = device.name().unwrap_or_else(|_| "default device".into());
    let config = device.default_output_config().map_err(|e| e.to_string())?;
    // f32 at the device's rate and channels (ALSA's plug layer converts the format).
    let rate = config.sample_rate().0;
    let out_channels = usize::from(config.channels().max(1));
    let stream_config: cpal::StreamConfig = config.into();
    let state = Arc::clone(shared);
    let stream = device
        .build_output_stream(
            &stream_config,
            move |out: &mut [f32], _| fill(out, out_channels, rate, &state),
            |e| eprintln!("retake: audio output: {e}"),
            None,
        )
        .map_err(|e| e.to_string())?;
    stream.play().map_err(|e| e.to_string())?;
    Ok((stream, rate, name))
}

/// Fill one device buffer from the shared clip (linear interpolation to the device rate;
/// mono is sent to every channel, extra source channels are dropped).
fn fill(out: &mut [f32], out_channels: usize, device_rate: u32, state: &Mutex<Shared>) {
    let Ok(mut s) = state.try_lock() else {
        out.fill(0.0);
        return;
    };
    if !s.playing {
        out.fill(0.0);
        return;
    }
    let step = f64::from(s.rate) / f64::from(device_rate.max(1));
    let ch = s.channels.max(1);
    let frames = match &s.edit {
        Some(e) => e.frames() as usize,
        None => s.samples.len() / ch,
    };
    let at = |s: &Shared, i: usize, c: usize| match &s.edit {
        Some(e) => e.sample(&s.samples, i as u64, c),
        None => s.samples[i * ch + c],
    };
    for frame in out.chunks_mut(out_channels) {
        let i = s.pos.floor() as usize;
        if i + 1 >= frames {
            frame.fill(0.0);
            s.playing = false;
            continue;
        }
        let a = (s.pos - s.pos.floor()) as f32;
        for (c, o) in frame.iter_mut().enumerate() {
            let sc = c.min(ch - 1);
            let (x0, x1) = (at(&s, i, sc), at(&s, i + 1, sc));
            *o = x0 + (x1 - x0) * a;
        }
        s.pos += step;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_resamples_and_stops_at_the_end() {
        let state = Mutex::new(Shared {
            samples: Arc::new((0..100).map(|i| i as f32).collect::<Vec<_>>().into()),
            edit: None,
            channels: 1,
            rate: 24_000,
            pos: 10.0,
            playing: true,
        });
        let mut out = vec![9.0f32; 8];
        // Device at 48 kHz stereo: each source sample spans two device frames.
        fill(&mut out, 2, 48_000, &state);
        assert_eq!(out, vec![10.0, 10.0, 10.5, 10.5, 11.0, 11.0, 11.5, 11.5]);
        state.lock().unwrap().pos = 98.5;
        let mut out = vec![9.0f32; 4];
        fill(&mut out, 1, 24_000, &state);
        // The last interpolated sample, then silence past the end.
        assert_eq!(out, vec![98.5, 0.0, 0.0, 0.0]);
        assert!(!state.lock().unwrap().playing);
    }

    #[test]
    fn paused_plays_silence() {
        let state = Mutex::new(Shared {
            samples: Arc::new(vec![1.0; 100].into()),
            edit: None,
            channels: 1,
            rate: 48_000,
            pos: 0.0,
            playing: false,
        });
        let mut out = vec![9.0f32; 6];
        fill(&mut out, 2, 48_000, &state);
        assert!(out.iter().all(|&x| x == 0.0));
    }
}
