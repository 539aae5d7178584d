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
