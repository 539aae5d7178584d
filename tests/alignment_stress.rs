//! The aligner on recordings that are harder than the clips: each of clip-d (LRS2) and
//! clip-e (GRID), both with human word timings, made reverberant (ffmpeg `aecho`), noisy
//! (white noise and 50 Hz hum at 10 dB SNR) and with two pauses lengthened to 2.5 s. On
//! every variant: no word without a time and at most 1 % of words without an aligned time;
//! on every variant the median word-boundary error is at most twice the clean recording's
//! (floor 20 ms). Reverb meets it through the aligner's WPE front end (`align/dereverb.rs`):
//! clip-e 30 ms with echoes (70 ms without the front end), clip-d 10 ms (20 ms).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use retake::engine::align::{align_file, Alignment};
use retake::engine::job::JobContext;
use retake::engine::media::AudioReader;
use retake::transcript::words_from_text;

fn samples(path: &Path) -> Vec<f32> {
    AudioReader::open(path, Some(16_000), Some(1))
        .unwrap()
        .unwrap()
        .read_all()
        .unwrap()
        .data
}

/// `samples` as a 16 kHz mono WAV at `out` (through ffmpeg, from raw f32).
fn write_wav(samples: &[f32], out: &Path) {
    let raw = out.with_extension("f32");
    let bytes: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).unwrap();
    common::ffmpeg(&[
        "-f",
        "f32le",
        "-ar",
        "16000",
        "-ac",
        "1",
        "-i",
        raw.to_str().unwrap(),
        out.to_str().unwrap(),
    ]);
}

/// RMS of the loudest half of the 20 ms frames (the speech level).
fn speech_rms(s: &[f32]) -> f32 {
    let mut frames: Vec<f32> = s
        .chunks(320)
        .map(|c| (c.iter().map(|x| x * x).sum::<f32>() / c.len() as f32).sqrt())
        .collect();
    frames.sort_by(f32::total_cmp);
    let loud = &frames[frames.len() / 2..];
    (loud.iter().map(|x| x * x).sum::<f32>() / loud.len() as f32).sqrt()
}

/// White noise and 50 Hz hum, together `snr_db` under the speech.
fn noisy(s: &[f32], snr_db: f32) -> Vec<f32> {
    let target = speech_rms(s) / 10f32.powf(snr_db / 20.0);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    s.iter()
        .enumerate()
        .map(|(i, &x)| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let white = (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0; // rms 1/√3
            let hum = (std::f32::consts::TAU * 50.0 * i as f32 / 16_000.0).sin(); // rms 1/√2
            x + target * (0.8 * white * 3f32.sqrt() + 0.6 * hum * 2f32.sqrt()) / 1.0
        })
        .collect()
}

/// `s` with `gap` inserted at the pauses after reference words `at` (between each and the
/// next); the reference times moved to match.
fn insert_at_pauses(
    s: &[f32],
    reference: &[(String, f64, f64)],
    at: &[usize],
    gap: &[f32],
) -> (Vec<f32>, Vec<(String, f64, f64)>) {
    let shift = gap.len() as f64 / 16_000.0;
    let mut out = Vec::new();
    let mut from = 0;
    let mut moved = reference.to_vec();
    for &w in at {
        let cut_s = (reference[w].2 + reference[w + 1].1) / 2.0;
        let cut = (cut_s * 16_000.0) as usize;
        out.extend_from_slice(&s[from..cut]);
        out.extend_from_slice(gap);
        from = cut;
        for r in moved.iter_mut().skip(w + 1) {
            r.1 += shift;
            r.2 += shift;
        }
    }
    out.extend_from_slice(&s[from..]);
    (out, moved)
}

/// `s` with 2.5 s of its own quietest 100 ms (room tone) inserted at the pauses after words
/// `at`; the reference times moved to match.
fn long_pauses(
    s: &[f32],
    reference: &[(String, f64, f64)],
    at: &[usize],
) -> (Vec<f32>, Vec<(String, f64, f64)>) {
    let quiet = s
        .chunks(1600)
        .min_by(|a, b| speech_rms(a).total_cmp(&speech_rms(b)))
        .unwrap()
        .to_vec();
    let tone: Vec<f32> = quiet.iter().cycle().take(40_000).copied().collect();
    insert_at_pauses(s, reference, at, &tone)
}

