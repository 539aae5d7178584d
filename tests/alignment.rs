//! Forced alignment acceptance (issue #4): boundary accuracy on Festival speech with known
//! phone times and on the real clips' human word timings, every clip aligning, bad input,
//! and the draft recognizer's word error rate. Numbers are printed for the report
//! (`cargo test --test alignment -- --nocapture`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use retake::engine::align::{align, align_file, AlignError, Alignment, ModelPaths};
use retake::engine::job::JobContext;
use retake::engine::media::AudioReader;
use retake::transcript::words_from_text;
use std::path::Path;

fn align_text(media: &Path, text: &str) -> Alignment {
    align_file(media, &words_from_text(text), &JobContext::silent())
        .unwrap()
        .alignment
}

fn stats(errors: &mut [f64]) -> (f64, f64, f64) {
    errors.sort_by(|a, b| a.total_cmp(b));
    let median = errors[errors.len() / 2];
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p90 = errors[(errors.len() * 9 / 10).min(errors.len() - 1)];
    (median, mean, p90)
}

/// Festival's radio phone set → ARPABET (as PocketSphinx's model names them).
fn festival_to_arpabet(p: &str) -> String {
    match p {
        "ax" => "AH".into(),
        "axr" => "ER".into(),
        "ix" => "IH".into(),
        "el" => "L".into(),
        "em" => "M".into(),
        "en" | "nx" => "N".into(),
        "dx" => "T".into(),
        other => other.to_uppercase(),
    }
}

/// Levenshtein table of two label sequences (unit costs).
fn edit_table(a: &[String], b: &[String]) -> Vec<Vec<usize>> {
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    d[0] = (0..=m).collect();
    for i in 1..=n {
        d[i][0] = i;
        for j in 1..=m {
            let sub = d[i - 1][j - 1] + usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = sub.min(d[i - 1][j] + 1).min(d[i][j - 1] + 1);
        }
    }
    d
}

/// Pairs of (reference index, hypothesis index) of equal labels on a minimal edit path.
fn matched_pairs(a: &[String], b: &[String]) -> Vec<(usize, usize)> {
    let (n, m) = (a.len(), b.len());
    let d = edit_table(a, b);
    let (mut i, mut j, mut out) = (n, m, Vec::new());
    while i > 0 && j > 0 {
        let sub = d[i - 1][j - 1] + usize::from(a[i - 1] != b[j - 1]);
        if d[i][j] == sub {
            if a[i - 1] == b[j - 1] {
                out.push((i - 1, j - 1));
            }
            i -= 1;
            j -= 1;
        } else if d[i][j] == d[i - 1][j] + 1 {
            i -= 1;
        } else {
            j -= 1;
        }
    }
    out.reverse();
    out
}

const FESTIVAL_SENTENCES: [&str; 12] = [
    "The quick brown fox jumps over the lazy dog.",
    "We need to travel to the city before the train leaves tonight.",
    "Editing video by its transcript makes a rough cut much faster.",
    "She sells fresh fish and chips on the busy market square.",
    "My grandmother planted seven apple trees behind the old barn.",
    "Please remember to bring your passport and a warm jacket.",
    "The committee will publish its final report early next month.",
    "A gentle breeze carried the smell of rain across the valley.",
    "Thousands of people gathered to watch the fireworks by the river.",
    "Our new camera records sharp pictures even in very dim light.",
    "He poured a cup of strong coffee and opened the morning paper.",
    "The museum shows paintings, sculptures and photographs from many countries.",
];

/// Synthesize `text` with Festival; returns the WAV and its (phone, start, end) segments.
fn festival(text: &str, dir: &Path, n: usize) -> (std::path::PathBuf, Vec<(String, f64, f64)>) {
    let wav = dir.join(format!("s{n}.wav"));
    let segs = dir.join(format!("s{n}.segs"));
    let script = dir.join(format!("s{n}.scm"));
    std::fs::write(
        &script,
        format!(
            "(set! utt (Utterance Text \"{text}\"))\n(utt.synth utt)\n(utt.save.wave utt \"{}\" 'riff)\n(utt.save.segs utt \"{}\")\n",
            wav.display(),
            segs.display()
        ),
    )
    .unwrap();
    let ok = std::process::Command::new("festival")
        .arg("--batch")
        .arg(&script)
        .status()
        .expect("festival (installed by installer/setup.sh)");
    assert!(ok.success());
    let mut out = Vec::new();
    let mut prev_end = 0.0;
    for line in std::fs::read_to_string(&segs).unwrap().lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() == 3 {
            let end: f64 = f[0].parse().unwrap();
            out.push((f[2].to_string(), prev_end, end));
            prev_end = end;
        }
    }
    (wav, out)
}

