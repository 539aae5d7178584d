//! TTS voices timed by the synthesizer (issue 25): espeak-ng speaks the new words through its
//! library ([`crate::engine::espeak_lib::synth`]) and reports where each word and phoneme
//! starts, so a take's phones and their lengths are the synthesizer's own, in any language
//! espeak-ng has — no aligner, and none of another language.
//!
//! English voices' phonemes are written in ARPABET, the corpus's symbols, so the search can
//! match the same phoneme and not only the same viseme; other languages keep IPA and are
//! matched by viseme (an English corpus serves German words).

use crate::engine::align::AlignedPhone;
use crate::engine::espeak_lib::synth::{Mark, Speech};
use crate::transcript::english_ipa::arpabet_from_english_ipa;
use crate::transcript::viseme::viseme_of;

/// Per word its span, and the phones (with their word), in seconds into the speech.
pub type Timed = (Vec<[f64; 2]>, Vec<AlignedPhone>);

/// Whether espeak-ng voice `voice` speaks English (`en`, `en-us`, `en+f3`, …).
pub fn is_english(voice: &str) -> bool {
    voice
        .split(['-', '+', '_'])
        .next()
        .is_some_and(|l| l.eq_ignore_ascii_case("en"))
}

/// The words' spans and the phones of `speech`, which said `words` joined by spaces.
/// Every phoneme lasts until the next one (or a pause) starts; pauses are `sp`. A word the
/// synthesizer gave no phoneme (punctuation) gets an empty span where the previous ended.
pub fn timed(speech: &Speech, words: &[String], voice: &str) -> Result<Timed, String> {
    let english = is_english(voice);
    let mut starts = Vec::with_capacity(words.len());
    let mut at = 0usize;
    for w in words {
        starts.push(at);
        at += w.chars().count() + 1;
    }
    let word_at = |c: usize| starts.partition_point(|&s| s <= c).checked_sub(1);
    let rate = f64::from(speech.rate.max(1));
    let end_sample = speech.samples.len() as u64;
    let mut word: Option<usize> = None;
    // (start sample, IPA, word) of each phoneme and pause.
    let mut raw: Vec<(u64, &str, Option<usize>)> = Vec::new();
    for (sample, mark) in &speech.marks {
        match mark {
            Mark::Word { char_start, .. } => word = word_at(*char_start),
            Mark::Phoneme { ipa } => raw.push((*sample, ipa.as_str(), word)),
        }
    }
    let mut phones = Vec::new();
    for (k, &(start, ipa, word)) in raw.iter().enumerate() {
        let end = raw.get(k + 1).map_or(end_sample, |n| n.0).min(end_sample);
        if end <= start {
            continue;
        }
        let (a, b) = (start as f64 / rate, end as f64 / rate);
        let ipa = ipa.trim_matches(['ˈ', 'ˌ']);
        if ipa.is_empty() {
            phones.push(phone("sp".into(), a, b, None));
            continue;
        }
        let labels = labels_of(unnamed(ipa, voice), english)?;
        let step = (b - a) / labels.len() as f64;
        for (j, label) in labels.into_iter().enumerate() {
            let s = a + step * j as f64;
            phones.push(phone(label, s, s + step, word));
        }
    }
    // Each word's first and last phone (phones are in order), in one pass.
    let mut found: Vec<Option<[f64; 2]>> = vec![None; words.len()];
    for p in &phones {
        if let Some(span) = p.word.and_then(|w| found.get_mut(w)) {
            *span = Some(span.map_or([p.start, p.end], |s| [s[0], p.end]));
        }
    }
    let mut spans = Vec::with_capacity(words.len());
    let mut last_end = 0.0;
    for span in found {
        let span = span.unwrap_or([last_end, last_end]);
        last_end = span[1];
        spans.push(span);
    }
    Ok((spans, phones))
}

/// espeak-ng 1.51 writes `??` for the IPA of a phoneme its tables give no IPA name: in
/// German the short u before a vocalized r (`UR` in its own notation: "kurz", "durch",
/// "Geburt"), said [ʊɐ̯]. Other unnamed phonemes stay `??` and are refused by name.
fn unnamed<'a>(ipa: &'a str, voice: &str) -> &'a str {
    let language = voice.split(['-', '+', '_']).next().unwrap_or(voice);
    match (ipa, language.to_ascii_lowercase().as_str()) {
        ("??", "de") => "ʊɐ",
        _ => ipa,
    }
}