fn align(path: &Path, reference: &[(String, f64, f64)]) -> Alignment {
    let words: Vec<&str> = reference.iter().map(|r| r.0.as_str()).collect();
    align_file(
        path,
        &words_from_text(&words.join(" ")),
        &JobContext::silent(),
    )
    .unwrap()
    .alignment
}

/// Median |error| of word starts and ends of the aligned words.
fn median_error(reference: &[(String, f64, f64)], a: &Alignment) -> f64 {
    let mut e: Vec<f64> = reference
        .iter()
        .zip(&a.words)
        .filter(|(_, w)| w.aligned)
        .flat_map(|((_, s, e), w)| [(s - w.start.unwrap()).abs(), (e - w.end.unwrap()).abs()])
        .collect();
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

#[test]
fn reverb_noise_and_long_pauses_keep_every_word_timed() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for name in ["clip-d.mp4", "clip-e.mpg"] {
        let (Some(clip), Some(reference)) = (common::clip(name), common::human_word_times(name))
        else {
            return;
        };
        let clean_audio = samples(&clip);
        let clean_wav = dir.path().join(format!("{name}-clean.wav"));
        write_wav(&clean_audio, &clean_wav);
        let clean = median_error(&reference, &align(&clean_wav, &reference));

        let reverb = dir.path().join(format!("{name}-reverb.wav"));
        common::ffmpeg(&[
            "-i",
            clean_wav.to_str().unwrap(),
            "-af",
            "aecho=0.8:0.88:60|120|250:0.4|0.3|0.2",
            reverb.to_str().unwrap(),
        ]);
        let noise = dir.path().join(format!("{name}-noise.wav"));
        write_wav(&noisy(&clean_audio, 10.0), &noise);
        let (paused_audio, paused_ref) =
            long_pauses(&clean_audio, &reference, &[1, reference.len() / 2]);
        let paused = dir.path().join(format!("{name}-pauses.wav"));
        write_wav(&paused_audio, &paused);

        for (variant, path, refs) in [
            ("reverb", &reverb, &reference),
            ("noise 10 dB", &noise, &reference),
            ("pauses 2.5 s", &paused, &paused_ref),
        ] {
            let a = align(path, refs);
            let untimed = a.words.iter().filter(|w| w.start.is_none()).count();
            let unaligned = a.words.iter().filter(|w| !w.aligned).count();
            let median = median_error(refs, &a);
            eprintln!(
                "{name} {variant}: {} words, {unaligned} without an aligned time, {untimed} without any; median boundary error {:.1} ms (clean {:.1} ms)",
                a.words.len(),
                median * 1e3,
                clean * 1e3
            );
            let accurate = median <= (2.0 * clean).max(0.020) + 1e-9;
            if untimed > 0 || unaligned as f64 > 0.01 * a.words.len() as f64 || !accurate {
                failures.push(format!("{name} {variant}"));
            }
        }
    }
    assert!(failures.is_empty(), "failed: {failures:?}");
}

/// Reference word times: (word, start, end) in seconds.
type Reference = Vec<(String, f64, f64)>;

/// Speech `s` scaled by `db` (negative: quieter).
fn level(s: &[f32], db: f32) -> Vec<f32> {
    let g = 10f32.powf(db / 20.0);
    s.iter().map(|x| x * g).collect()
}

/// A music-like bed under `s`, `snr_db` below the speech: a slow chord of three tones whose
/// loudness swells and fades (2 s period), with a plucked "bass" every half second.
fn music_bed(s: &[f32], snr_db: f32) -> Vec<f32> {
    let target = speech_rms(s) / 10f32.powf(snr_db / 20.0);
    let tau = std::f32::consts::TAU;
    s.iter()
        .enumerate()
        .map(|(i, &x)| {
            let t = i as f32 / 16_000.0;
            let swell = 0.6 + 0.4 * (tau * 0.5 * t).sin();
            let chord = [220.0, 277.2, 329.6]
                .iter()
                .map(|f| (tau * f * t).sin())
                .sum::<f32>()
                / 3.0;
            let pluck_t = t % 0.5;
            let bass = (tau * 110.0 * t).sin() * (-pluck_t * 8.0).exp();
            x + target * 1.6 * (swell * chord * 0.8 + 0.5 * bass)
        })
        .collect()
}