#[test]
fn festival_phone_boundaries_are_accurate() {
    let dir = tempfile::tempdir().unwrap();
    let mut errors = Vec::new();
    for (n, text) in FESTIVAL_SENTENCES.iter().enumerate() {
        let (wav, reference) = festival(text, dir.path(), n);
        let reference: Vec<(String, f64, f64)> = reference
            .into_iter()
            .filter(|(p, _, _)| p != "pau")
            .collect();
        let a = align_text(&wav, text);
        assert!(
            a.unaligned_words.is_empty(),
            "{text}: {:?}",
            a.unaligned_words
        );
        let hyp: Vec<_> = a.phones.iter().filter(|p| p.label != "sp").collect();
        let ref_labels: Vec<String> = reference
            .iter()
            .map(|r| festival_to_arpabet(&r.0))
            .collect();
        let hyp_labels: Vec<String> = hyp.iter().map(|p| p.label.clone()).collect();
        for (i, j) in matched_pairs(&ref_labels, &hyp_labels) {
            errors.push((reference[i].1 - hyp[j].start).abs());
            errors.push((reference[i].2 - hyp[j].end).abs());
        }
    }
    let boundaries = errors.len();
    let within = errors.iter().filter(|e| **e <= 0.020).count() as f64 / boundaries as f64;
    let (median, mean, p90) = stats(&mut errors);
    eprintln!(
        "festival: {boundaries} phone boundaries ({} phones): median {:.1} ms, mean {:.1} ms, p90 {:.1} ms, {:.1} % within 20 ms",
        boundaries / 2,
        median * 1e3,
        mean * 1e3,
        p90 * 1e3,
        within * 100.0
    );
    assert!(
        boundaries / 2 >= 300,
        "only {} matched phones",
        boundaries / 2
    );
    assert!(median <= 0.020, "median {median}");
    assert!(within >= 0.75, "within 20 ms: {within}");
}

fn word_errors(reference: &[(String, f64, f64)], a: &Alignment) -> Vec<f64> {
    assert_eq!(reference.len(), a.words.len(), "word counts");
    let mut errors = Vec::new();
    for ((word, s, e), w) in reference.iter().zip(&a.words) {
        assert!(w.aligned, "{word} not aligned");
        errors.push((s - w.start.unwrap()).abs());
        errors.push((e - w.end.unwrap()).abs());
    }
    errors
}

#[test]
fn grid_word_boundaries_on_clip_e() {
    let Some(clip) = common::clip("clip-e.mpg") else {
        return;
    };
    let reference = common::human_word_times("clip-e.mpg").unwrap();
    let words: Vec<&str> = reference.iter().map(|r| r.0.as_str()).collect();
    let a = align_text(&clip, &words.join(" "));
    let mut errors = word_errors(&reference, &a);
    let (median, mean, p90) = stats(&mut errors);
    eprintln!(
        "clip-e (GRID): {} word boundaries: median {:.1} ms, mean {:.1} ms, p90 {:.1} ms",
        errors.len(),
        median * 1e3,
        mean * 1e3,
        p90 * 1e3
    );
    assert!(median <= 0.050, "median {median}");
}

#[test]
fn lrs2_word_boundaries_on_clip_d() {
    let Some(clip) = common::clip("clip-d.mp4") else {
        return;
    };
    let reference = common::human_word_times("clip-d.mp4").unwrap();
    let words: Vec<&str> = reference.iter().map(|r| r.0.as_str()).collect();
    let a = align_text(&clip, &words.join(" "));
    let mut errors = word_errors(&reference, &a);
    let (median, mean, p90) = stats(&mut errors);
    eprintln!(
        "clip-d (LRS2): {} word boundaries: median {:.1} ms, mean {:.1} ms, p90 {:.1} ms",
        errors.len(),
        median * 1e3,
        mean * 1e3,
        p90 * 1e3
    );
    assert!(median <= 0.050, "median {median}");
}

