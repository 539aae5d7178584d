//! Are new words understood? (issue 25, acceptance 3.) 20 single-word and 5 three-word
//! insertions over clip-a, clip-b and clip-f, placed where they read well (Whisper's
//! language model drops a word that makes no sense where it is, however clearly it is
//! said), each planned as the export plans it, its audio
//! rendered, and the edited sentence recognized by retake's Whisper (base); an inserted word
//! counts as heard when that transcript has it as often as the edited sentence does. Own voice (unit selection + WSOLA) and espeak-ng TTS.
//!
//! A benchmark, `make bench` (`cargo test --release --test intelligibility -- --ignored
//! --nocapture`): annotating the three clips and 50 recognitions take minutes.
//! `RETAKE_BENCH_TTS=en-us` picks another espeak-ng voice for the TTS rows (default: what `--voice tts` picks
//! for an English project, `en-us`). `RETAKE_BENCH_OWN_ONLY=1` skips the TTS rows;
//! `RETAKE_BENCH_UNITS=1` lists each own-voice unit (source phones and stretch).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use retake::engine::asr::Recognizer;
use retake::engine::blend::VoiceChoice;
use retake::engine::job::JobContext;
use retake::engine::media::AudioReader;
use retake::engine::project::Project;
use retake::transcript::word_edit::EditedTranscript;

/// The insertions, where a creator would put them (a word the sentence reads well with):
/// `left | right` marks the place between two runs of source words; 20 single words and 5
/// of three words.
const INSERTIONS: [(&str, &str, &str); 25] = [
    ("clip-a.mp4", "for a | long time", "really"),
    ("clip-a.mp4", "was the | first time", "very"),
    ("clip-a.mp4", "any other | city", "big"),
    ("clip-a.mp4", "it's a | speed train", "high"),
    ("clip-a.mp4", "cities in | china", "southern"),
    (
        "clip-a.mp4",
        "need to travel | to shanghai",
        "by fast train",
    ),
    ("clip-b.mp4", "want to | wish you", "personally"),
    ("clip-b.mp4", "and your | families", "loving"),
    ("clip-b.mp4", "i've been | proud", "so"),
    ("clip-b.mp4", "to host | diwali", "many"),
    ("clip-b.mp4", "and i | visited", "first"),
    ("clip-b.mp4", "some wonderful | children", "young"),
    (
        "clip-b.mp4",
        "celebrate the | festival",
        "beautiful and ancient",
    ),
    ("clip-b.mp4", "white house | and be", "every single year"),
    ("clip-f.mp4", "the u.s. is | on the verge", "finally"),
    ("clip-f.mp4", "do that | job", "difficult"),
    ("clip-f.mp4", "describe the | pain", "terrible"),
    ("clip-f.mp4", "so many | lives", "innocent"),
    ("clip-f.mp4", "war is | hell", "truly"),
    ("clip-f.mp4", "that | thursday felt", "last"),
    ("clip-f.mp4", "that is | politics", "simply"),
    ("clip-f.mp4", "of these | political attacks", "vicious"),
    ("clip-f.mp4", "this wasn't | monday", "just"),
    (
        "clip-f.mp4",
        "for the troops | leaving",
        "and their families",
    ),
    ("clip-f.mp4", "often said | that war", "by many soldiers"),
];
const CLIPS: [&str; 3] = ["clip-a.mp4", "clip-b.mp4", "clip-f.mp4"];

fn tokens(text: &str) -> Vec<String> {
    text.split_whitespace()
        .map(|w| {
            w.chars()
                .filter(|c| c.is_alphanumeric() || *c == '\'')
                .collect::<String>()
                .to_lowercase()
        })
        .filter(|w| !w.is_empty())
        .collect()
}

/// Interleaved audio `[a, b)` seconds, as 16 kHz mono through the same resampler as every
/// other audio (a temporary WAV file).
fn mono16(audio: &[f32], rate: u32, channels: u16, a: f64, b: f64, dir: &Path) -> Vec<f32> {
    let ch = usize::from(channels);
    let (s, e) = (
        ((a * f64::from(rate)) as usize * ch).min(audio.len()),
        ((b * f64::from(rate)) as usize * ch).min(audio.len()),
    );
    let data = &audio[s..e];
    let path = dir.join("segment.wav");
    let pcm: Vec<i16> = data
        .iter()
        .map(|&x| retake::engine::media::to_pcm16(x))
        .collect();
    std::fs::write(
        &path,
        retake::engine::media::pcm16_wav(rate, channels, &pcm),
    )
    .unwrap();
    AudioReader::open(&path, Some(16_000), Some(1))
        .unwrap()
        .unwrap()
        .read_all()
        .unwrap()
        .data
}

/// One insertion: before source word `at`, the words, and the sentence it goes into.
struct Insertion {
    at: usize,
    words: Vec<String>,
    sentence: std::ops::Range<usize>,
}

/// Where `place` (`left | right`, lower-case words as [`tokens`] writes them) is in `p`.
fn insertion(p: &Project, place: &str, new: &str) -> Insertion {
    let words = tokens(
        &p.transcript
            .words
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" "),
    );
    let (left, right) = place.split_once('|').unwrap();
    let (left, right) = (tokens(left), tokens(right));
    let pattern: Vec<&String> = left.iter().chain(&right).collect();
    let start = (0..words.len())
        .find(|&i| {
            pattern
                .iter()
                .enumerate()
                .all(|(k, w)| words.get(i + k) == Some(*w))
        })
        .unwrap_or_else(|| panic!("{place:?} is in the transcript"));
    let at = start + left.len();
    let sentence = retake::transcript::sentences(&p.transcript.words)
        .into_iter()
        .find(|s| s.contains(&(at - 1)))
        .unwrap();
    Insertion {
        at,
        words: new.split(' ').map(str::to_string).collect(),
        sentence,
    }
}

