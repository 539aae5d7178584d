//! The source's audio decoded once, at its own rate and channel count, and kept in the
//! project's `cache/` (an NLE's "conformed audio"): planning an edit and opening the editor
//! read it back instead of decoding the whole track again, so their cost does not grow with
//! the video's length by a decode (9.5 min of MP3: 0.9 s).
//!
//! `cache/audio-RATE-CHANNELS.f32` holds the interleaved samples (native-endian `f32`);
//! `cache/audio-RATE-CHANNELS.json` names the source's SHA-256 and the sample count. Either
//! missing, or not matching the project's source and each other, means decode again. Writing
//! is atomic and best effort: a read-only or full disk only loses the speed-up.
//!
//! The cached samples are memory-mapped, not read: a plan touches the pages around its
//! edits (cuts, own-voice units, loudness), so planning an edit of an hour-long video does
//! not read its 1.3 GB of audio, and the pages are the kernel's file cache, not the process's
//! memory.

use std::path::{Path, PathBuf};

use super::mapped::Mapped;
use super::Project;
use crate::engine::media::{AudioReader, MediaError};

/// Interleaved `f32` samples of a source's audio: decoded into memory, or mapped from the
/// project's audio cache. Derefs to the samples.
pub struct SourceAudio(Held);

enum Held {
    Owned(Vec<f32>),
    Mapped(Mapped),
}

impl std::ops::Deref for SourceAudio {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        match &self.0 {
            Held::Owned(v) => v,
            Held::Mapped(m) => m.samples(),
        }
    }
}

impl From<Vec<f32>> for SourceAudio {
    fn from(v: Vec<f32>) -> Self {
        SourceAudio(Held::Owned(v))
    }
}

impl std::fmt::Debug for SourceAudio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match self.0 {
            Held::Owned(_) => "in memory",
            Held::Mapped(_) => "mapped",
        };
        write!(f, "SourceAudio({} samples, {kind})", self.len())
    }
}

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
/// has none): mapped from the cache when it holds this source's, else decoded (and cached).
pub fn source_audio(
    project: &Project,
    rate: u32,
    channels: u16,
) -> Result<SourceAudio, MediaError> {
    let (data, header) = paths(project.dir(), rate, channels);
    let want = |samples| Header {
        source_sha256: project.meta.source.sha256.clone(),
        sample_rate: rate,
        channels,
        samples,
    };
    if let Some(cached) = read(&data, &header, |h| *h == want(h.samples)) {
        return Ok(SourceAudio(Held::Mapped(cached)));
    }
    let open = || AudioReader::open(project.source_path(), Some(rate), Some(channels));
    let Some(mut reader) = open()? else {
        return Ok(Vec::new().into());
    };
    // Decoded chunk by chunk into the cache file (an hour of stereo is 1.3 GB, never held
    // whole), then mapped.
    let chunks = || Ok(reader.next_chunk()?.map(|c| c.data));
    match write(&data, &header, chunks, want)? {
        Ok(mapped) => Ok(SourceAudio(Held::Mapped(mapped))),
        // The cache cannot be written (a read-only or full disk): decoded into memory
        // instead, which is slower and bigger but right.
        Err(_) => match open()? {
            Some(r) => Ok(r.read_all()?.data.into()),
            None => Ok(Vec::new().into()),
        },
    }
}

/// Decode and cache the source audio now (annotate does, so the first plan is fast).
pub fn warm(project: &Project) -> Result<(), MediaError> {
    if let Some(a) = &project.meta.media.audio {
        source_audio(project, a.sample_rate, a.channels.max(1))?;
    }
    Ok(())
}

fn read(data: &Path, header: &Path, fits: impl Fn(&Header) -> bool) -> Option<Mapped> {
    let h: Header = serde_json::from_slice(&std::fs::read(header).ok()?).ok()?;
    if !fits(&h) {
        return None;
    }
    Mapped::open(&std::fs::File::open(data).ok()?, h.samples)
}

/// Writes the samples `next_chunk` yields (until `None`) into the cache (`data`, then its
/// `header`, both atomically) and maps it. `Err` of the outer result: decoding failed; of
/// the inner: the cache could not be written (nothing is left behind then).
fn write(
    data: &Path,
    header: &Path,
    mut next_chunk: impl FnMut() -> Result<Option<Vec<f32>>, MediaError>,
    header_for: impl Fn(u64) -> Header,
) -> Result<std::io::Result<Mapped>, MediaError> {
    use std::io::Write;
    let prepared = (|| {
        if let Some(dir) = data.parent() {
            std::fs::create_dir_all(dir)?;
        }
        // The header last: a data file without its header is never trusted.
        let _ = std::fs::remove_file(header);
        let pending = crate::engine::atomic::PendingFile::new(data)?;
        let file = std::fs::File::create(pending.temp_path())?;
        Ok::<_, std::io::Error>((pending, std::io::BufWriter::with_capacity(1 << 20, file)))
    })();
    let (pending, mut out) = match prepared {
        Ok(p) => p,
        Err(e) => return Ok(Err(e)),
    };
    let mut samples = 0u64;
    while let Some(chunk) = next_chunk()? {
        if let Err(e) = out.write_all(bytemuck::cast_slice(&chunk)) {
            return Ok(Err(e));
        }
        samples += chunk.len() as u64;
    }
    let finished = (|| {
        let file = out
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        pending.commit()?;
        let json = serde_json::to_vec(&header_for(samples)).map_err(std::io::Error::other)?;
        crate::engine::atomic::write_atomic(header, &json)?;
        Mapped::open(&std::fs::File::open(data)?, samples)
            .ok_or_else(|| std::io::Error::other("the audio cache could not be mapped"))
    })();
    Ok(finished)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cached_audio_reads_back_and_a_mismatch_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (data, header) = paths(dir.path(), 16_000, 1);
        let audio: Vec<f32> = (0..1000).map(|i| (i as f32 * 0.01).sin()).collect();
        let header_for = |samples| Header {
            source_sha256: "a".repeat(64),
            sample_rate: 16_000,
            channels: 1,
            samples,
        };
        let h = header_for(1000);
        // Written in two chunks, as decoding hands them over.
        let mut chunks = vec![audio[600..].to_vec(), audio[..600].to_vec()];
        let mapped = write(&data, &header, || Ok(chunks.pop()), header_for)
            .unwrap()
            .unwrap();
        assert_eq!(mapped.samples(), &audio[..]);
        assert_eq!(
            read(&data, &header, |x| *x == h).unwrap().samples(),
            &audio[..]
        );
        // Another source's cache is not used.
        assert!(read(&data, &header, |x| x.source_sha256 == "b".repeat(64)).is_none());
        // A short data file is not used.
        std::fs::write(&data, [0u8; 12]).unwrap();
        assert!(read(&data, &header, |x| *x == h).is_none());
    }
}
