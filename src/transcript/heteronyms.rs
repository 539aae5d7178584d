//! Heteronyms said as verbs: "we live here" is L IH1 V, "a live show" L AY1 V, and CMUdict
//! lists the adjective first. Where the word before is a subject pronoun, "to" or a modal
//! ("we live", "to live", "can use", "will present"), the word is a verb and [`verb_form`]
//! picks its verb pronunciation among the dictionary's variants; elsewhere the dictionary's
//! primary stays (nouns and adjectives are its usual first variant).
//!
//! Pure.

/// `(word, verb pronunciation)`, ARPABET as in CMUdict; `after_pronoun`: the verb reading
/// also holds after a subject pronoun ("we read" is R IY1 D or R EH1 D, so not for "read").
const VERB_FORMS: [(&str, &[&str], bool); 10] = [
    ("live", &["L", "IH1", "V"], true),
    ("use", &["Y", "UW1", "Z"], true),
    ("close", &["K", "L", "OW1", "Z"], true),
    ("present", &["P", "R", "IY0", "Z", "EH1", "N", "T"], true),
    ("object", &["AH0", "B", "JH", "EH1", "K", "T"], true),
    ("project", &["P", "R", "AH0", "JH", "EH1", "K", "T"], true),
    ("conduct", &["K", "AA0", "N", "D", "AH1", "K", "T"], true),
    ("desert", &["D", "IH0", "Z", "ER1", "T"], true),
    ("read", &["R", "IY1", "D"], false),
    ("lead", &["L", "IY1", "D"], false),
];

/// Words after which the next one is a verb in its base form.
const MODALS: [&str; 26] = [
    "to",
    "will",
    "would",
    "can",
    "could",
    "should",
    "must",
    "may",
    "might",
    "shall",
    "do",
    "don't",
    "does",
    "doesn't",
    "did",
    "didn't",
    "won't",
    "can't",
    "cannot",
    "couldn't",
    "wouldn't",
    "shouldn't",
    "let's",
    "i'll",
    "we'll",
    "they'll",
];

/// Subject pronouns that take the base form.
const PRONOUNS: [&str; 4] = ["i", "you", "we", "they"];

/// Lower case, outer punctuation off, curly apostrophes straight.
fn bare(token: &str) -> String {
    token
        .trim_matches(|c: char| !c.is_alphanumeric() && c != '\'' && c != '’')
        .replace('’', "'")
        .to_lowercase()
}

/// The verb variant of `token` among its dictionary `variants` when the word before it
/// (`prev`) makes it a verb; `None`: keep the primary.
pub fn verb_form<'v>(
    token: &str,
    prev: Option<&str>,
    variants: &'v [Vec<String>],
) -> Option<&'v Vec<String>> {
    let prev = bare(prev?);
    let word = bare(token);
    let (_, verb, after_pronoun) = VERB_FORMS.iter().find(|(w, _, _)| *w == word)?;
    let verb_context =
        MODALS.contains(&prev.as_str()) || (*after_pronoun && PRONOUNS.contains(&prev.as_str()));
    if !verb_context {
        return None;
    }
    super::g2p::variant_spelled(variants, verb)
}

/// Every `(word, verb pronunciation)` of the table, for checks against the dictionary.
pub fn table() -> impl Iterator<Item = (&'static str, &'static [&'static str])> {
    VERB_FORMS.iter().map(|(w, p, _)| (*w, *p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|p| p.to_string()).collect()
    }

    #[test]
    fn heteronyms_after_a_pronoun_or_modal_are_verbs() {
        let live = [v(&["L", "AY1", "V"]), v(&["L", "IH1", "V"])];
        assert_eq!(verb_form("live", Some("we"), &live), Some(&live[1]));
        assert_eq!(verb_form("live,", Some("To"), &live), Some(&live[1]));
        assert_eq!(verb_form("Live", Some("can’t"), &live), Some(&live[1]));
        let read = [v(&["R", "EH1", "D"]), v(&["R", "IY1", "D"])];
        assert_eq!(verb_form("read", Some("will"), &read), Some(&read[1]));
    }

    #[test]
    fn other_contexts_keep_the_primary() {
        let live = [v(&["L", "AY1", "V"]), v(&["L", "IH1", "V"])];
        assert_eq!(verb_form("live", Some("a"), &live), None, "adjective");
        assert_eq!(verb_form("live", None, &live), None, "first word");
        let read = [v(&["R", "EH1", "D"]), v(&["R", "IY1", "D"])];
        assert_eq!(verb_form("read", Some("I"), &read), None, "present or past");
        let dog = [v(&["D", "AO1", "G"])];
        assert_eq!(verb_form("dog", Some("to"), &dog), None);
    }
}
