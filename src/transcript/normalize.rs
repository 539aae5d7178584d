//! Tokenizing and normalizing transcript text: display tokens, match keys, spoken forms and
//! sentence boundaries.
//!
//! - A *display token* is what the user sees as one word, punctuation attached ("Hello,").
//!   Punctuation-only chunks ("—", "...") are attached to the preceding token.
//! - A *match key* ([`match_key`]) compares words of two transcripts: lower case, curly
//!   apostrophes straightened, surrounding punctuation dropped ("Hello," == "hello").
//! - *Spoken words* ([`spoken_words`]) are what a speaker says for a token, in lower case, as
//!   CMUdict keys: numbers and ordinals spelled out ("2019" → "twenty nineteen"), currency
//!   ("$5" → "five dollars"), abbreviations ("Dr." → "doctor") and symbols ("&" → "and").
//!
//! Pure functions on strings; no I/O, no dictionary access (that is `g2p`'s job).

use std::ops::Range;

use crate::timeline::Word;

use super::numbers::spell_number;

/// Symbols that are spoken and therefore survive as words and in match keys.
const SPOKEN_SYMBOLS: &[char] = &['$', '€', '£', '¥', '%', '&', '+', '@', '#', '='];

fn is_wordish(c: char) -> bool {
    c.is_alphanumeric() || SPOKEN_SYMBOLS.contains(&c)
}

/// Splits text into display tokens: on whitespace, and after em/en dashes that join words
/// ("yes—no" → "yes—", "no"); punctuation-only chunks join the previous token.
pub fn tokens(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut pending_prefix = String::new();
    for chunk in text.split_whitespace() {
        for piece in split_dashes(chunk) {
            if piece.chars().any(is_wordish) {
                let mut token = std::mem::take(&mut pending_prefix);
                token.push_str(piece);
                out.push(token);
            } else if let Some(last) = out.last_mut() {
                last.push(' ');
                last.push_str(piece);
            } else {
                pending_prefix.push_str(piece);
                pending_prefix.push(' ');
            }
        }
    }
    if !pending_prefix.is_empty() {
        // Text without a single word: keep it as one token rather than lose it.
        out.push(pending_prefix.trim_end().to_string());
    }
    out
}

fn split_dashes(chunk: &str) -> Vec<&str> {
    let mut pieces = Vec::new();
    let mut start = 0;
    let chars: Vec<(usize, char)> = chunk.char_indices().collect();
    for (k, &(i, c)) in chars.iter().enumerate() {
        let is_dash = matches!(c, '—' | '–');
        let next_wordish = chars.get(k + 1).is_some_and(|&(_, n)| n.is_alphanumeric());
        if is_dash && next_wordish && i > start {
            let end = i + c.len_utf8();
            pieces.push(&chunk[start..end]);
            start = end;
        }
    }
    pieces.push(&chunk[start..]);
    pieces.retain(|p| !p.is_empty());
    pieces
}

/// The display tokens of `text` as untimed words.
pub fn words_from_text(text: &str) -> Vec<Word> {
    tokens(text).into_iter().map(Word::untimed).collect()
}

/// The key used to compare words of two transcripts: lower case, `’` → `'`, surrounding
/// punctuation removed (spoken symbols such as `$` and `%` kept).
pub fn match_key(word_text: &str) -> String {
    let straight: String = word_text
        .chars()
        .map(|c| if matches!(c, '’' | '‘') { '\'' } else { c })
        .collect();
    straight
        .trim_matches(|c: char| !is_wordish(c))
        .to_lowercase()
}

/// The token with surrounding punctuation removed, keeping a leading apostrophe ("'bout")
/// and the final period of dotted abbreviations ("a.m.", "e.g.").
fn core(token: &str) -> String {
    let straight: String = token
        .chars()
        .map(|c| if matches!(c, '’' | '‘') { '\'' } else { c })
        .collect();
    let lead = straight.trim_start_matches(|c: char| !is_wordish(c) && c != '\'');
    let lead = if lead.starts_with("''") {
        lead.trim_start_matches('\'')
    } else {
        lead
    };
    let trimmed = lead.trim_end_matches(|c: char| !is_wordish(c));
    let rest = &lead[trimmed.len()..];
    let inner_dots = trimmed.contains('.');
    let initial = trimmed.chars().count() == 1 && trimmed.chars().all(char::is_alphabetic);
    if rest.starts_with('.') && (inner_dots || initial || is_abbreviation(&format!("{trimmed}."))) {
        format!("{trimmed}.")
    } else if rest.starts_with('\'') && trimmed.ends_with(char::is_alphabetic) {
        // Plural possessives and elisions: "activists'", "bein'", "ol'" (g2p strips the
        // apostrophe when the dictionary lacks the form, so quoted words still work).
        format!("{trimmed}'")
    } else {
        trimmed.to_string()
    }
}

