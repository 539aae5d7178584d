//! The transcript is a text surface (issue 21, acceptance 1 and 2): on clip-a's real
//! project, egui_kittest drives the editor with the events the platform sends — typed
//! characters, keys, Cut and Paste — never by calling the document. Each edit is checked in
//! the document's words, as one undo/redo step, and in the plan's regions; typing a new
//! word plans (and so searches) at every keystroke, with the searcher's cache reused.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::ui::{app, cut, opened, paste, press, texts, type_text, wait_for_plan};
use egui::{Key, Modifiers};
use egui_kittest::kittest::Queryable;
use retake::timeline::plan::RegionKind;
use retake::transcript::word_edit::Origin;

const CTRL: Modifiers = Modifiers::COMMAND;
/// Generous: a debug build plans a synthesized word in a few seconds.
const PLAN_WAIT_S: f64 = 120.0;

/// Click word `label` (its n-th occurrence) and put the caret at its start.
fn caret_before(h: &mut common::ui::Editor, label: &str, nth: usize) {
    h.get_all_by_label(label).nth(nth).unwrap().click();
    h.run_steps(1);
    press(h, CTRL, Key::ArrowLeft);
}

/// The kinds of the plan's regions, once the plan of the current revision is in.
fn regions(h: &mut common::ui::Editor) -> Vec<(RegionKind, [usize; 2])> {
    assert!(wait_for_plan(h, PLAN_WAIT_S), "no plan of the edit");
    app(h)
        .edit_plan()
        .map(|p| p.regions.iter().map(|r| (r.kind, r.words)).collect())
        .unwrap_or_default()
}

fn spoken(h: &common::ui::Editor, i: usize) -> bool {
    matches!(app(h).doc.as_ref().unwrap().origins()[i], Origin::Spoken(_))
}

/// Undo and redo each take back / bring back the whole edit, then undo leaves `original`.
fn undo_redo_is_one_step(h: &mut common::ui::Editor, original: &[String], edited: &[String]) {
    press(h, CTRL, Key::Z);
    assert_eq!(texts(h), original, "one undo takes the edit back");
    press(h, CTRL | Modifiers::SHIFT, Key::Z);
    assert_eq!(texts(h), edited, "one redo brings it back");
    press(h, CTRL, Key::Z);
    assert_eq!(texts(h), original);
}

