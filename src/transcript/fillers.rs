//! Filler-word detection: hesitations ("um", "uh", "er", "ah", "hmm", "mm"), stutters
//! ("b- because", "th-the"), immediate repetitions ("the the", "I I", "I think I think") and
//! the discourse fillers "you know", "I mean" and "like" when context says they are fillers.
//!
//! Results are *candidates* with a reason, for the user to accept; nothing is removed here.
//! The discourse heuristics prefer missing a filler to flagging a content word: "like" and
//! "I mean" count only when set off by commas (or next to a hesitation), "you know" only
//! when it is a parenthetical (not "do you know", "you know what", "if you know"). Works on
//! display text, so punctuation from the transcript helps. No I/O.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::timeline::Word;

use super::normalize::{ends_sentence, match_key};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FillerReason {
    /// A hesitation sound: um, uh, er, ah, hmm, mm.
    Hesitation,
    /// A cut-off word start: "b- because".
    Stutter,
    /// The same word or phrase said twice or more in a row.
    Repetition,
    /// "you know", "I mean", "like" used as a filler.
    Discourse,
}

/// A suggested deletion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillerCandidate {
    /// First word of the filler (a repetition spans all its copies).
    pub start_word: usize,
    /// One past the last word.
    pub end_word: usize,
    /// The words that would be deleted (for a repetition: all copies but the last).
    pub delete: Range<usize>,
    /// The words of `start_word..end_word` as displayed.
    pub text: String,
    pub reason: FillerReason,
    /// Human-readable reason, e.g. `repetition of "the"`.
    pub detail: String,
}

/// Doubled words that are usually intended ("that that", "had had", "very very", "no no").
const INTENDED_DOUBLES: &[&str] = &[
    "that", "had", "is", "very", "really", "no", "yes", "bye", "ha", "hey", "knock", "blah", "tsk",
    "la", "na", "go", "far", "more", "so", "well", "yeah", "now", "ho", "boo",
];

/// Whether a match key is a hesitation sound.
pub fn is_hesitation(key: &str) -> bool {
    let k = key.as_bytes();
    let run = |s: &[u8], c: u8| s.iter().take_while(|&&b| b == c).count();
    let all = |s: &[u8], set: &[u8]| !s.is_empty() && s.iter().all(|b| set.contains(b));
    match k.first() {
        Some(b'u') => {
            let n = run(k, b'u');
            all(&k[n..], b"mh")
        }
        Some(b'e') => {
            let n = run(k, b'e');
            let r = run(&k[n..], b'r');
            r > 0 && k[n + r..].iter().all(|&b| b == b'm')
        }
        Some(b'a') => {
            let n = run(k, b'a');
            n < k.len() && k[n..].iter().all(|&b| b == b'h')
        }
        Some(b'h') => {
            let n = run(k, b'h');
            n < k.len() && k[n..].iter().all(|&b| b == b'm')
        }
        Some(b'm') => k.len() >= 2 && k.iter().all(|&b| b == b'm'),
        _ => false,
    }
}

/// Prefixes written with a hyphen that are not stutters ("re-record", "co-host").
const WORD_PREFIXES: &[&str] = &[
    "re", "co", "de", "pre", "un", "non", "ex", "bi", "tri", "anti", "pro", "sub", "mis", "dis",
    "in", "im", "semi", "self", "multi", "mid", "post", "e", "t", "x", "u",
];

struct Ctx<'w> {
    words: &'w [Word],
    keys: Vec<String>,
}

impl Ctx<'_> {
    fn key(&self, i: usize) -> &str {
        self.keys.get(i).map(String::as_str).unwrap_or("")
    }

    /// A comma (or dash, semicolon, ellipsis) right after word `i`.
    fn pause_after(&self, i: usize) -> bool {
        self.words.get(i).is_some_and(|w| {
            let t = w.text.trim_end_matches(['"', '\'', '”', '’', ')']);
            t.ends_with([',', ';', '—', '–', '-']) || t.ends_with("...")
        })
    }

    fn sentence_end_after(&self, i: usize) -> bool {
        let next = self.words.get(i + 1).map(|w| w.text.as_str());
        self.words
            .get(i)
            .is_some_and(|w| ends_sentence(&w.text, next))
    }

    fn sentence_start(&self, i: usize) -> bool {
        i == 0 || self.sentence_end_after(i - 1)
    }

    fn text(&self, r: Range<usize>) -> String {
        self.words[r]
            .iter()
            .map(|w| w.text.as_str())
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// Word `i` opens a parenthetical: start of sentence, after a pause, after a filler or a
    /// conjunction.
    fn opens_aside(&self, i: usize) -> bool {
        self.sentence_start(i)
            || self.pause_after(i - 1)
            || is_hesitation(self.key(i - 1))
            || matches!(
                self.key(i - 1),
                "and" | "but" | "so" | "or" | "well" | "then"
            )
    }

    /// Word `i` closes a parenthetical: pause or sentence end after it, or a hesitation next.
    fn closes_aside(&self, i: usize) -> bool {
        self.pause_after(i) || self.sentence_end_after(i) || is_hesitation(self.key(i + 1))
    }
}