/// The own-voice units of `plan`: each unit's source phones (as the source words' phone
/// alignment names them) and its stretch.
fn print_units(plan: &retake::timeline::plan::Plan, words: &[retake::timeline::Word]) {
    let rate = f64::from(plan.sample_rate);
    for piece in &plan.audio {
        let retake::timeline::plan::AudioSource::OwnVoice { units, .. } = &piece.source else {
            continue;
        };
        let mut line = String::new();
        for u in units {
            let (a, b) = (
                u.source_start as f64 / rate,
                (u.source_start + u.source_len()) as f64 / rate,
            );
            let phones: Vec<&str> = words
                .iter()
                .flat_map(|w| &w.phones)
                .filter(|p| p.end.0 > a + 0.005 && p.start.0 < b - 0.005)
                .map(|p| p.symbol.as_str())
                .collect();
            line += &format!(
                " [{:.2}-{:.2} {} x{:.2}]",
                a,
                b,
                phones.join(" "),
                u.out_len() as f64 / u.source_len().max(1) as f64
            );
        }
        println!("        units:{line}");
    }
}

#[test]
#[ignore = "benchmark: make bench"]
fn bench_inserted_words_are_understood() {
    common::xdg_runtime();
    let dir = tempfile::tempdir().unwrap();
    let asr = Recognizer::load("base").expect("Whisper base (make setup installs it)");
    let ctx = JobContext::silent();
    // (voice, heard words, words, heard insertions, insertions)
    let mut totals = [("own", 0, 0, 0, 0), ("tts", 0, 0, 0, 0)];
    println!("clip    voice  inserted                 heard  Whisper of the edited sentence");
    for clip in CLIPS {
        let Some(path) = common::annotated(clip, dir.path()) else {
            eprintln!("SKIPPED: {clip} is not in the media folder");
            return;
        };
        let p = Project::open(&path).unwrap();
        let plan_in: Vec<Insertion> = INSERTIONS
            .iter()
            .filter(|(c, _, _)| *c == clip)
            .map(|(_, place, new)| insertion(&p, place, new))
            .collect();
        let words = &p.transcript.words;
        for ins in &plan_in {
            let mut edited: Vec<String> = words.iter().map(|w| w.text.clone()).collect();
            let at = ins.at;
            for (j, w) in ins.words.iter().enumerate() {
                edited.insert(at + j, w.clone());
            }
            let text = edited.join(" ");
            let edit = EditedTranscript::of_text(words, &text);
            let own_only = std::env::var_os("RETAKE_BENCH_OWN_ONLY").is_some();
            for (v, total) in totals.iter_mut().enumerate() {
                if v == 1 && own_only {
                    total.4 += 1;
                    continue;
                }
                let voice = if v == 0 {
                    VoiceChoice::Own
                } else {
                    VoiceChoice::Tts {
                        voice: std::env::var("RETAKE_BENCH_TTS")
                            .unwrap_or_else(|_| retake::engine::blend::default_tts_voice("en")),
                    }
                };
                let (_, plan) =
                    retake::engine::export::plan_for_export(&p, &edit, voice, &ctx).unwrap();
                let audio = retake::engine::voice::render_project(&plan, &p).unwrap();
                if v == 0 && std::env::var_os("RETAKE_BENCH_UNITS").is_some() {
                    print_units(&plan, words);
                }
                // The edited sentence: its first word to its last (shifted by the insertion).
                let first = plan.word_times[ins.sentence.start][0];
                let last = plan.word_times[ins.sentence.end - 1 + ins.words.len()][1];
                let samples = mono16(
                    &audio,
                    plan.sample_rate,
                    plan.channels,
                    (first - 0.3).max(0.0),
                    last + 0.3,
                    dir.path(),
                );
                let heard = asr.recognize(&samples, Some("en"), &ctx).unwrap();
                // Heard: the transcript has the word as often as the edited sentence does
                // (a function word such as "the" may be in the sentence already).
                let got = tokens(&heard.text);
                let sentence = tokens(
                    &edited[ins.sentence.start..ins.sentence.end + ins.words.len()].join(" "),
                );
                let count = |list: &[String], w: &String| list.iter().filter(|x| *x == w).count();
                let n = ins
                    .words
                    .iter()
                    .filter(|w| count(&got, w) >= count(&sentence, w))
                    .count();
                total.1 += n;
                total.2 += ins.words.len();
                total.3 += usize::from(n == ins.words.len());
                total.4 += 1;
                println!(
                    "{:<7} {:<6} {:<24} {}/{}    {}",
                    clip.trim_end_matches(".mp4"),
                    total.0,
                    ins.words.join(" "),
                    n,
                    ins.words.len(),
                    heard.text.trim()
                );
            }
        }
    }
    for (voice, heard, words, whole, insertions) in totals {
        println!(
            "{voice}: {heard} of {words} inserted words heard ({:.0} %), {whole} of {insertions} insertions whole",
            100.0 * heard as f64 / words.max(1) as f64
        );
        assert_eq!(
            insertions, 25,
            "every insertion was planned, rendered and recognized"
        );
    }
}