/// 30 s of applause-like noise: dense random claps (decaying noise bursts) over a noise floor.
fn applause(level_rms: f32) -> Vec<f32> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut rand = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let n = 30 * 16_000;
    let mut out = vec![0f32; n];
    for x in out.iter_mut() {
        *x = (rand() * 2.0 - 1.0) * 0.3;
    }
    for _ in 0..3000 {
        let at = (rand() * n as f32) as usize;
        for k in 0..400.min(n - at) {
            out[at + k] += (rand() * 2.0 - 1.0) * (-(k as f32) / 80.0).exp();
        }
    }
    let rms = (out.iter().map(|x| x * x).sum::<f32>() / n as f32).sqrt();
    out.iter().map(|x| x / rms * level_rms).collect()
}

/// `input` through ffmpeg's `atempo=tempo` into `out`; the reference times scaled to match
/// and shifted by how far atempo moves the content off `t / tempo` ([`atempo_shift`]).
fn tempo(
    input: &Path,
    out: &Path,
    tempo: f64,
    reference: &[(String, f64, f64)],
) -> Vec<(String, f64, f64)> {
    common::ffmpeg(&[
        "-i",
        input.to_str().unwrap(),
        "-af",
        &format!("atempo={tempo}"),
        out.to_str().unwrap(),
    ]);
    let shift = atempo_shift(&samples(input), &samples(out), tempo);
    println!("atempo={tempo}: content {:+.0} ms off t/tempo", shift * 1e3);
    reference
        .iter()
        .map(|(w, s, e)| (w.clone(), s / tempo + shift, e / tempo + shift))
        .collect()
}

