//! A 16-bit PCM WAV file in memory: how audio made in this process (synthesized speech, a
//! test's cut) reaches the decoder and resampler every other audio goes through.

/// The bytes of a WAV file holding interleaved 16-bit `samples` at `rate` with `channels`.
pub fn pcm16_wav(rate: u32, channels: u16, samples: &[i16]) -> Vec<u8> {
    let data = (samples.len() * 2) as u32;
    let block = 2 * channels.max(1);
    let mut b = Vec::with_capacity(44 + samples.len() * 2);
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + data).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&channels.max(1).to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * u32::from(block)).to_le_bytes());
    b.extend_from_slice(&block.to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&data.to_le_bytes());
    for s in samples {
        b.extend_from_slice(&s.to_le_bytes());
    }
    b
}

/// A sample in [-1, 1] as 16-bit PCM (clipped).
pub fn to_pcm16(x: f32) -> i16 {
    (x.clamp(-1.0, 1.0) * 32767.0) as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wav_written_here_decodes_to_its_samples() {
        let samples: Vec<i16> = (0..4800)
            .map(|i| ((i % 100) * 300 - 15_000) as i16)
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.wav");
        std::fs::write(&path, pcm16_wav(48_000, 2, &samples)).unwrap();
        let got = super::super::AudioReader::open(&path, None, None)
            .unwrap()
            .unwrap()
            .read_all()
            .unwrap();
        assert_eq!((got.sample_rate, got.channels), (48_000, 2));
        assert_eq!(got.data.len(), samples.len());
        for (a, b) in got.data.iter().zip(&samples) {
            assert!((a - f32::from(*b) / 32768.0).abs() < 1e-3, "{a} {b}");
        }
        assert_eq!(to_pcm16(2.0), 32767);
    }
}
