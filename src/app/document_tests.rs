//! Tests of `document`.
use super::*;
use crate::engine::project::{TranscriptDoc, TranscriptOrigin, FORMAT_VERSION};
use proptest::prelude::*;

fn doc(text: &str) -> (tempfile::TempDir, Document) {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("src.bin");
    std::fs::write(&source, b"not really a video, only hashed").unwrap();
    let media = crate::engine::media::MediaInfo {
        frames: 10,
        fps: 25.0,
        fps_rational: crate::timeline::Rational::new(25, 1).unwrap(),
        width: 2,
        height: 2,
        duration_s: 0.4,
        video_duration_s: 0.4,
        video_codec: "test".into(),
        pixel_format: "yuv420p".into(),
        container: "test".into(),
        audio: None,
        rotation_deg: 0,
        irregular_intervals: 0,
    };
    let transcript = TranscriptDoc {
        format_version: FORMAT_VERSION,
        origin: TranscriptOrigin::None,
        text: text.into(),
        words: words_from_text(text),
        alignment: None,
        language: None,
        word_facts: Vec::new(),
    };
    let project = Project::create(
        &dir.path().join("p.retake"),
        &source,
        media,
        transcript,
        "en",
        false,
    )
    .unwrap();
    (dir, Document::open(project).unwrap())
}

fn texts(d: &Document) -> Vec<&str> {
    d.words().iter().map(|w| w.text.as_str()).collect()
}

#[test]
fn delete_undo_redo() {
    let (_dir, mut d) = doc("hello wonderful big world");
    d.delete(1..3).unwrap();
    assert_eq!(texts(&d), ["hello", "world"]);
    assert!(d.is_dirty());
    d.undo().unwrap();
    assert_eq!(texts(&d), ["hello", "wonderful", "big", "world"]);
    d.redo().unwrap();
    assert_eq!(texts(&d), ["hello", "world"]);
}

#[test]
fn typing_burst_is_one_step() {
    let (_dir, mut d) = doc("hello world");
    d.insert_text(1, "big").unwrap();
    d.insert_text(2, "blue").unwrap();
    assert_eq!(texts(&d), ["hello", "big", "blue", "world"]);
    d.undo().unwrap();
    assert_eq!(texts(&d), ["hello", "world"]);
    assert!(!d.can_undo());
}

#[test]
fn move_and_save_and_recover() {
    let (_dir, mut d) = doc("one two three four");
    d.move_words(2..4, 0).unwrap();
    assert_eq!(texts(&d), ["three", "four", "one", "two"]);
    d.autosave().unwrap();
    let recovered = Document::open(Project::open(d.project.dir()).unwrap()).unwrap();
    assert!(recovered.recovered);
    assert_eq!(texts(&recovered), ["three", "four", "one", "two"]);
    d.save().unwrap();
    assert!(!d.is_dirty());
    let reopened = Document::open(Project::open(d.project.dir()).unwrap()).unwrap();
    assert!(!reopened.recovered);
    assert_eq!(texts(&reopened), ["three", "four", "one", "two"]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn undo_all_restores_original(ops in proptest::collection::vec((0u8..3, 0usize..8, 0usize..8), 1..12)) {
        let (_dir, mut d) = doc("a b c d e f g h");
        let original: Vec<String> = texts(&d).iter().map(|s| s.to_string()).collect();
        for (kind, x, y) in ops {
            let n = d.words().len();
            let (lo, hi) = (x.min(y).min(n), x.max(y).min(n));
            match kind {
                0 => d.delete(lo..hi).unwrap(),
                1 => { d.insert_text(lo, "zz").unwrap(); }
                _ => d.move_words(lo..hi, (hi + 1).min(n)).unwrap(),
            }
        }
        while d.undo().unwrap().is_some() {}
        let now: Vec<String> = texts(&d).iter().map(|s| s.to_string()).collect();
        prop_assert_eq!(now, original);
    }
}
