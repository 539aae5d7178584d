//! The source's audio decoded once, at its own rate and channel count, and kept in the
//! project's `cache/` (an NLE's "conformed audio"): planning an edit and opening the editor
//! read it back instead of decoding the whole track again, so their cost does not grow with
//! the video's length by a decode (9.5 min of MP3: 0.9 s).
//!
//! `cache/audio-RATE-CHANNELS.f32` holds the interleaved samples (native-endian `f32`);
//! `cache/audio-RATE-CHANNELS.json` names the source's SHA-256 and the sample count. Either
//! missing, or not matching the project's source and each other, means decode again. Writing
//! is atomic and best effort: a read-only or full disk only loses the speed-up.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::Project;
use crate::engine::media::{AudioReader, MediaError};

#[derive(serde::Serialize, serde::Deserialize, PartialEq)]
struct Header {
    source_sha256: String,
    sample_rate: u32,
    channels: u16,
    /// Interleaved samples in the data file.
    samples: u64,
}

fn paths(dir: &Path, rate: u32, channels: u16) -> (PathBuf, PathBuf) {
    let stem = dir.join("cache").join(format!("audio-{rate}-{channels}"));
    (stem.with_extension("f32"), stem.with_extension("json"))
}

/// The project's source audio, interleaved at `rate` × `channels` (empty when the video
/// has none): from the cache when it holds this source's, else decoded (and cached).
pub fn source_audio(project: &Project, rate: u32, channels: u16) -> Result<Vec<f32>, MediaError> {
    let (data, header) = paths(project.dir(), rate, channels);
    let want = |samples| Header {
        source_sha256: project.meta.source.sha256.clone(),
        sample_rate: rate,
        channels,
        samples,
    };
    if let Some(cached) = read(&data, &header, |h| *h == want(h.samples)) {
        return Ok(cached);
    }
    let audio = match AudioReader::open(project.source_path(), Some(rate), Some(channels))? {
        Some(r) => r.read_all()?.data,
        None => return Ok(Vec::new()),
    };
    // Best effort: the audio is right either way.
    let _ = write(&data, &header, &audio, &want(audio.len() as u64));
    Ok(audio)
}

/// Decode and cache the source audio now (annotate does, so the first plan is fast).
pub fn warm(project: &Project) -> Result<(), MediaError> {
    if let Some(a) = &project.meta.media.audio {
        source_audio(project, a.sample_rate, a.channels.max(1))?;
    }
    Ok(())
}

fn read(data: &Path, header: &Path, fits: impl Fn(&Header) -> bool) -> Option<Vec<f32>> {
    let h: Header = serde_json::from_slice(&std::fs::read(header).ok()?).ok()?;
    if !fits(&h) {
        return None;
    }
    let mut file = std::fs::File::open(data).ok()?;
    if file.metadata().ok()?.len() != h.samples.checked_mul(4)? {
        return None;
    }
    let mut out = vec![0f32; usize::try_from(h.samples).ok()?];
    file.read_exact(bytemuck::cast_slice_mut(&mut out)).ok()?;
    Some(out)
}

fn write(data: &Path, header: &Path, audio: &[f32], h: &Header) -> std::io::Result<()> {
    if let Some(dir) = data.parent() {
        std::fs::create_dir_all(dir)?;
    }
    // The header last: a data file without its header is never trusted.
    let _ = std::fs::remove_file(header);
    crate::engine::atomic::write_atomic(data, bytemuck::cast_slice(audio))?;
    let json = serde_json::to_vec(h).map_err(std::io::Error::other)?;
    crate::engine::atomic::write_atomic(header, &json)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cached_audio_reads_back_and_a_mismatch_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (data, header) = paths(dir.path(), 16_000, 1);
        let audio: Vec<f32> = (0..1000).map(|i| (i as f32 * 0.01).sin()).collect();
        let h = Header {
            source_sha256: "a".repeat(64),
            sample_rate: 16_000,
            channels: 1,
            samples: 1000,
        };
        write(&data, &header, &audio, &h).unwrap();
        assert_eq!(read(&data, &header, |x| *x == h).unwrap(), audio);
        // Another source's cache is not used.
        assert!(read(&data, &header, |x| x.source_sha256 == "b".repeat(64)).is_none());
        // A short data file is not used.
        std::fs::write(&data, [0u8; 12]).unwrap();
        assert!(read(&data, &header, |x| *x == h).is_none());
    }
}