fn phone(label: String, start: f64, end: f64, word: Option<usize>) -> AlignedPhone {
    AlignedPhone {
        label,
        start,
        end,
        word,
    }
}

/// The search labels of one espeak-ng phoneme: ARPABET without stress for English (an
/// r-coloured triphthong such as `aɪɚ` is two phones sharing its time), IPA otherwise.
fn labels_of(ipa: &str, english: bool) -> Result<Vec<String>, String> {
    if english {
        if let Ok(arpabet) = arpabet_from_english_ipa(ipa) {
            if !arpabet.is_empty() {
                return Ok(arpabet
                    .into_iter()
                    .map(|p| p.trim_end_matches(|c: char| c.is_ascii_digit()).to_string())
                    .collect());
            }
        }
    }
    match viseme_of(ipa) {
        Some(_) => Ok(vec![ipa.to_string()]),
        None => Err(format!(
            "espeak-ng phoneme {ipa:?} has no viseme (expected an IPA phone; espeak-ng writes ?? for a phoneme it has no IPA name for)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speech(marks: Vec<(u64, Mark)>, len: usize) -> Speech {
        Speech {
            rate: 1000,
            samples: vec![0; len],
            marks,
        }
    }

    fn word(c: usize, n: usize) -> Mark {
        Mark::Word {
            char_start: c,
            chars: n,
        }
    }

    fn ph(ipa: &str) -> Mark {
        Mark::Phoneme { ipa: ipa.into() }
    }

    #[test]
    fn phonemes_last_until_the_next_and_words_span_their_phonemes() {
        let words = ["Guten".to_string(), "—".into(), "Tag!".into()];
        let s = speech(
            vec![
                (0, word(0, 5)),
                (10, ph("ɡ")),
                (50, ph("uː")),
                (200, ph("t")),
                (240, ph("ə")),
                (260, ph("n")),
                (300, ph("")),
                (400, word(8, 3)),
                (400, ph("")),
                (400, ph("t")),
                (450, ph("ˈaː")),
                (600, ph("k")),
            ],
            700,
        );
        let (spans, phones) = timed(&s, &words, "de").unwrap();
        assert_eq!(spans, [[0.01, 0.3], [0.3, 0.3], [0.4, 0.7]]);
        let labels: Vec<&str> = phones.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(labels, ["ɡ", "uː", "t", "ə", "n", "sp", "t", "aː", "k"]);
        assert_eq!(phones[5].word, None);
        assert_eq!(phones[6].word, Some(2));
        assert!((phones[1].end - 0.2).abs() < 1e-12 && (phones[8].end - 0.7).abs() < 1e-12);
        for p in phones.windows(2) {
            assert!((p[0].end - p[1].start).abs() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn english_phonemes_are_written_in_arpabet_and_a_triphthong_shares_its_time() {
        let s = speech(vec![(0, word(0, 4)), (0, ph("f")), (100, ph("aɪə"))], 300);
        let (_, phones) = timed(&s, &["fire".to_string()], "en-us").unwrap();
        let labels: Vec<&str> = phones.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(labels, ["F", "AY", "AH"]);
        assert!((phones[1].end - 0.2).abs() < 1e-12 && (phones[2].start - 0.2).abs() < 1e-12);
        let (_, ipa) = timed(&s, &["fire".to_string()], "fr").unwrap();
        assert_eq!(ipa[1].label, "aɪə");
    }

    #[test]
    fn a_phoneme_without_a_viseme_is_named() {
        let s = speech(vec![(0, word(0, 1)), (0, ph("??"))], 10);
        let e = timed(&s, &["x".to_string()], "fr").unwrap_err();
        assert!(e.contains("\"??\""), "{e}");
        // German's one unnamed phoneme is the u of "kurz" before a vocalized r.
        let (_, de) = timed(&s, &["x".to_string()], "de").unwrap();
        assert_eq!(de[0].label, "ʊɐ");
        assert!(viseme_of("ʊɐ").is_some());
    }

    #[test]
    fn english_voice_names() {
        for v in ["en", "en-us", "en+f3", "EN-GB"] {
            assert!(is_english(v), "{v}");
        }
        for v in ["de", "es", "fr-fr", "ena"] {
            assert!(!is_english(v), "{v}");
        }
    }
}
