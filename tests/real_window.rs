//! Issue 21, acceptance 4: the real editor window under Xvfb, driven as a user would with
//! xdotool — focus the window, click into the transcript, select a word with the keyboard
//! and type over it. The typed word reaches the document (its crash-recovery autosave has
//! it), and the viewer moves to the edited output (its pixels change). With
//! `RETAKE_UI_SHOT=docs/editor-clip-a.png` the screenshot after typing is written there —
//! the README's picture.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::time::Duration;

use common::x11::{grab_rgb, open_editor, screenshot, start_display, usable, xdotool};
use retake::engine::project::Project;

/// Mean absolute difference of two 1400-wide RGB grabs inside `rect` (x0, y0, x1, y1).
fn difference(a: &[u8], b: &[u8], rect: (usize, usize, usize, usize)) -> f64 {
    let (mut sum, mut n) = (0u64, 0u64);
    for y in rect.1..rect.3 {
        let row = y * 1400 * 3;
        for i in row + rect.0 * 3..row + rect.2 * 3 {
            sum += u64::from(a[i].abs_diff(b[i]));
            n += 1;
        }
    }
    sum as f64 / n.max(1) as f64
}

#[test]
fn typing_over_a_word_in_the_real_window() {
    if !usable() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = common::annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let (display, _xvfb) = start_display(1);
    let (_editor, window) = open_editor(&project, &display, dir.path());
    std::thread::sleep(Duration::from_secs(6));
    xdotool(&display, &["windowfocus", "--sync", &window]);
    let before = grab_rgb(&display);

    // Click into the transcript text (the right-hand panel), go to its start, select the
    // third word ("long") with the keyboard and type over it.
    xdotool(
        &display,
        &[
            "mousemove",
            "--window",
            &window,
            "1000",
            "120",
            "click",
            "1",
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    for key in [
        "ctrl+Home",
        "ctrl+Right",
        "ctrl+Right",
        "ctrl+Right",
        "ctrl+shift+Left",
    ] {
        xdotool(&display, &["key", "--window", &window, key]);
        std::thread::sleep(Duration::from_millis(150));
    }
    xdotool(
        &display,
        &["type", "--delay", "125", "--window", &window, "short"],
    );
    // The plan and preview of the edit, and an autosave (every 3 s): at least 8 s, and
    // until the viewer changed (a loaded machine plans more slowly), at most 40 s.
    std::thread::sleep(Duration::from_secs(8));
    let mut waited = 8;
    let mut after = grab_rgb(&display);
    while difference(&before, &after, (20, 40, 860, 600)) <= 1.0 && waited < 40 {
        std::thread::sleep(Duration::from_secs(2));
        waited += 2;
        after = grab_rgb(&display);
    }
    let shot = match std::env::var_os("RETAKE_UI_SHOT") {
        Some(p) => std::path::PathBuf::from(p),
        None => dir.path().join("after.png"),
    };
    screenshot(&display, &shot);

    let saved = Project::open(&project)
        .unwrap()
        .load_autosave()
        .unwrap()
        .expect("the edit was autosaved");
    let words: Vec<&str> = saved.words.iter().map(|w| w.text.as_str()).collect();
    assert_eq!(words[..4], ["for", "a", "short", "time."], "{words:?}");
    assert!(
        !saved.words[2].is_timed(),
        "the typed word is new (synthesized)"
    );
    // The viewer (left of the transcript, above the tracks) shows another frame: the
    // playhead followed the typed word into the edited output.
    let changed = difference(&before, &after, (20, 40, 860, 600));
    eprintln!("viewer mean pixel change after typing: {changed:.1} / 255 (after {waited} s)");
    assert!(changed > 1.0, "the viewer did not change ({changed:.2})");
}