fn repetition_at(ctx: &Ctx, i: usize) -> Option<(usize, usize)> {
    for n in (1..=3).rev() {
        let phrase = |s: usize| &ctx.keys[s..s + n];
        if i + 2 * n > ctx.keys.len() || phrase(i).iter().any(String::is_empty) {
            continue;
        }
        if n == 1 && INTENDED_DOUBLES.contains(&ctx.key(i)) {
            continue;
        }
        let mut copies = 1;
        while i + (copies + 1) * n <= ctx.keys.len()
            && phrase(i + copies * n) == phrase(i)
            && !ctx.sentence_end_after(i + copies * n - 1)
        {
            copies += 1;
        }
        if copies > 1 {
            return Some((n, copies));
        }
    }
    None
}

fn stutter_at(ctx: &Ctx, i: usize) -> bool {
    let key = ctx.key(i);
    let raw = ctx.words[i].text.trim_end_matches([',', '.']);
    if raw.ends_with('-') && !key.is_empty() {
        let next = ctx.key(i + 1);
        return next.starts_with(key);
    }
    let parts: Vec<&str> = key.split('-').collect();
    parts.len() >= 2
        && !WORD_PREFIXES.contains(&parts[0])
        && parts.iter().all(|p| !p.is_empty())
        && parts
            .windows(2)
            .all(|w| w[1].starts_with(w[0]) && w[0].len() <= 3)
}