#[test]
fn typing_replacing_deleting_moving_and_pasting_in_the_transcript() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = common::annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let mut h = opened(&project);
    let original = texts(&h);
    let at = |h: &common::ui::Editor, w: &str| texts(h).iter().position(|t| t == w).unwrap();

    // 1. A new word before a word: caret at the start of "Shanghai", type "beautiful".
    caret_before(&mut h, "Shanghai", 0);
    let shanghai = at(&h, "Shanghai");
    let (plans_before, _) = app(&h).plan_counts();
    type_text(&mut h, "beautiful");
    let edited = texts(&h);
    assert_eq!(edited[shanghai], "beautiful");
    assert_eq!(edited[shanghai + 1], "Shanghai");
    assert_eq!(edited.len(), original.len() + 1);
    assert!(!spoken(&h, shanghai) && spoken(&h, shanghai + 1));
    let r = regions(&mut h);
    assert!(
        r.iter()
            .any(|(k, w)| *k == RegionKind::Synthesized && (w[0]..w[1]).contains(&shanghai)),
        "{r:?}"
    );
    assert!(app(&h).plan_counts().0 > plans_before, "typing re-planned");
    undo_redo_is_one_step(&mut h, &original, &edited);

    // 2. Replace a selected word by typing: select "speed" with the keyboard, type "bullet".
    caret_before(&mut h, "speed", 0);
    press(&mut h, CTRL | Modifiers::SHIFT, Key::ArrowRight);
    let speed = at(&h, "speed");
    type_text(&mut h, "bullet");
    let edited = texts(&h);
    assert_eq!(edited[speed], "bullet");
    assert_eq!(edited.len(), original.len());
    assert!(!spoken(&h, speed));
    let r = regions(&mut h);
    assert!(
        r.iter()
            .any(|(k, w)| *k == RegionKind::Synthesized && (w[0]..w[1]).contains(&speed)),
        "{r:?}"
    );
    undo_redo_is_one_step(&mut h, &original, &edited);
    assert!(spoken(&h, speed), "undo gives the spoken word back");

    // 3. Backspace at the start of "China." crosses the space: the word before ("in") goes.
    caret_before(&mut h, "China.", 0);
    let china = at(&h, "China.");
    press(&mut h, Modifiers::NONE, Key::Backspace);
    let edited = texts(&h);
    assert_eq!(edited.len(), original.len() - 1);
    assert_eq!(edited[china - 1], "China.");
    assert_eq!(edited[china - 2], "cities");
    let r = regions(&mut h);
    assert!(r.iter().any(|(k, _)| *k == RegionKind::Retimed), "{r:?}");
    assert!(
        r.iter().all(|(k, _)| *k != RegionKind::Synthesized),
        "{r:?}"
    );
    undo_redo_is_one_step(&mut h, &original, &edited);

    // 4. Move a phrase: select "both of us.", Ctrl+X, caret before "Shanghai", Ctrl+V.
    caret_before(&mut h, "both", 0);
    let both = at(&h, "both");
    for _ in 0..3 {
        press(&mut h, CTRL | Modifiers::SHIFT, Key::ArrowRight);
    }
    assert_eq!(app(&h).selection(), both..both + 3);
    cut(&mut h);
    let after_cut = texts(&h);
    assert_eq!(after_cut.len(), original.len() - 3);
    caret_before(&mut h, "Shanghai", 0);
    paste(&mut h, "both of us.");
    let moved = texts(&h);
    let shanghai = moved.iter().position(|t| t == "Shanghai").unwrap();
    assert_eq!(moved[shanghai - 3..shanghai], ["both", "of", "us."]);
    assert!(
        (shanghai - 3..shanghai).all(|i| spoken(&h, i)),
        "pasted cut words are the spoken ones: a move, not new words"
    );
    let r = regions(&mut h);
    assert!(
        r.iter().all(|(k, _)| *k != RegionKind::Synthesized),
        "{r:?}"
    );
    assert!(
        r.iter()
            .any(|(k, w)| *k == RegionKind::Retimed && w[0] <= shanghai - 3 && shanghai <= w[1]),
        "the moved words are in a retimed region: {r:?}"
    );
    press(&mut h, CTRL, Key::Z);
    assert_eq!(texts(&h), after_cut, "undo takes back the paste alone");
    press(&mut h, CTRL | Modifiers::SHIFT, Key::Z);
    assert_eq!(texts(&h), moved);
    press(&mut h, CTRL, Key::Z);
    press(&mut h, CTRL, Key::Z);
    assert_eq!(texts(&h), original, "and then the cut");

    // 5. Paste of a sentence (plain text on the clipboard): new words at the caret.
    caret_before(&mut h, "It's", 0);
    let its = at(&h, "It's");
    paste(&mut h, "What a trip.");
    let edited = texts(&h);
    assert_eq!(edited[its..its + 4], ["What", "a", "trip.", "It's"]);
    assert!((its..its + 3).all(|i| !spoken(&h, i)));
    let r = regions(&mut h);
    assert!(
        r.iter()
            .any(|(k, w)| *k == RegionKind::Synthesized && w[0] <= its && its + 3 <= w[1]),
        "{r:?}"
    );
    undo_redo_is_one_step(&mut h, &original, &edited);

    // Punctuation keeps the spoken word: "Gaotia." → "Gaotia!" is no edit of the video;
    // a changed letter makes it a new word.
    caret_before(&mut h, "Gaotia.", 0);
    let gaotia = at(&h, "Gaotia.");
    press(&mut h, CTRL, Key::ArrowRight);
    press(&mut h, Modifiers::NONE, Key::Backspace);
    type_text(&mut h, "!");
    assert_eq!(texts(&h)[gaotia], "Gaotia!");
    assert!(spoken(&h, gaotia));
    let doc = app(&h).doc.as_ref().unwrap();
    assert!(doc.is_dirty() && !doc.is_edited(), "respelled, not edited");
    press(&mut h, Modifiers::NONE, Key::Backspace);
    press(&mut h, Modifiers::NONE, Key::Backspace);
    assert_eq!(texts(&h)[gaotia], "Gaoti");
    assert!(!spoken(&h, gaotia), "a letter less: a new word");
}
