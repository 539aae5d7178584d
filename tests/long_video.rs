//! An hour of video on one machine (issue 27, acceptance 1), a benchmark: `make bench-long`.
//!
//! clip-f (71 s) concatenated 8× (≈ 9.5 min) and 50× (≈ 60 min) with its transcript repeated
//! ([`common::long_video`], annotated once and cached in `~/.cache/retake/long-video/`), and
//! on each, the rows of one table: annotate (wall time, peak memory), opening the project,
//! planning a one-word insertion, the editor's keystroke → preview latency (a new word, then
//! a new sentence typed after it), and the one-word export (smart rendering). The edit is the same in both: "really" before the middle word of
//! the middle copy. Times are printed, not asserted (speed targets are reported); what is
//! asserted is that every step succeeds. `RETAKE_LONG_TIMES=8` runs only the 9.5-minute case.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::ui::{app_mut, opened, percentile, press, type_and_time, wait_until_ready};
use egui::{Key, Modifiers};
use egui_kittest::kittest::Queryable;
use retake::engine::blend::{FrameParams, PlanOptions, Planner, ProjectFaceParams};
use retake::engine::job::JobContext;
use retake::engine::project::Project;

/// The measured rows of one video.
struct Rows {
    name: String,
    minutes: f64,
    annotate: String,
    open_s: f64,
    planner_open_s: f64,
    plan_s: f64,
    plan_cli_s: f64,
    plan_cli_mb: f64,
    key_p95_ms: f64,
    key_p50_ms: f64,
    key_note: String,
    /// The same, for the letters of a new sentence typed after the word.
    sentence_p95_ms: f64,
    sentence_p50_ms: f64,
    sentence_note: String,
    /// Plans of a word typed letter by letter on one kept planner, as the editor makes them.
    letter_plan_ms: Vec<f64>,
    /// The same, for the letters of the sentence typed after the word.
    sentence_plan_ms: Vec<f64>,
    export_s: f64,
    export_mb: f64,
    export_note: String,
}

/// Typed after the word, as a creator writes a new sentence (8 words, 40 letters).
const SENTENCE: &str = " and then we all went home for dinner.";

