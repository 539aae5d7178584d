//! Weak forms of English function words: in connected speech "was", "to", "can", "for"…
//! are said with a reduced vowel ("wuz", "tuh", "kuhn"), unless they end a phrase or carry
//! contrast. CMUdict lists the citation (strong) form first — W AA1 Z — and the weak one as
//! a variant — W AH0 Z —, so a synthesized "was" would open the mouth for an AA the speaker
//! would not say. [`weak_form`] picks the weak variant where the rule applies.
//!
//! The table holds each word's weak pronunciation as CMUdict spells it (only words whose weak
//! form CMUdict has; the list follows the standard English weak-form inventory — articles,
//! auxiliaries, prepositions, conjunctions, pronouns). Left out: "that", whose demonstrative
//! ("that one") is strong and relative ("the train that connects") weak, which the next word
//! does not tell apart. Before a vowel "the" is DH IY0 and "to" T IH0. The planner's
//! speaker lexicon comes first: a typed word the recording shows the speaker saying is said
//! their way (unless `speaker_pronunciations` is off, or the speaker said it two ways equally
//! often), and this rule speaks the others.
//!
//! Pure.

/// `(word, weak form)`, ARPABET as in CMUdict.
pub const WEAK_FORMS: [(&str, &[&str]); 23] = [
    ("an", &["AH0", "N"]),
    ("and", &["AH0", "N", "D"]),
    ("are", &["ER0"]),
    ("be", &["B", "IY0"]),
    ("been", &["B", "IH0", "N"]),
    ("can", &["K", "AH0", "N"]),
    ("does", &["D", "IH0", "Z"]),
    ("for", &["F", "ER0"]),
    ("has", &["HH", "AH0", "Z"]),
    ("her", &["HH", "ER0"]),
    ("his", &["HH", "IH0", "Z"]),
    ("into", &["IH0", "N", "T", "AH0"]),
    ("is", &["IH0", "Z"]),
    ("it", &["IH0", "T"]),
    ("its", &["IH0", "T", "S"]),
    ("or", &["ER0"]),
    ("than", &["DH", "AH0", "N"]),
    ("the", &["DH", "AH0"]),
    ("them", &["DH", "AH0", "M"]),
    ("to", &["T", "AH0"]),
    ("was", &["W", "AH0", "Z"]),
    ("with", &["W", "IH0", "DH"]),
    ("a", &["AH0"]),
];

/// The weak variant of `token` among its dictionary `variants`, when `token` is one of the
/// function words above and does not end a phrase: `next` is the following token (`None`
/// at the end of the text) and `token` has no closing punctuation. `None`: keep the primary.
pub fn weak_form<'v>(
    token: &str,
    next: Option<&str>,
    variants: &'v [Vec<String>],
) -> Option<&'v Vec<String>> {
    let word = token.trim_start_matches(|c: char| !c.is_alphanumeric());
    let bare = word.trim_end_matches(|c: char| !c.is_alphanumeric());
    // A phrase ends at closing punctuation, at the end of the text, or before a token that
    // is punctuation only ("was —").
    let next = next.filter(|n| n.chars().any(char::is_alphanumeric))?;
    if bare.len() != word.len() || bare.is_empty() {
        return None;
    }
    let lower = bare.to_lowercase();
    let before_vowel = next
        .trim_start_matches(|c: char| !c.is_alphanumeric())
        .starts_with(|c: char| "aeiouAEIOU".contains(c));
    let weak: &[&str] = match (lower.as_str(), before_vowel) {
        ("the", true) => &["DH", "IY0"],
        ("to", true) => &["T", "IH0"],
        _ => WEAK_FORMS.iter().find(|(w, _)| *w == lower)?.1,
    };
    super::g2p::variant_spelled(variants, weak)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|p| p.to_string()).collect()
    }

    #[test]
    fn function_words_inside_a_phrase_take_the_weak_variant() {
        let was = [v(&["W", "AA1", "Z"]), v(&["W", "AH0", "Z"])];
        assert_eq!(weak_form("was", Some("the"), &was), Some(&was[1]));
        assert_eq!(weak_form("Was", Some("it"), &was), Some(&was[1]));
        let to = [v(&["T", "UW1"]), v(&["T", "IH0"]), v(&["T", "AH0"])];
        assert_eq!(weak_form("to", Some("travel"), &to), Some(&to[2]));
        assert_eq!(
            weak_form("to", Some("eat"), &to),
            Some(&to[1]),
            "before a vowel"
        );
        let the = [v(&["DH", "AH0"]), v(&["DH", "AH1"]), v(&["DH", "IY0"])];
        assert_eq!(weak_form("the", Some("end"), &the), Some(&the[2]));
        assert_eq!(weak_form("the", Some("train"), &the), Some(&the[0]));
    }

    #[test]
    fn phrase_ends_content_words_and_missing_variants_keep_the_primary() {
        let was = [v(&["W", "AA1", "Z"]), v(&["W", "AH0", "Z"])];
        assert_eq!(weak_form("was.", Some("Then"), &was), None, "sentence end");
        assert_eq!(weak_form("was,", Some("then"), &was), None, "comma");
        assert_eq!(weak_form("was", None, &was), None, "end of the text");
        assert_eq!(weak_form("was", Some("—"), &was), None, "before a dash");
        let that = [v(&["DH", "AE1", "T"]), v(&["DH", "AH0", "T"])];
        assert_eq!(
            weak_form("that", Some("one"), &that),
            None,
            "demonstrative or not"
        );
        let at = [v(&["AE1", "T"])];
        assert_eq!(weak_form("at", Some("home"), &at), None, "not in the table");
        let dog = [v(&["D", "AO1", "G"])];
        assert_eq!(weak_form("dog", Some("runs"), &dog), None);
        let odd = [v(&["W", "AA1", "Z"])];
        assert_eq!(weak_form("was", Some("it"), &odd), None, "no weak variant");
    }
}