fn is_abbreviation(lower_or_any: &str) -> bool {
    abbreviation(&lower_or_any.to_lowercase(), None).is_some()
}

fn starts_upper(next: Option<&str>) -> bool {
    next.and_then(|n| n.chars().find(|c| c.is_alphanumeric()))
        .is_some_and(char::is_uppercase)
}

fn starts_digit(next: Option<&str>) -> bool {
    next.and_then(|n| n.chars().find(|c| c.is_alphanumeric()))
        .is_some_and(|c| c.is_ascii_digit())
}

/// Expansion of a lower-case abbreviation (with its period); `next` is the following token.
fn abbreviation(lower: &str, next: Option<&str>) -> Option<&'static str> {
    Some(match lower {
        "dr." if starts_upper(next) || next.is_none() => "doctor",
        "dr." => "drive",
        "st." if starts_upper(next) => "saint",
        "st." => "street",
        "mr." => "mister",
        "mrs." => "missus",
        "ms." => "ms",
        "prof." => "professor",
        "jr." => "junior",
        "sr." => "senior",
        "mt." => "mount",
        "vs." | "vs" => "versus",
        "etc." => "et cetera",
        "e.g." => "for example",
        "i.e." => "that is",
        "approx." => "approximately",
        "no." if starts_digit(next) => "number",
        "nos." => "numbers",
        "inc." => "incorporated",
        "ltd." => "limited",
        "co." => "company",
        "corp." => "corporation",
        "dept." => "department",
        "fig." => "figure",
        "jan." => "january",
        "feb." => "february",
        "mar." => "march",
        "apr." => "april",
        "jun." => "june",
        "jul." => "july",
        "aug." => "august",
        "sep." | "sept." => "september",
        "oct." => "october",
        "nov." => "november",
        "dec." => "december",
        "&" => "and",
        "+" => "plus",
        "=" => "equals",
        "@" => "at",
        "%" => "percent",
        "#" => "number",
        "w/" => "with",
        _ => return None,
    })
}

/// What a speaker says for one display token, as lower-case words. `next` is the following
/// display token (abbreviations such as "Dr." and "No." depend on it). Empty for tokens that
/// are not spoken at all.
pub fn spoken_words(token: &str, next: Option<&str>) -> Vec<String> {
    let c = core(token);
    if c.is_empty() {
        return Vec::new();
    }
    let lower = c.to_lowercase();
    // "No." keeps its period in the core only where it is an abbreviation ("No. 5").
    let dotted = format!("{lower}.");
    let had_period = !lower.ends_with('.') && token.contains(&format!("{c}."));
    let expansion = abbreviation(&lower, next)
        .or_else(|| had_period.then(|| abbreviation(&dotted, next)).flatten());
    if let Some(expansion) = expansion {
        return expansion.split(' ').map(str::to_string).collect();
    }
    if !lower.bytes().any(|b| b.is_ascii_digit()) {
        return vec![lower];
    }
    let bare = lower.trim_end_matches('.');
    if let Some(words) = spell_number(bare) {
        return words;
    }
    // Mixed tokens: "covid-19", "mp3", "4k" — split at hyphens and letter/digit boundaries.
    let mut out = Vec::new();
    for part in bare.split(['-', '/']).filter(|p| !p.is_empty()) {
        for run in letter_digit_runs(part) {
            match spell_number(run) {
                Some(words) => out.extend(words),
                None => out.push(run.to_string()),
            }
        }
    }
    out
}

fn letter_digit_runs(s: &str) -> Vec<&str> {
    let mut runs = Vec::new();
    let mut start = 0;
    let mut prev: Option<bool> = None;
    for (i, ch) in s.char_indices() {
        let digitish = ch.is_ascii_digit() || matches!(ch, '.' | ',' | '$' | '%');
        if prev.is_some_and(|p| p != digitish) {
            runs.push(&s[start..i]);
            start = i;
        }
        prev = Some(digitish);
    }
    runs.push(&s[start..]);
    runs.retain(|r| r.chars().any(char::is_alphanumeric));
    runs
}

/// Abbreviations after which a period never ends a sentence (a name or number follows).
const TITLES: &[&str] = &[
    "mr.", "mrs.", "ms.", "dr.", "prof.", "st.", "mt.", "vs.", "e.g.", "i.e.", "no.", "nos.",
    "fig.", "approx.", "dept.",
];