/// p50, p95 and what else one typing run measured.
fn summary(typed: &common::ui::Typed) -> (f64, f64, String) {
    let pct = |v: &[f64], p: f64| {
        if v.is_empty() {
            f64::NAN
        } else {
            percentile(v, p)
        }
    };
    let reached = typed.key_ms.len();
    assert!(
        reached > 0,
        "no keystroke reached the viewer in two minutes"
    );
    (
        percentile(&typed.key_ms, 0.5),
        percentile(&typed.key_ms, 0.95),
        format!(
            "{reached} of {} keystrokes shown; keystroke → plan p50 {:.0} / p95 {:.0} ms, worker p50 {:.0} / p95 {:.0} ms",
            typed.typed,
            pct(&typed.plan_ms, 0.5),
            pct(&typed.plan_ms, 0.95),
            pct(&typed.worker_ms, 0.5),
            pct(&typed.worker_ms, 0.95)
        ),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The edited transcript: "really" before the middle word of the middle copy.
fn edited(text: &str, times: usize) -> (String, usize) {
    let mut words: Vec<&str> = text.split_whitespace().collect();
    let per_copy = words.len() / times;
    let at = (times / 2) * per_copy + per_copy / 2;
    words.insert(at, "really");
    (words.join(" "), at)
}

/// The word typed letter by letter.
const WORD: &str = "supercalifragilistic";

/// Plan times (ms, sorted) of every prefix of [`WORD`] and then of [`SENTENCE`] after it,
/// inserted before word `at` of `text`, on one kept planner as the editor makes them.
fn letter_plans(planner: &Planner<'_>, text: &str, at: usize) -> (Vec<f64>, Vec<f64>) {
    let original = retake::transcript::words_from_text(text);
    let timed = |typed: &str| {
        let mut words = original.clone();
        let new: Vec<_> = typed
            .split_whitespace()
            .map(retake::timeline::Word::untimed)
            .collect();
        words.splice(at..at, new);
        let tx = retake::transcript::diff(&planner.clip().words, &words);
        let t = Instant::now();
        planner
            .plan_transaction(&tx, &words, &JobContext::silent())
            .unwrap();
        t.elapsed().as_secs_f64() * 1000.0
    };
    let sorted = |mut ms: Vec<f64>| {
        ms.sort_by(f64::total_cmp);
        ms
    };
    let word = sorted((1..=WORD.len()).map(|n| timed(&WORD[..n])).collect());
    let sentence = sorted(
        (1..=SENTENCE.len())
            .map(|n| timed(&format!("{WORD}{}", &SENTENCE[..n])))
            .collect(),
    );
    (word, sentence)
}

/// `/usr/bin/time -v retake ARGS`: wall seconds, peak MB, stdout; fails the test on failure.
fn timed_cli(args: &[&std::ffi::OsStr]) -> (f64, f64, String) {
    let t = Instant::now();
    let out = std::process::Command::new("/usr/bin/time")
        .arg("-v")
        .arg(env!("CARGO_BIN_EXE_retake"))
        .args(args)
        .output()
        .unwrap();
    let wall = t.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "retake {args:?}: {err}");
    (
        wall,
        common::peak_mb(&err),
        String::from_utf8_lossy(&out.stdout).to_string(),
    )
}

fn measure(times: usize, dir: &Path) -> Option<Rows> {
    let long = common::long_video(times)?;
    let project = &long.project;
    let minutes = {
        let p = Project::open(project).unwrap();
        p.meta.media.frames as f64 / p.meta.media.fps_rational.as_f64() / 60.0
    };
    let annotate = format!(
        "{:.0} s ({:.2}× real time), peak {:.0} MB{}",
        long.annotate_s,
        long.annotate_s / (minutes * 60.0),
        long.annotate_peak_mb,
        if long.annotated_now {
            ""
        } else {
            " (cached: measured when it was made)"
        }
    );
    // Opening: the source hash is cached in the project, so this reads no video.
    let open_s = median(
        (0..3)
            .map(|_| {
                let t = Instant::now();
                Project::open(project).unwrap();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let (text, at) = edited(&long.text, times);
    let edit = dir.join(format!("edit-{times}x.txt"));
    std::fs::write(&edit, &text).unwrap();
    // Planning after the project is open, in this process: face parameters, the planner
    // (corpus, models, the source audio's cache mapped), then the plan.
    let p = Project::open(project).unwrap();
    let t = Instant::now();
    let face = ProjectFaceParams::load(project).unwrap();
    let params = face.as_ref().map(|f| f as &dyn FrameParams);
    let planner = Planner::open(&p, params, PlanOptions::default()).unwrap();
    let planner_open_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let plan = planner.plan(&text, &JobContext::silent()).unwrap();
    let plan_s = t.elapsed().as_secs_f64();
    assert!(
        plan.frames.len() as u32 > p.meta.media.frames,
        "the word adds frames"
    );
    // The editor's plans while a word, then a sentence after it, is typed: one kept planner
    // (its search cache carries over), each prefix inserted where the edit above inserts
    // "really".
    let (letter_plan_ms, sentence_plan_ms) = letter_plans(&planner, &long.text, at);
    drop(planner);
    let (plan_cli_s, plan_cli_mb, _) = timed_cli(&[
        "plan".as_ref(),
        project.as_os_str(),
        "--transcript".as_ref(),
        edit.as_os_str(),
    ]);
    // The editor: caret before the word the export inserts at, 20 letters at 8 per second.
    let typing = {
        let mut h = opened(project);
        let first = long.text.split_whitespace().next().unwrap().to_string();
        h.query_all_by_label(&first).next().unwrap().click();
        h.run_steps(1);
        // What a click on that word does: the caret in it, the playhead at it (far down the
        // transcript, so the word is placed directly rather than found on screen).
        app_mut(&mut h).editor.select_words(at..at + 1);
        app_mut(&mut h).seek_word(at);
        press(&mut h, Modifiers::COMMAND, Key::ArrowLeft);
        wait_until_ready(&mut h, 600);
        let word = type_and_time(&mut h, WORD, Duration::from_millis(125));
        // Then a new sentence after it: every letter re-plans the whole run of new words
        // (one query of all their phones), the case a creator meets when writing new text.
        let sentence = type_and_time(&mut h, SENTENCE, Duration::from_millis(125));
        (summary(&word), summary(&sentence))
    };
    let ((key_p50_ms, key_p95_ms, key_note), (sentence_p50_ms, sentence_p95_ms, sentence_note)) =
        typing;
    let out = dir.join(format!("export-{times}x.mp4"));
    let (export_s, export_mb, json) = timed_cli(&[
        "--render".as_ref(),
        "--project".as_ref(),
        project.as_os_str(),
        "--transcript".as_ref(),
        edit.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--consent".as_ref(),
        "the speaker, who agreed".as_ref(),
        "--json".as_ref(),
    ]);
    let summary: serde_json::Value = serde_json::from_str(&json).unwrap();
    let export_note = format!(
        "{:.1} s re-encoded, {:.1} s copied",
        summary["reencoded_s"].as_f64().unwrap_or(f64::NAN),
        summary["copied_s"].as_f64().unwrap_or(f64::NAN)
    );
    assert!(out.is_file());
    Some(Rows {
        name: format!("clip-f {times}x"),
        minutes,
        annotate,
        open_s,
        planner_open_s,
        plan_s,
        plan_cli_s,
        plan_cli_mb,
        key_p95_ms,
        key_p50_ms,
        key_note,
        sentence_p95_ms,
        sentence_p50_ms,
        sentence_note,
        letter_plan_ms,
        sentence_plan_ms,
        export_s,
        export_mb,
        export_note,
    })
}

#[test]
#[ignore = "benchmark: make bench-long (release; the first run annotates an hour of video)"]
fn bench_long_video() {
    common::xdg_runtime();
    let times: Vec<usize> = std::env::var("RETAKE_LONG_TIMES")
        .unwrap_or_else(|_| "8,50".into())
        .split(',')
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let rows: Vec<Rows> = times
        .iter()
        .filter_map(|&t| measure(t, dir.path()))
        .collect();
    for r in &rows {
        println!("\n{} ({:.1} min), release, 2 cores:", r.name, r.minutes);
        println!("| row | measured | goal |");
        println!("|---|---|---|");
        println!("| annotate | {} | ≤ 1× real time, ≤ 4 GB |", r.annotate);
        println!("| open the project | {:.3} s | ≤ 1 s |", r.open_s);
        println!(
            "| plan a one-word insertion, after the project is open | {:.2} s (face parameters + planner {:.2} s, plan {:.2} s); `retake plan` process {:.2} s, peak {:.0} MB | ≤ 1 s |",
            r.planner_open_s + r.plan_s,
            r.planner_open_s,
            r.plan_s,
            r.plan_cli_s,
            r.plan_cli_mb
        );
        println!(
            "| plan per letter typed (kept planner, no UI) | p50 {:.0} ms, p95 {:.0} ms, 20 letters | |",
            percentile(&r.letter_plan_ms, 0.5),
            percentile(&r.letter_plan_ms, 0.95)
        );
        println!(
            "| plan per letter of the sentence after it (kept planner, no UI) | p50 {:.0} ms, p95 {:.0} ms, {} letters | |",
            percentile(&r.sentence_plan_ms, 0.5),
            percentile(&r.sentence_plan_ms, 0.95),
            SENTENCE.len()
        );
        println!(
            "| editor keystroke → preview | p95 {:.0} ms (p50 {:.0} ms), 20 letters at 8/s, {} | p95 ≤ 100 ms |",
            r.key_p95_ms, r.key_p50_ms, r.key_note
        );
        println!(
            "| editor keystroke → preview, typing a new sentence after it | p95 {:.0} ms (p50 {:.0} ms), {} letters at 8/s, {} | p95 ≤ 100 ms |",
            r.sentence_p95_ms,
            r.sentence_p50_ms,
            SENTENCE.len(),
            r.sentence_note
        );
        println!(
            "| one-word export (smart) | {:.2} s, peak {:.0} MB ({}) | |",
            r.export_s, r.export_mb, r.export_note
        );
    }
}

/// The planning rows alone (no editor, no export), for profiling a plan of a long video:
/// `RETAKE_TRACE_PLAN=1 cargo test --release --test long_video plan_letters -- --ignored`.
#[test]
#[ignore = "benchmark: the per-letter plan rows of make bench-long alone"]
fn bench_long_plan_letters() {
    let times: usize = std::env::var("RETAKE_LONG_TIMES")
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(50);
    let Some(long) = common::long_video(times) else {
        return;
    };
    let p = Project::open(&long.project).unwrap();
    let face = ProjectFaceParams::load(&long.project).unwrap();
    let params = face.as_ref().map(|f| f as &dyn FrameParams);
    let planner = Planner::open(&p, params, PlanOptions::default()).unwrap();
    let (_, at) = edited(&long.text, times);
    let (word, sentence) = letter_plans(&planner, &long.text, at);
    for (name, ms) in [("word", word), ("sentence", sentence)] {
        println!(
            "clip-f {times}x: plan per letter of the {name}: p50 {:.0} ms, p95 {:.0} ms, max {:.0} ms",
            percentile(&ms, 0.5),
            percentile(&ms, 0.95),
            ms.last().copied().unwrap_or(f64::NAN)
        );
    }
}