/// Filler candidates in word order; no word belongs to two candidates.
pub fn detect_fillers(words: &[Word]) -> Vec<FillerCandidate> {
    let ctx = Ctx {
        words,
        keys: words.iter().map(|w| match_key(&w.text)).collect(),
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < words.len() {
        let key = ctx.key(i);
        let single = |reason, detail: String| FillerCandidate {
            start_word: i,
            end_word: i + 1,
            delete: i..i + 1,
            text: ctx.text(i..i + 1),
            reason,
            detail,
        };
        if is_hesitation(key) {
            out.push(single(
                FillerReason::Hesitation,
                format!("hesitation {key:?}"),
            ));
            i += 1;
            continue;
        }
        if stutter_at(&ctx, i) {
            out.push(single(
                FillerReason::Stutter,
                format!("cut-off start {key:?}"),
            ));
            i += 1;
            continue;
        }
        if let Some((n, copies)) = repetition_at(&ctx, i) {
            let end = i + n * copies;
            out.push(FillerCandidate {
                start_word: i,
                end_word: end,
                delete: i..end - n,
                text: ctx.text(i..end),
                reason: FillerReason::Repetition,
                detail: format!("repetition of {:?}", ctx.keys[i..i + n].join(" ")),
            });
            i = end;
            continue;
        }
        if let Some(len) = discourse_at(&ctx, i) {
            let phrase = ctx.keys[i..i + len].join(" ");
            out.push(FillerCandidate {
                start_word: i,
                end_word: i + len,
                delete: i..i + len,
                text: ctx.text(i..i + len),
                reason: FillerReason::Discourse,
                detail: format!("discourse filler {phrase:?}"),
            });
            i += len;
            continue;
        }
        i += 1;
    }
    out
}

/// Length of a discourse filler starting at `i` (2 for "you know"/"I mean", 1 for "like").
fn discourse_at(ctx: &Ctx, i: usize) -> Option<usize> {
    let prev = if i == 0 { "" } else { ctx.key(i - 1) };
    match (ctx.key(i), ctx.key(i + 1)) {
        ("you", "know") => {
            let asks = matches!(
                prev,
                "do" | "did" | "don't" | "didn't" | "if" | "as" | "what" | "would" | "will"
            );
            let aside = (i == 0 || ctx.opens_aside(i)) && ctx.closes_aside(i + 1);
            // "You know, …" at a sentence start needs the comma; "you know?" at the end works.
            (aside && !asks && !ctx.pause_after(i)).then_some(2)
        }
        ("i", "mean") => {
            let content = matches!(prev, "what" | "do" | "did" | "if" | "you");
            let aside = (i == 0 || ctx.opens_aside(i)) && ctx.pause_after(i + 1);
            (aside && !content).then_some(2)
        }
        ("like", _) if i > 0 => {
            let before = ctx.pause_after(i - 1) || is_hesitation(prev);
            let after = ctx.pause_after(i) || is_hesitation(ctx.key(i + 1));
            let verb_or_subject = matches!(
                prev,
                "i" | "you"
                    | "we"
                    | "they"
                    | "he"
                    | "she"
                    | "would"
                    | "to"
                    | "don't"
                    | "didn't"
                    | "i'd"
                    | "you'd"
                    | "we'd"
                    | "looks"
                    | "look"
                    | "feel"
                    | "feels"
                    | "just"
            );
            // "was, like, huge" — but not "I like, um, …" unless set off on both sides.
            let filler = before && after && (!verb_or_subject || ctx.pause_after(i - 1));
            filler.then_some(1)
        }
        _ => None,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::transcript::normalize::words_from_text;

    #[test]
    fn hesitation_sounds() {
        for k in [
            "um", "umm", "uh", "uhh", "uhm", "er", "erm", "ah", "ahh", "hmm", "hm", "mm",
        ] {
            assert!(is_hesitation(k), "{k}");
        }
        for k in [
            "us", "up", "me", "m", "a", "h", "are", "ham", "hum", "uk", "era", "ha",
        ] {
            assert!(!is_hesitation(k), "{k}");
        }
    }

    #[test]
    fn finds_ten_planted_fillers_and_no_content_word() {
        // Ten planted fillers, and sentences where "like", "you know", "I mean" and doubled
        // words are content.
        let text = "So, um, I think the the main idea is simple. You know, we record \
            once and, uh, edit the text. It was, like, really fast. I mean, the video just \
            follows. Hmm, we tried it on a a long interview and er it worked. B- because \
            it's text we can cut anything. Do you know what I mean? I like this tool, I \
            mean it. She said that that was fine, and I had had enough. Like I said, you \
            know what to do. What I mean, is clear. I feel like, honestly, fine. It looks \
            like rain. If you know, tell me. We re-record very very often.";
        let words = words_from_text(text);
        let found = detect_fillers(&words);
        let texts: Vec<&str> = found.iter().map(|f| f.text.as_str()).collect();
        assert_eq!(
            texts,
            [
                "um,",
                "the the",
                "You know,",
                "uh,",
                "like,",
                "I mean,",
                "Hmm,",
                "a a",
                "er",
                "B-"
            ]
        );
        let reasons: Vec<FillerReason> = found.iter().map(|f| f.reason).collect();
        use FillerReason::*;
        assert_eq!(
            reasons,
            [
                Hesitation, Repetition, Discourse, Hesitation, Discourse, Discourse, Hesitation,
                Repetition, Hesitation, Stutter
            ]
        );
        let rep = &found[1];
        assert_eq!((rep.start_word, rep.end_word), (4, 6));
        assert_eq!(rep.delete, 4..5, "keep the last copy");
        for f in &found {
            assert_eq!(
                f.text,
                words[f.start_word..f.end_word]
                    .iter()
                    .map(|w| w.text.as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
    }

    #[test]
    fn phrase_repetitions_and_stutters() {
        let words = words_from_text("I think I think we should th-the go, b- but I I fine");
        let found = detect_fillers(&words);
        let kinds: Vec<(FillerReason, &str)> =
            found.iter().map(|f| (f.reason, f.text.as_str())).collect();
        assert_eq!(
            kinds,
            [
                (FillerReason::Repetition, "I think I think"),
                (FillerReason::Stutter, "th-the"),
                (FillerReason::Stutter, "b-"),
                (FillerReason::Repetition, "I I"),
            ]
        );
        assert_eq!(found[0].delete, 0..2);
    }
}
