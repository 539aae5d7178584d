//! Issue 9, acceptance 5: the real editor process, driven by the keyboard under Xvfb, is
//! killed with SIGKILL a few seconds after an edit; reopening the project recovers the edit
//! from the autosave (at most the last ~3 s are lost). Needs `Xvfb` and `xdotool` (installed
//! by `make setup`); without them the test is skipped loudly, unless RETAKE_MEDIA is set
//! (CI), where it fails.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::Command;
use std::time::Duration;

use common::x11::{open_editor, start_display, usable, xdotool};
use retake::engine::project::Project;

#[test]
fn kill_9_during_editing_keeps_the_edit() {
    if common::clip("clip-d.mp4").is_none() || !usable() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = common::annotated("clip-d.mp4", dir.path()) else {
        return;
    };
    let before = Project::open(&project).unwrap().transcript.words.len();

    let (display, _xvfb) = start_display(0);
    // Wait for the window, focus it, then select the first word and delete it.
    let (mut editor, window) = open_editor(&project, &display, dir.path());
    std::thread::sleep(Duration::from_secs(3));
    xdotool(&display, &["windowfocus", "--sync", &window]);
    for key in ["shift+Right", "Delete"] {
        xdotool(&display, &["key", "--window", &window, key]);
        std::thread::sleep(Duration::from_millis(400));
    }
    // The autosave runs every 3 s; give it one period and a margin, then SIGKILL.
    std::thread::sleep(Duration::from_secs(5));
    let pid = editor.0.id().to_string();
    let o = Command::new("kill").args(["-9", &pid]).output().unwrap();
    assert!(o.status.success());
    let _ = editor.0.wait();

    let reopened = Project::open(&project).unwrap();
    let recovered = reopened
        .load_autosave()
        .unwrap()
        .expect("an autosave survived the kill");
    assert_eq!(
        recovered.words.len(),
        before - 1,
        "the deleted word is gone in the recovered edit"
    );
    assert_eq!(
        reopened.transcript.words.len(),
        before,
        "the saved transcript is untouched (the edit was never saved)"
    );
}
