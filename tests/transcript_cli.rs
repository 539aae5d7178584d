//! Issue #3 through the binary: `retake phonemes`, `retake diff`, `retake fillers` give the
//! documented JSON shapes and the acceptance examples.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let o = common::run(common::retake().args(args));
    assert!(o.status.success(), "{args:?}: {}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn phonemes_in_german_cover_every_word() {
    let v = json(&[
        "phonemes",
        "--lang",
        "de",
        "--json",
        "Wir bearbeiten das Video",
    ]);
    let words = v["words"].as_array().unwrap();
    assert_eq!(words.len(), 4);
    for w in words {
        let phones = w["phones"].as_array().unwrap();
        let visemes = w["visemes"].as_array().unwrap();
        assert!(!phones.is_empty(), "{w}");
        assert_eq!(phones.len(), visemes.len(), "{w}");
        assert_eq!(w["source"], "g2p");
    }
}

#[test]
fn english_phonemes_come_from_cmudict_with_stress() {
    let v = json(&["phonemes", "--json", "hello 2019"]);
    let hello = &v["words"][0];
    assert_eq!(hello["source"], "cmudict");
    let phones: Vec<&str> = hello["phones"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(phones, ["HH", "AH0", "L", "OW1"]);
    // "2019" is said "twenty nineteen".
    assert!(v["words"][1]["phones"].as_array().unwrap().len() > 8);
}

fn diff_ops(original: &str, edited: &str) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
    std::fs::write(&a, original).unwrap();
    std::fs::write(&b, edited).unwrap();
    let v = json(&["diff", a.to_str().unwrap(), b.to_str().unwrap(), "--json"]);
    v["ops"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|op| op["op"] != "keep")
        .cloned()
        .collect()
}

#[test]
fn diff_gives_the_papers_examples() {
    let ops = diff_ops("hello wonderful world", "hello world");
    assert_eq!(ops.len(), 1, "{ops:?}");
    assert_eq!(ops[0]["op"], "delete");
    let ops = diff_ops("hello wonderful world", "hello big wonderful world");
    assert_eq!(ops.len(), 1, "{ops:?}");
    assert_eq!(ops[0]["op"], "insert");
    let ops = diff_ops(
        "we went to the beach and then we had lunch",
        "and then we had lunch we went to the beach",
    );
    assert_eq!(ops.len(), 1, "{ops:?}");
    assert_eq!(ops[0]["op"], "move");
}

#[test]
fn fillers_finds_ten_planted_and_no_content_word() {
    let text = "So, um, I think the the main idea is simple. You know, we record \
        once and, uh, edit the text. It was, like, really fast. I mean, the video just \
        follows. Hmm, we tried it on a a long interview and er it worked. B- because \
        it's text we can cut anything. Do you know what I mean? I like this tool, I \
        mean it. She said that that was fine, and I had had enough. It looks like rain.";
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("t.txt");
    std::fs::write(&f, text).unwrap();
    let v = json(&["fillers", f.to_str().unwrap(), "--json"]);
    let found: Vec<&str> = v["fillers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["text"].as_str().unwrap())
        .collect();
    assert_eq!(
        found,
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
    for entry in v["fillers"].as_array().unwrap() {
        assert!(
            entry["start_word"].is_u64()
                && entry["end_word"].is_u64()
                && entry["reason"].is_string()
        );
    }
}
