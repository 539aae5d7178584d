//! Typing latency (issue 21, acceptance 3), a benchmark: `make bench` runs it in release.
//! On clip-a's project, 20 letters of a new word are typed at 8 characters per second into
//! the transcript (egui_kittest events, the editor's own input path); for each keystroke,
//! the time from the key event to the first UI frame whose viewer texture shows an edited
//! output frame of that keystroke's revision (or a later one). Also prints the preview
//! worker's per-frame cost (request → image). The viewer's texture is set on the UI
//! thread; painting it is not timed (the harness does not paint every frame).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::time::{Duration, Instant};

use common::ui::{app, opened, press};
use egui::{Key, Modifiers};
use egui_kittest::kittest::Queryable;

/// 20 letters, typed as one new word.
const WORD: &str = "supercalifragilistic";
const INTERVAL: Duration = Duration::from_millis(125);

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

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
    let ready = Instant::now();
    while ready.elapsed() < Duration::from_secs(300)
        && !(app(&h).preview_donors_ready() && app(&h).search_cells().is_some())
    {
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut typed: Vec<(u64, Instant)> = Vec::new();
    let mut latency_ms: Vec<Option<f64>> = Vec::new();
    let mut plan_ms: Vec<Option<f64>> = Vec::new();
    let mut worker_ms = Vec::new();
    let mut last_seen = (u64::MAX, u32::MAX);
    let start = Instant::now();
    let mut next = 0;
    let chars: Vec<char> = WORD.chars().collect();
    while start.elapsed() < Duration::from_secs(120) {
        if next < chars.len() && start.elapsed() >= INTERVAL * next as u32 {
            h.event(egui::Event::Text(chars[next].to_string()));
            let t = Instant::now();
            h.run_steps(1);
            typed.push((app(&h).doc.as_ref().unwrap().revision(), t));
            if std::env::var_os("RETAKE_TRACE_PREVIEW").is_some() {
                eprintln!("key {next} → revision {}", typed[next].0);
            }
            latency_ms.push(None);
            plan_ms.push(None);
            next += 1;
        } else {
            h.run_steps(1);
        }
        let planned = app(&h)
            .edit_plan()
            .and(app(&h).doc.as_ref().map(|d| d.revision()));
        if let Some(rev) = planned {
            let now = Instant::now();
            for (k, (r, t)) in typed.iter().enumerate() {
                if plan_ms[k].is_none() && rev >= *r {
                    plan_ms[k] = Some(now.duration_since(*t).as_secs_f64() * 1000.0);
                }
            }
        }
        if let Some((rev, frame, Some(_), ms)) = app(&h).preview_shown() {
            if (rev, frame) != last_seen {
                last_seen = (rev, frame);
                worker_ms.push(ms);
            }
            let now = Instant::now();
            for (k, (r, t)) in typed.iter().enumerate() {
                if latency_ms[k].is_none() && rev >= *r {
                    latency_ms[k] = Some(now.duration_since(*t).as_secs_f64() * 1000.0);
                }
            }
        }
        if next == chars.len() && latency_ms.iter().all(Option::is_some) {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut got: Vec<f64> = latency_ms.iter().flatten().copied().collect();
    assert_eq!(got.len(), chars.len(), "every keystroke reached the viewer");
    got.sort_by(f64::total_cmp);
    worker_ms.sort_by(f64::total_cmp);
    let (plans, done) = app(&h).plan_counts();
    let mut planned: Vec<f64> = plan_ms.iter().flatten().copied().collect();
    planned.sort_by(f64::total_cmp);
    if !planned.is_empty() {
        println!(
            "key → plan of its revision: p50_ms={:.0} p95_ms={:.0} max_ms={:.0}",
            percentile(&planned, 0.5),
            percentile(&planned, 0.95),
            percentile(&planned, 1.0)
        );
    }
    println!(
        "typing latency p50_ms={:.0} p95_ms={:.0} max_ms={:.0} keystrokes={}",
        percentile(&got, 0.5),
        percentile(&got, 0.95),
        percentile(&got, 1.0),
        got.len()
    );
    println!(
        "preview per-frame cost (worker, request → image, read back to the CPU and uploaded): p50_ms={:.1} p95_ms={:.1} frames={}; plans started {plans}, finished {done}; {} build",
        percentile(&worker_ms, 0.5),
        percentile(&worker_ms, 0.95),
        worker_ms.len(),
        if cfg!(debug_assertions) { "debug" } else { "release" }
    );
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