/// Seconds by which `stretched` (`atempo=tempo` of `original`) is late against the ideal
/// `t / tempo`: the lag, within ±50 ms in 1 ms steps, that best correlates the log-energy
/// envelopes (1 ms hops) of the two, the original's resampled to the stretched timeline.
/// ffmpeg's WSOLA does not keep content exactly on that line (clip-d: −19 ms at 0.9,
/// +10 ms at 1.1), which without this counts as aligner error.
fn atempo_shift(original: &[f32], stretched: &[f32], tempo: f64) -> f64 {
    let env = |x: &[f32]| -> Vec<f64> {
        x.chunks_exact(16)
            .map(|c| (c.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / 16.0 + 1e-9).ln())
            .collect()
    };
    let (ex, ey) = (env(original), env(stretched));
    // The original's envelope at the stretched one's hops.
    let scaled: Vec<f64> = (0..ey.len())
        .map(|k| k as f64 * tempo)
        .take_while(|&t| t + 1.0 < ex.len() as f64)
        .map(|t| {
            let (i, f) = (t as usize, t.fract());
            ex[i] * (1.0 - f) + ex[i + 1] * f
        })
        .collect();
    let corr = |a: &[f64], b: &[f64]| {
        let n = a.len().min(b.len()) as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            ab += (x - ma) * (y - mb);
            aa += (x - ma).powi(2);
            bb += (y - mb).powi(2);
        }
        ab / (aa * bb).sqrt().max(1e-12)
    };
    let n = scaled.len().min(ey.len());
    let best = (-50i64..=50)
        .map(|lag| {
            let c = if lag >= 0 {
                let l = lag as usize;
                corr(&ey[l..n], &scaled[..n - l])
            } else {
                let l = (-lag) as usize;
                corr(&ey[..n - l], &scaled[l..n])
            };
            (c, lag)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(0, |(_, lag)| lag);
    best as f64 / 1000.0
}

/// `make bench`: the whole stress set of issue 28 on clip-d and clip-e (human timings) and
/// clip-f (71 s; its clean alignment is the reference, so the error there is agreement
/// with the clean recording, not accuracy). Prints one line per variant; holds every word
/// timed and ≤ 1 % without an aligned time everywhere, and the 2×-clean error on clip-d/e.
/// The speed variants' references are corrected for atempo's own shift of the content.
#[test]
#[ignore = "benchmark: make bench"]
fn bench_the_whole_stress_set() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for name in ["clip-d.mp4", "clip-e.mpg", "clip-f.mp4"] {
        let Some(clip) = common::clip(name) else {
            return;
        };
        let clean_audio = samples(&clip);
        let clean_wav = dir.path().join(format!("{name}-clean.wav"));
        write_wav(&clean_audio, &clean_wav);
        let (reference, human) = match common::human_word_times(name) {
            Some(r) => (r, true),
            None => {
                let text = common::media_text(&format!(
                    "{}.transcript.auto.txt",
                    name.split('.').next().unwrap()
                ))
                .unwrap();
                let a = align_file(&clean_wav, &words_from_text(&text), &JobContext::silent())
                    .unwrap()
                    .alignment;
                let r = a
                    .words
                    .iter()
                    .map(|w| (w.text.clone(), w.start.unwrap_or(0.0), w.end.unwrap_or(0.0)))
                    .collect();
                (r, false)
            }
        };
        let clean = median_error(&reference, &align(&clean_wav, &reference));
        let wav = |tag: &str, s: &[f32]| {
            let p = dir.path().join(format!("{name}-{tag}.wav"));
            write_wav(s, &p);
            p
        };
        let reverb = dir.path().join(format!("{name}-reverb.wav"));
        common::ffmpeg(&[
            "-i",
            clean_wav.to_str().unwrap(),
            "-af",
            "aecho=0.8:0.88:60|120|250:0.4|0.3|0.2",
            reverb.to_str().unwrap(),
        ]);
        let mut variants: Vec<(String, std::path::PathBuf, Reference)> = vec![
            ("reverb".into(), reverb, reference.clone()),
            (
                "noise 10 dB".into(),
                wav("noise10", &noisy(&clean_audio, 10.0)),
                reference.clone(),
            ),
            (
                "noise 20 dB".into(),
                wav("noise20", &noisy(&clean_audio, 20.0)),
                reference.clone(),
            ),
            (
                "level -20 dB".into(),
                wav("quiet", &level(&clean_audio, -20.0)),
                reference.clone(),
            ),
            (
                "music bed 10 dB".into(),
                wav("music", &music_bed(&clean_audio, 10.0)),
                reference.clone(),
            ),
        ];
        let (paused, paused_ref) = long_pauses(&clean_audio, &reference, &[1, reference.len() / 2]);
        variants.push(("pauses 2.5 s".into(), wav("pauses", &paused), paused_ref));
        for t in [0.9, 1.1] {
            let out = dir.path().join(format!("{name}-tempo{t}.wav"));
            let r = tempo(&clean_wav, &out, t, &reference);
            variants.push((format!("speed {:+.0} %", (t - 1.0) * 100.0), out, r));
        }
        if !human {
            let silence = vec![0f32; 30 * 16_000];
            let (s, r) =
                insert_at_pauses(&clean_audio, &reference, &[reference.len() / 2], &silence);
            variants.push(("30 s silence inserted".into(), wav("silence", &s), r));
            let noise = applause(speech_rms(&clean_audio));
            let (s, r) = insert_at_pauses(&clean_audio, &reference, &[reference.len() / 2], &noise);
            variants.push(("30 s applause inserted".into(), wav("applause", &s), r));
        }
        for (variant, path, refs) in &variants {
            let a = align(path, refs);
            let untimed = a.words.iter().filter(|w| w.start.is_none()).count();
            let unaligned = a.words.iter().filter(|w| !w.aligned).count();
            let median = median_error(refs, &a);
            println!(
                "stress {name} {variant}: words={} unaligned={unaligned} untimed={untimed} median_ms={:.1} clean_ms={:.1}{}",
                a.words.len(),
                median * 1e3,
                clean * 1e3,
                if human { "" } else { " (against the clean alignment)" }
            );
            let accurate = median <= (2.0 * clean).max(0.020) + 1e-9;
            if untimed > 0 || unaligned as f64 > 0.01 * a.words.len() as f64 || (human && !accurate)
            {
                failures.push(format!("{name} {variant}"));
            }
        }
    }
    assert!(failures.is_empty(), "failed: {failures:?}");
}
