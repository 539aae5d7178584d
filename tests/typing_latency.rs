//! Typing latency (issue 21, acceptance 3), a benchmark: `make bench` runs it in release.
//! On clip-a's project, 20 letters of a new word are typed at 8 characters per second into
//! the transcript (egui_kittest events, the editor's own input path); for each keystroke,
//! the time from the key event to the first UI frame whose viewer texture shows an edited
//! output frame of that keystroke's revision (or a later one). Also prints the preview
//! worker's per-frame cost (request → image). The viewer's texture is set on the UI
//! thread; painting it is not timed (the harness does not paint every frame).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::time::Duration;

use common::ui::{app, opened, percentile, press, type_and_time, wait_until_ready, Typed};
use egui::{Key, Modifiers};
use egui_kittest::kittest::Queryable;

/// 20 letters, typed as one new word.
const WORD: &str = "supercalifragilistic";
const INTERVAL: Duration = Duration::from_millis(125);

#[test]
#[ignore = "benchmark: make bench (release)"]
fn bench_typing_latency() {
    let dir = tempfile::tempdir().unwrap();
    let Some(out) = common::annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let mut h = opened(&out);
    h.get_by_label("Shanghai").click();
    h.run_steps(1);
    press(&mut h, Modifiers::COMMAND, Key::ArrowLeft);
    // The user looks at the frame before typing: planner, decoded frames and donor palette
    // are ready, as in the editor after opening a project.
    wait_until_ready(&mut h, 300);
    let typed = type_and_time(&mut h, WORD, INTERVAL);
    assert_eq!(
        typed.key_ms.len(),
        typed.typed,
        "every keystroke reached the viewer"
    );
    print_typed(&typed);
    let text: Vec<String> = app(&h)
        .doc
        .as_ref()
        .unwrap()
        .words()
        .iter()
        .map(|w| w.text.clone())
        .collect();
    assert!(text.contains(&WORD.to_string()), "the word was typed");
}

/// The benchmark's lines.
fn print_typed(t: &Typed) {
    if !t.plan_ms.is_empty() {
        println!(
            "key → plan of its revision: p50_ms={:.0} p95_ms={:.0} max_ms={:.0}",
            percentile(&t.plan_ms, 0.5),
            percentile(&t.plan_ms, 0.95),
            percentile(&t.plan_ms, 1.0)
        );
    }
    println!(
        "typing latency p50_ms={:.0} p95_ms={:.0} max_ms={:.0} keystrokes={}",
        percentile(&t.key_ms, 0.5),
        percentile(&t.key_ms, 0.95),
        percentile(&t.key_ms, 1.0),
        t.key_ms.len()
    );
    println!(
        "preview per-frame cost (worker, request → image, read back to the CPU and uploaded): p50_ms={:.1} p95_ms={:.1} frames={}; plans started {}, finished {}; {} build",
        percentile(&t.worker_ms, 0.5),
        percentile(&t.worker_ms, 0.95),
        t.worker_ms.len(),
        t.plans.0,
        t.plans.1,
        if cfg!(debug_assertions) { "debug" } else { "release" }
    );
}