/// The transcript of a clip: the human one where shipped (as plain words), else Whisper's.
fn transcript_of(name: &str) -> String {
    let stem = name.split('.').next().unwrap();
    let dir = common::media_dir();
    match stem {
        "clip-d" => std::fs::read_to_string(dir.join("clip-d.transcript.txt"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .trim_start_matches("Text:")
            .to_string(),
        "clip-e" => "set white with p two soon".to_string(),
        _ => std::fs::read_to_string(dir.join(format!("{stem}.transcript.auto.txt"))).unwrap(),
    }
}

#[test]
fn every_clip_aligns_against_its_transcript() {
    for name in common::ALL_CLIPS {
        let Some(clip) = common::clip(name) else {
            return;
        };
        let text = transcript_of(name);
        let a = align_text(&clip, &text);
        let timed = a.words.iter().filter(|w| w.aligned).count();
        eprintln!(
            "{name}: {timed}/{} words aligned, unaligned: {:?}",
            a.words.len(),
            a.unaligned_words
        );
        assert!(
            a.unaligned_words.is_empty(),
            "{name}: {:?}",
            a.unaligned_words
        );
        // Times are ordered and inside the recording.
        let mut t = 0.0;
        for w in a.words.iter().filter(|w| w.aligned) {
            let (s, e) = (w.start.unwrap(), w.end.unwrap());
            assert!(s >= t - 1e-9 && e > s, "{name}: {} at {s}..{e}", w.text);
            t = e;
        }
        let phones_in_words = a.phones.iter().filter(|p| p.word.is_some()).count();
        assert!(phones_in_words >= timed, "{name}: every word has phones");
    }
}

fn write_wav(path: &Path, samples: &[i16]) {
    std::fs::write(path, retake::engine::media::pcm16_wav(16_000, 1, samples)).unwrap();
}

#[test]
fn bad_alignment_input_gets_a_clear_result() {
    let model = ModelPaths::locate().unwrap();
    let ctx = JobContext::silent();
    // Empty transcript (and one with only punctuation).
    for text in ["", " … — ! "] {
        let err = align(&words_from_text(text), &[0.0; 16_000], &model, &ctx).unwrap_err();
        assert!(matches!(err, AlignError::NoWords), "{err}");
    }
    // Silence only: a clear error naming the file, not words placed in silence.
    let dir = tempfile::tempdir().unwrap();
    let silent = dir.path().join("silence.wav");
    write_wav(&silent, &vec![0i16; 48_000]);
    let err = align_file(&silent, &words_from_text("hello there my friend"), &ctx).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("silence.wav") && msg.contains("silent"),
        "{msg}"
    );
    // Digits and non-ASCII in the transcript of real speech.
    let (wav, _) = festival(
        "In twenty nineteen the cafe opened on the third of May.",
        dir.path(),
        99,
    );
    let a = align_text(&wav, "In 2019 the café opened on the 3rd of May.");
    assert!(a.unaligned_words.is_empty(), "{:?}", a.unaligned_words);
    assert!(a.words.iter().all(|w| w.aligned));
}

#[test]
fn a_different_recordings_transcript_scores_lower() {
    let Some(clip) = common::clip("clip-d.mp4") else {
        return;
    };
    let right = align_text(&clip, &transcript_of("clip-d.mp4"));
    let wrong = align_text(
        &clip,
        "The museum shows paintings sculptures and photographs from many countries while seven tall ships sail away toward the cold northern sea",
    );
    let median = |a: &Alignment| {
        let mut c: Vec<f32> = a.words.iter().filter_map(|w| w.confidence).collect();
        c.sort_by(|a, b| a.total_cmp(b));
        c[c.len() / 2]
    };
    let (r, w) = (median(&right), median(&wrong));
    eprintln!(
        "clip-d median word confidence: right transcript {r:.3}, unrelated transcript {w:.3}"
    );
    assert!(w < r, "unrelated transcript should fit worse ({w} vs {r})");
}

/// Speed over ≥ 60 s of real speech (clips a–d concatenated). A benchmark, not a unit
/// test: `make bench` runs it in release and prints the number.
#[test]
#[ignore = "benchmark: run with `make bench`"]
fn bench_alignment_speed() {
    let mut audio = Vec::new();
    let mut text = String::new();
    for name in ["clip-a.mp4", "clip-b.mp4", "clip-c.mp4", "clip-d.mp4"] {
        let Some(clip) = common::clip(name) else {
            return;
        };
        let r = AudioReader::open(&clip, Some(16_000), Some(1))
            .unwrap()
            .unwrap();
        audio.extend(r.read_all().unwrap().data);
        text.push_str(&transcript_of(name));
        text.push(' ');
    }
    let seconds = audio.len() as f64 / 16_000.0;
    let model = ModelPaths::locate().unwrap();
    let started = std::time::Instant::now();
    let a = align(
        &words_from_text(&text),
        &audio,
        &model,
        &JobContext::silent(),
    )
    .unwrap();
    let elapsed = started.elapsed().as_secs_f64();
    eprintln!(
        "alignment speed: {seconds:.1} s of audio in {elapsed:.2} s = {:.1}x real time ({} words, {} unaligned, {} threads)",
        seconds / elapsed,
        a.words.len(),
        a.unaligned_words.len(),
        rayon::current_num_threads()
    );
    assert!(seconds >= 60.0);
}

/// The last-resort placement (DTW against espeak-ng speech of the words) on real speech with
/// human word timings: clip-e (GRID), every word placed from the synthetic speech alone.
#[test]
fn synthetic_speech_fallback_places_words_near_their_human_times() {
    let Some(clip) = common::clip("clip-e.mpg") else {
        return;
    };
    let audio = retake::engine::media::AudioReader::open(&clip, Some(16_000), Some(1))
        .unwrap()
        .unwrap()
        .read_all()
        .unwrap();
    let words: Vec<String> = ["set", "white", "with", "p", "two", "soon"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // clip-e.transcript.txt (GRID .align, units of 1/25000 s).
    let human = [0.49, 0.77, 1.09, 1.22, 1.44, 1.73];
    let spans = retake::engine::align::place_by_synthetic_speech(&words, &audio.data).unwrap();
    let mut err: Vec<f64> = spans
        .iter()
        .zip(human)
        .map(|(s, h)| (s.0 - h).abs())
        .collect();
    eprintln!("fallback on clip-e: {spans:.2?}, start errors {err:.3?}");
    err.sort_by(f64::total_cmp);
    assert!(spans.windows(2).all(|w| w[0].0 <= w[1].0), "in order");
    assert!(
        err[err.len() / 2] <= 0.08,
        "median start error {}",
        err[err.len() / 2]
    );
}

/// Words the acoustic aligner cannot place still get times, marked as fallback with a low
/// confidence and no phones, never as aligned: clip-e (3 s) with far more words than it holds.
#[test]
fn words_the_aligner_cannot_place_get_fallback_times() {
    let Some(clip) = common::clip("clip-e.mpg") else {
        return;
    };
    let text = format!(
        "set white with p two soon {}",
        "bin blue at f nine again ".repeat(8)
    );
    let a = align_text(&clip, &text);
    let fallback: Vec<&retake::engine::align::AlignedWord> = a
        .words
        .iter()
        .filter(|w| w.timing() == retake::engine::align::Timing::Fallback)
        .collect();
    eprintln!(
        "{} words: {} aligned, {} fallback",
        a.words.len(),
        a.words.iter().filter(|w| w.aligned).count(),
        fallback.len()
    );
    assert!(
        !fallback.is_empty(),
        "this text cannot be aligned to 3 s of speech"
    );
    assert!(
        a.words.iter().all(|w| w.start.is_some() && w.end.is_some()),
        "every word has a time"
    );
    for w in &fallback {
        assert!(!w.aligned && w.confidence.unwrap_or(1.0) <= 0.05, "{w:?}");
        assert!(a
            .unaligned_words
            .iter()
            .any(|&i| std::ptr::eq(&a.words[i], *w)));
    }
    let timed = a.timed_words();
    assert!(timed.iter().all(|w| w.is_timed()));
    let starts: Vec<f64> = a.words.iter().filter_map(|w| w.start).collect();
    assert!(
        starts.windows(2).all(|p| p[0] <= p[1] + 1e-6),
        "in order: {starts:?}"
    );
}
