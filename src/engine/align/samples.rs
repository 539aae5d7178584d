//! The recording as the aligner reads it: 16 kHz mono 16-bit samples, either borrowed from
//! memory or spilled to an unnamed temporary file (a long recording decoded by
//! [`super::align_file`]) and read back window by window. An hour of speech is 115 MB of
//! samples; spilled, the aligner's memory holds only the windows it is aligning, so its peak
//! does not grow with the recording's length.

use std::borrow::Cow;
use std::io::Write;
use std::ops::Range;
use std::os::unix::fs::FileExt;

use super::AlignError;

/// Samples scanned per read by the passes over the whole recording (10 s).
pub(super) const SCAN: usize = 160_000;

/// Where the samples are.
pub enum Samples<'a> {
    Memory(&'a [i16]),
    Spilled(Spilled),
}

/// Samples in a temporary file (removed when the file is closed, also after a crash).
pub struct Spilled {
    file: std::fs::File,
    len: usize,
}

impl Spilled {
    /// A writer of samples to a new temporary file, in `$XDG_CACHE_HOME/retake`
    /// (`~/.cache/retake`) where that can be made — a disk, where `/tmp` may be a RAM file
    /// system (Debian 13's default), which would only move the samples out of the
    /// process's resident memory — else in the system's temporary folder.
    pub fn writer() -> std::io::Result<SpillWriter> {
        let cache = std::env::var_os("XDG_CACHE_HOME")
            .map(std::path::PathBuf::from)
            .or_else(|| {
                std::env::var_os("HOME").map(|h| std::path::PathBuf::from(h).join(".cache"))
            })
            .map(|c| c.join("retake"))
            .filter(|dir| std::fs::create_dir_all(dir).is_ok());
        let file = match cache {
            Some(dir) => tempfile::tempfile_in(dir).or_else(|_| tempfile::tempfile())?,
            None => tempfile::tempfile()?,
        };
        Ok(SpillWriter {
            out: std::io::BufWriter::with_capacity(1 << 20, file),
            len: 0,
        })
    }
}

/// Appends samples to a [`Spilled`] file.
pub struct SpillWriter {
    out: std::io::BufWriter<std::fs::File>,
    len: usize,
}

impl SpillWriter {
    pub fn push(&mut self, samples: impl Iterator<Item = i16>) -> std::io::Result<()> {
        let bytes: Vec<u8> = samples.flat_map(i16::to_le_bytes).collect();
        self.len += bytes.len() / 2;
        self.out.write_all(&bytes)
    }

    pub fn finish(self) -> std::io::Result<Spilled> {
        let len = self.len;
        let file = self.out.into_inner().map_err(|e| e.into_error())?;
        Ok(Spilled { file, len })
    }
}

impl Samples<'_> {
    pub fn len(&self) -> usize {
        match self {
            Samples::Memory(m) => m.len(),
            Samples::Spilled(s) => s.len,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn seconds(&self) -> f64 {
        self.len() as f64 / 16_000.0
    }

    /// Samples `range` (clamped to the recording).
    pub fn window(&self, range: Range<usize>) -> Result<Cow<'_, [i16]>, AlignError> {
        let end = range.end.min(self.len());
        let start = range.start.min(end);
        match self {
            Samples::Memory(m) => Ok(Cow::Borrowed(&m[start..end])),
            Samples::Spilled(s) => {
                let mut bytes = vec![0u8; (end - start) * 2];
                s.file
                    .read_exact_at(&mut bytes, start as u64 * 2)
                    .map_err(|e| {
                        AlignError::Internal(format!(
                            "reading the decoded speech back from its temporary file: {e}"
                        ))
                    })?;
                Ok(Cow::Owned(
                    bytes
                        .chunks_exact(2)
                        .map(|b| i16::from_le_bytes([b[0], b[1]]))
                        .collect(),
                ))
            }
        }
    }

    /// Call `f` on consecutive windows of [`SCAN`] samples (the last one shorter), in order.
    pub fn scan(&self, mut f: impl FnMut(&[i16])) -> Result<(), AlignError> {
        let mut at = 0;
        while at < self.len() {
            let w = self.window(at..at + SCAN)?;
            f(&w);
            at += SCAN;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spilled_samples_read_back_as_written() {
        let pcm: Vec<i16> = (0..400_000)
            .map(|i: i64| ((i * 7919) % 65_536 - 32_768) as i16)
            .collect();
        let mut w = Spilled::writer().unwrap();
        w.push(pcm.iter().copied()).unwrap();
        let spilled = Samples::Spilled(w.finish().unwrap());
        let memory = Samples::Memory(&pcm);
        assert_eq!(spilled.len(), pcm.len());
        for r in [0..10, 123_456..200_001, 399_990..400_000, 399_995..500_000] {
            assert_eq!(
                spilled.window(r.clone()).unwrap(),
                memory.window(r.clone()).unwrap()
            );
        }
        assert!(spilled.window(500_000..600_000).unwrap().is_empty());
        let mut scanned = Vec::new();
        spilled.scan(|w| scanned.extend_from_slice(w)).unwrap();
        assert_eq!(scanned, pcm);
    }
}
