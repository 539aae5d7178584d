//! Driving the editor in UI tests (egui_kittest): the window as the app draws it, a project
//! opened in it, and input as the platform sends it — one `Text` event per typed character,
//! `Cut`/`Paste` events for Ctrl+X/Ctrl+V (what egui-winit turns those keys into).

use egui_kittest::Harness;
use retake::app::RetakeApp;

pub type Editor = Harness<'static, Option<RetakeApp>>;

/// The editor as the app draws it, in a 1400x900 test window.
pub fn editor() -> Editor {
    Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(
            |ui, app: &mut Option<RetakeApp>| {
                app.get_or_insert_with(|| RetakeApp::new(ui.ctx().clone()))
                    .ui_main(ui);
            },
            None,
        )
}

/// The editor with `project` open.
pub fn opened(project: &std::path::Path) -> Editor {
    let mut harness = editor();
    harness.run_steps(2);
    app_mut(&mut harness).open_path(project);
    harness.run_steps(4);
    harness
}

pub fn app(h: &Editor) -> &RetakeApp {
    h.state().as_ref().expect("the editor is running")
}

pub fn app_mut(h: &mut Editor) -> &mut RetakeApp {
    h.state_mut().as_mut().expect("the editor is running")
}

/// The edited words' texts.
pub fn texts(h: &Editor) -> Vec<String> {
    app(h)
        .doc
        .as_ref()
        .map(|d| d.words().iter().map(|w| w.text.clone()).collect())
        .unwrap_or_default()
}

/// Type `text` one character at a time, a frame per keystroke.
pub fn type_text(h: &mut Editor, text: &str) {
    for c in text.chars() {
        h.event(egui::Event::Text(c.to_string()));
        h.run_steps(1);
    }
}

/// Press `key` with `modifiers` and run a frame.
pub fn press(h: &mut Editor, modifiers: egui::Modifiers, key: egui::Key) {
    h.key_press_modifiers(modifiers, key);
    h.run_steps(1);
}

/// Ctrl+X as the platform delivers it.
pub fn cut(h: &mut Editor) {
    h.event(egui::Event::Cut);
    h.run_steps(1);
}

/// Ctrl+V with `clipboard` on the clipboard, as the platform delivers it.
pub fn paste(h: &mut Editor, clipboard: &str) {
    h.event(egui::Event::Paste(clipboard.to_string()));
    h.run_steps(1);
}

/// Run frames until the plan of the current revision is in (or `secs` pass); whether it is.
pub fn wait_for_plan(h: &mut Editor, secs: f64) -> bool {
    let t = std::time::Instant::now();
    while t.elapsed().as_secs_f64() < secs {
        h.run_steps(1);
        let a = app(h);
        let done = a.doc.as_ref().is_some_and(|d| !d.is_edited()) || a.edit_plan().is_some();
        if done {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    false
}

/// Run frames until the editor is as a user finds it after opening a project and looking
/// at a frame — planner, decoded frames and donor palette ready — or `secs` pass.
pub fn wait_until_ready(h: &mut Editor, secs: u64) {
    let ready = std::time::Instant::now();
    while ready.elapsed() < std::time::Duration::from_secs(secs)
        && !(app(h).preview_donors_ready() && app(h).search_cells().is_some())
    {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// What typing a word measured, in milliseconds, sorted: per keystroke, key event → first UI
/// frame whose viewer texture shows an edited output frame of that keystroke's revision (or
/// a later one), and key event → the plan of its revision; per shown frame, the preview
/// worker's cost (request → image). `plans`: plans started and finished.
pub struct Typed {
    /// Keystrokes typed; `key_ms` has one entry per keystroke that reached the viewer.
    pub typed: usize,
    pub key_ms: Vec<f64>,
    pub plan_ms: Vec<f64>,
    pub worker_ms: Vec<f64>,
    pub plans: (u64, u64),
}

/// The value at fraction `p` of `sorted` (nearest rank).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Types `word` where the caret is, one letter every `interval` (egui `Text` events, the
/// editor's own input path), and times each keystroke until the viewer shows it (at most
/// two minutes; one that never shows has no time). The viewer's texture is set on the UI thread; painting it is not timed (the
/// harness does not paint every frame).
pub fn type_and_time(h: &mut Editor, word: &str, interval: std::time::Duration) -> Typed {
    use std::time::{Duration, Instant};
    let mut typed: Vec<(u64, Instant)> = Vec::new();
    let mut latency_ms: Vec<Option<f64>> = Vec::new();
    let mut plan_ms: Vec<Option<f64>> = Vec::new();
    let mut worker_ms = Vec::new();
    let mut last_seen = (u64::MAX, u32::MAX);
    let start = Instant::now();
    let mut next = 0;
    let chars: Vec<char> = word.chars().collect();
    while start.elapsed() < Duration::from_secs(120) {
        if next < chars.len() && start.elapsed() >= interval * next as u32 {
            h.event(egui::Event::Text(chars[next].to_string()));
            let t = Instant::now();
            h.run_steps(1);
            typed.push((app(h).doc.as_ref().unwrap().revision(), t));
            if std::env::var_os("RETAKE_TRACE_PREVIEW").is_some() {
                eprintln!(
                    "key {next} → revision {} (its UI step {:.1} ms)",
                    typed[next].0,
                    t.elapsed().as_secs_f64() * 1000.0
                );
            }
            latency_ms.push(None);
            plan_ms.push(None);
            next += 1;
        } else {
            h.run_steps(1);
        }
        let planned = app(h)
            .edit_plan()
            .and(app(h).doc.as_ref().map(|d| d.revision()));
        if let Some(rev) = planned {
            let now = Instant::now();
            for (k, (r, t)) in typed.iter().enumerate() {
                if plan_ms[k].is_none() && rev >= *r {
                    plan_ms[k] = Some(now.duration_since(*t).as_secs_f64() * 1000.0);
                }
            }
        }
        if let Some((rev, frame, Some(_), ms)) = app(h).preview_shown() {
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
    let sorted = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(f64::total_cmp);
        v
    };
    Typed {
        typed: chars.len(),
        key_ms: sorted(latency_ms.into_iter().flatten().collect()),
        plan_ms: sorted(plan_ms.into_iter().flatten().collect()),
        worker_ms: sorted(worker_ms),
        plans: app(h).plan_counts(),
    }
}