/// Whether a display token ends a sentence, given the next token.
pub fn ends_sentence(token: &str, next: Option<&str>) -> bool {
    let Some(next) = next else {
        return true;
    };
    let t = token.trim_end_matches(['"', '\'', '”', '’', ')', ']', '}', '»']);
    if t.ends_with(['!', '?', '…']) {
        return !t.ends_with('…') || starts_upper(Some(next));
    }
    if !t.ends_with('.') {
        return false;
    }
    if t.ends_with("..") {
        return starts_upper(Some(next));
    }
    let lower = core(t).to_lowercase();
    if TITLES.contains(&lower.as_str()) {
        return false;
    }
    let letters: Vec<char> = lower.chars().filter(|c| c.is_alphanumeric()).collect();
    let initial = letters.len() == 1 && letters[0].is_alphabetic();
    if initial || is_abbreviation(&lower) || lower.contains('.') {
        // "etc.", "Inc.", "a.m.", "J." end a sentence only before a capital.
        return !initial && starts_upper(Some(next));
    }
    true
}

/// Sentence boundaries as half-open word index ranges covering all words in order.
pub fn sentences(words: &[Word]) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 0..words.len() {
        let next = words.get(i + 1).map(|w| w.text.as_str());
        if ends_sentence(&words[i].text, next) {
            out.push(start..i + 1);
            start = i + 1;
        }
    }
    out
}

/// The sentence containing word `index` (empty range at the end when out of bounds).
pub fn sentence_of(words: &[Word], index: usize) -> Range<usize> {
    sentences(words)
        .into_iter()
        .find(|r| r.contains(&index))
        .unwrap_or(words.len()..words.len())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn spoken_text(text: &str) -> String {
        let toks = tokens(text);
        let mut out = Vec::new();
        for (i, t) in toks.iter().enumerate() {
            out.extend(spoken_words(t, toks.get(i + 1).map(String::as_str)));
        }
        out.join(" ")
    }

    #[test]
    fn tokens_keep_punctuation_for_display() {
        assert_eq!(
            tokens("Hello, world! It's — well — “fine”... yes—no"),
            vec![
                "Hello,",
                "world!",
                "It's —",
                "well —",
                "“fine”...",
                "yes—",
                "no"
            ]
        );
        assert_eq!(tokens("  "), Vec::<String>::new());
        assert_eq!(tokens("— hi"), vec!["— hi"]);
        assert_eq!(tokens("..."), vec!["..."]);
        let words = words_from_text("Hi there.");
        assert_eq!(words, vec![Word::untimed("Hi"), Word::untimed("there.")]);
    }

    #[test]
    fn match_keys_ignore_case_and_punctuation() {
        assert_eq!(match_key("Hello,"), match_key("hello"));
        assert_eq!(match_key("“Don’t!”"), "don't");
        assert_eq!(match_key("$5."), "$5");
        assert_eq!(match_key("50%"), "50%");
        assert_eq!(match_key("well-known"), "well-known");
        assert_ne!(match_key("hello"), match_key("help"));
        assert_eq!(match_key("—"), "");
    }

    #[test]
    fn real_sentences_normalize_numbers_and_abbreviations() {
        assert_eq!(
            spoken_text("Dr. Smith paid $5 on the 3rd of May, 2019."),
            "doctor smith paid five dollars on the third of may twenty nineteen"
        );
        assert_eq!(
            spoken_text("Mr. and Mrs. Lee moved 1,250 boxes to 42 Elm St. in the 1990s."),
            "mister and missus lee moved one thousand two hundred fifty boxes to forty two \
             elm street in the nineteen nineties"
        );
        assert_eq!(
            spoken_text("Prices rose 3.5% vs. last year, e.g. rent & food."),
            "prices rose three point five percent versus last year for example rent and food"
        );
        assert_eq!(
            spoken_text("Call No. 5 at 10:30, not no."),
            "call number five at ten thirty not no"
        );
        assert_eq!(
            spoken_text("We met at St. Paul's."),
            "we met at saint paul's"
        );
        assert_eq!(
            spoken_text("COVID-19 and MP3"),
            "covid nineteen and mp three"
        );
        assert_eq!(spoken_text("I’m ’bout done"), "i'm 'bout done");
        assert_eq!(spoken_text("at 9 a.m. sharp"), "at nine a.m. sharp");
    }

    #[test]
    fn sentence_boundaries() {
        let words = words_from_text(
            "Dr. Smith arrived. He said \"hi!\" Then he left at 5 p.m. Nobody cared... \
             Really? J. R. R. Tolkien wrote it, etc. and more",
        );
        let texts: Vec<String> = sentences(&words)
            .into_iter()
            .map(|r| {
                words[r]
                    .iter()
                    .map(|w| w.text.as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect();
        assert_eq!(
            texts,
            vec![
                "Dr. Smith arrived.",
                "He said \"hi!\"",
                "Then he left at 5 p.m.",
                "Nobody cared...",
                "Really?",
                "J. R. R. Tolkien wrote it, etc. and more",
            ]
        );
        assert_eq!(sentence_of(&words, 1), 0..3);
        assert_eq!(sentence_of(&words, 999), words.len()..words.len());
        assert!(sentences(&[]).is_empty());
    }
}
