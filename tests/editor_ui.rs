//! The editor driven through its accessibility tree with egui_kittest (by label, not by
//! coordinates) on clip-a's real project: click a word → the playhead moves to its start;
//! delete two words → transcript and document change; undo restores; the panels show real
//! data. Also writes a rendered screenshot (lavapipe) when RETAKE_UI_SHOT names a file:
//! `RETAKE_UI_SHOT=docs/editor-clip-a.png cargo test --release --test editor_ui click` makes
//! the README's picture.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use egui_kittest::kittest::Queryable;
use retake::app::RetakeApp;

use common::annotated;
use common::ui::{editor, opened};

/// Whether the open document has unsaved edits.
fn is_dirty(app: &Option<RetakeApp>) -> bool {
    app.as_ref()
        .and_then(|a| a.doc.as_ref())
        .is_some_and(|d| d.is_dirty())
}

fn texts(app: &RetakeApp) -> Vec<String> {
    app.doc
        .as_ref()
        .unwrap()
        .words()
        .iter()
        .map(|w| w.text.clone())
        .collect()
}

#[test]
fn click_delete_undo_through_the_ui() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let mut harness = opened(&project);
    let original = texts(harness.state().as_ref().unwrap());
    assert_eq!(original.len(), 53);

    // Click a word: the caret goes into it (keys now type) and the playhead to its start.
    harness.get_by_label("Shanghai").click();
    harness.run_steps(3);
    let app = harness.state().as_ref().unwrap();
    let shanghai = app
        .doc
        .as_ref()
        .unwrap()
        .words()
        .iter()
        .position(|w| w.text == "Shanghai")
        .unwrap();
    let start = app.doc.as_ref().unwrap().words()[shanghai].start.unwrap().0;
    assert_eq!(app.editor.caret_word(), Some(shanghai));
    assert!(
        (app.transport.time_s - start).abs() < 1e-6,
        "playhead {} vs {start}",
        app.transport.time_s
    );
    assert!(retake::app::TextEditor::has_focus(&harness.ctx));

    // Escape leaves the text: single keys are commands again.
    harness.key_press(egui::Key::Escape);
    harness.run_steps(2);
    assert!(!retake::app::TextEditor::has_focus(&harness.ctx));
    harness.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowRight);
    harness.run_steps(1);
    // Shift+Right extends to two words; the Delete key removes them.
    harness.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowRight);
    harness.run_steps(2);
    assert_eq!(
        harness.state().as_ref().unwrap().selection(),
        shanghai..shanghai + 2
    );
    harness.key_press(egui::Key::Delete);
    harness.run_steps(2);
    let edited = texts(harness.state().as_ref().unwrap());
    assert_eq!(edited.len(), 51);
    assert!(!edited.contains(&"Shanghai".to_string()));
    assert!(is_dirty(harness.state()));
    // The plan of the edit is computed in a background job: one retimed region. (Only the
    // plan of this revision counts: one of the unedited text may finish first.)
    for _ in 0..50 {
        harness.run_steps(1);
        if harness.state().as_ref().unwrap().edit_plan().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let plan = harness
        .state()
        .as_ref()
        .unwrap()
        .edit_plan()
        .cloned()
        .expect("a plan of the edit");
    assert!(plan
        .regions
        .iter()
        .any(|r| r.kind == retake::timeline::plan::RegionKind::Retimed));
    // The transcript panel says the viewer plays the edited output.
    harness.get_by_label_contains("The viewer plays the edited output");
    // Ctrl+E opens the export dialog; without a consent statement the edit is not exported.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::E);
    harness.run_steps(3);
    harness.get_by_label("Export video");
    harness.get_by_label("an edit is exported only with a consent statement");
    assert!(!harness.state().as_ref().unwrap().export.is_running());
    harness.state_mut().as_mut().unwrap().export.open = false;
    harness.run_steps(2);

    // Ctrl+Z restores the words.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(texts(harness.state().as_ref().unwrap()), original);

    // A new word where the user is: click "first" (the playhead rests there), then type
    // "very " before it. The plan has a synthesized region, and the viewer shows a preview
    // frame of it with the lower face re-rendered, first composite, then transfer.
    harness.get_all_by_label("first").next().unwrap().click();
    // The user looks at the frame before typing (2.5 s): the preview worker decodes it
    // meanwhile (a cold seek into clip-a's long-GOP HEVC takes ~1 s), then its donor
    // palette (one pass through the file).
    let looked = std::time::Instant::now();
    for _ in 0..50 {
        harness.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    for _ in 0..1200 {
        if harness.state().as_ref().unwrap().preview_donors_ready() {
            break;
        }
        harness.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    eprintln!(
        "donor palette ready: {} after {:.1} s",
        harness.state().as_ref().unwrap().preview_donors_ready(),
        looked.elapsed().as_secs_f64()
    );
    let at = texts(harness.state().as_ref().unwrap())
        .iter()
        .position(|w| w == "first")
        .unwrap();
    // Ctrl+← puts the caret at the start of "first"; typing there starts a new word.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::ArrowLeft);
    harness.run_steps(1);
    let started = std::time::Instant::now();
    common::ui::type_text(&mut harness, "very");
    assert_eq!(texts(harness.state().as_ref().unwrap())[at], "very");
    assert_eq!(texts(harness.state().as_ref().unwrap())[at + 1], "first");
    let mut planned = false;
    let mut first_preview = None;
    for _ in 0..1200 {
        harness.run_steps(1);
        let app = harness.state_mut().as_mut().unwrap();
        if !planned && app.edit_plan().is_some() {
            planned = true;
            eprintln!(
                "plan of the edit after {:.0} ms",
                started.elapsed().as_secs_f64() * 1000.0
            );
            // The playhead went to the new word, in the edited output's time.
            let t = app.transport.time_s;
            let word = app.edit_plan().unwrap().word_times[at];
            assert!(
                (word[0] - 1e-6..word[1]).contains(&t),
                "playhead {t} s on the new word {word:?}"
            );
        }
        // Only frames of this edit's revision count (the earlier edit rendered some too).
        let rev = app.doc.as_ref().unwrap().revision();
        let shown = app.preview_shown().filter(|p| p.0 == rev && p.2.is_some());
        if shown.is_some() && first_preview.is_none() {
            first_preview = Some((started.elapsed().as_secs_f64() * 1000.0, shown));
        }
        if shown.is_some_and(|p| p.2 == Some(retake::engine::compose::RendererKind::Transfer)) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let app = harness.state().as_ref().unwrap();
    let plan = app.edit_plan().expect("a plan of the insertion");
    assert!(plan
        .regions
        .iter()
        .any(|r| r.kind == retake::timeline::plan::RegionKind::Synthesized));
    let shown = app.preview_shown().expect("a preview frame");
    assert_eq!(
        shown.2,
        Some(retake::engine::compose::RendererKind::Transfer),
        "the photoreal preview frame replaced the composite: {shown:?}"
    );
    let (first_ms, first) = first_preview.expect("a re-rendered preview frame");
    eprintln!(
        "edit → first re-rendered preview frame ({:?}): {first_ms:.0} ms after the edit (worker: {:.0} ms from request); transfer frame after {:.0} ms (worker {:.0} ms); {} build, includes plan and search (a single edit after a quiet spell is planned at once)",
        first.and_then(|f| f.2),
        first.map_or(0.0, |f| f.3),
        started.elapsed().as_secs_f64() * 1000.0,
        shown.3,
        if cfg!(debug_assertions) { "debug" } else { "release" }
    );
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(texts(harness.state().as_ref().unwrap()), original);

    // The viewer shows a decoded frame of the source (real pixels, not a placeholder).
    for _ in 0..50 {
        harness.run_steps(1);
        if harness.state().as_ref().unwrap().shown_frame().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(
        harness.state().as_ref().unwrap().shown_frame().is_some(),
        "a frame was decoded"
    );
    for _ in 0..50 {
        harness.run_steps(1);
        if harness.state().as_ref().unwrap().waveform.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(
        harness.state().as_ref().unwrap().waveform.is_some(),
        "the waveform track was computed"
    );

    // The UI stays responsive while an export job runs: frame times of the UI thread.
    {
        let app = harness.state_mut().as_mut().unwrap();
        let doc = app.doc.as_mut().unwrap();
        let at = doc
            .words()
            .iter()
            .position(|w| w.text == "Shanghai")
            .unwrap();
        doc.delete(at..at + 2).unwrap();
        app.export.out = dir.path().join("ui-export.mp4").display().to_string();
        app.export.consent = "test: the speaker of clip-a, internal test only".into();
        let ctx = egui::Context::default();
        app.export.start(app.doc.as_ref().unwrap(), None, ctx);
    }
    let mut frame_ms = Vec::new();
    while harness.state().as_ref().unwrap().export.is_running() {
        let t = std::time::Instant::now();
        harness.run_steps(1);
        frame_ms.push(t.elapsed().as_secs_f64() * 1000.0);
        std::thread::sleep(std::time::Duration::from_millis(16));
        if harness.state_mut().as_mut().unwrap().export.poll_done() {
            break;
        }
    }
    frame_ms.sort_by(f64::total_cmp);
    let pct = |p: f64| frame_ms[((frame_ms.len() - 1) as f64 * p) as usize];
    eprintln!(
        "UI frame time during export ({} frames): p50 {:.1} ms, p95 {:.1} ms, max {:.1} ms (logic and layout, no painting)",
        frame_ms.len(),
        pct(0.5),
        pct(0.95),
        pct(1.0)
    );
    let result = harness
        .state()
        .as_ref()
        .unwrap()
        .export
        .last_result
        .clone()
        .unwrap_or_default();
    assert!(result.contains("verify: watermark found"), "{result}");
    assert!(pct(0.95) < 100.0, "the UI thread waited on the export");

    // File ▸ Verify on what was written: the CLI's findings, rendered.
    {
        let app = harness.state_mut().as_mut().unwrap();
        app.verify.open = true;
        app.verify.path = dir.path().join("ui-export.mp4").display().to_string();
        app.verify.start(egui::Context::default());
    }
    while harness.state().as_ref().unwrap().verify.is_running() {
        harness.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let (_, lines) = harness
        .state()
        .as_ref()
        .unwrap()
        .verify
        .finding
        .clone()
        .unwrap();
    let text: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    eprintln!("File ▸ Verify: {text:?}");
    assert!(
        text[0].starts_with("Invisible mark: synthesized"),
        "{text:?}"
    );
    assert!(text[1].starts_with("C2PA manifest: signed by"), "{text:?}");
    harness.run_steps(2);
    harness.get_by_label("Verify a video");

    // The same edit as a timeline for an NLE, from the same dialog.
    {
        let app = harness.state_mut().as_mut().unwrap();
        app.export.timeline = Some(retake::engine::nle::NleFormat::Otio);
        app.export.out = dir.path().join("ui-export.otio").display().to_string();
        assert_eq!(app.export.ready(true), Ok(()));
        let ctx = egui::Context::default();
        app.export.start(app.doc.as_ref().unwrap(), None, ctx);
    }
    while !harness.state_mut().as_mut().unwrap().export.poll_done() {
        harness.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let result = harness
        .state()
        .as_ref()
        .unwrap()
        .export
        .last_result
        .clone()
        .unwrap_or_default();
    assert!(result.contains("every region watermarked"), "{result}");
    assert!(dir.path().join("ui-export.otio").exists());
    harness.state_mut().as_mut().unwrap().export.timeline = None;

    if let Some(path) = std::env::var_os("RETAKE_UI_SHOT") {
        // The shot shows both kinds of region: the deletion above (copied) and "very" typed
        // before "first" (synthesized), once its photoreal preview frame is in the viewer.
        {
            let app = harness.state_mut().as_mut().unwrap();
            let at = texts(app).iter().position(|w| w == "first").unwrap();
            assert_eq!(app.doc.as_mut().unwrap().insert_text(at, "very"), Ok(1));
            app.editor.select_words(at..at + 1);
        }
        for _ in 0..2400 {
            harness.run_steps(1);
            let app = harness.state().as_ref().unwrap();
            let rev = app.doc.as_ref().unwrap().revision();
            let transfer = Some(retake::engine::compose::RendererKind::Transfer);
            if app
                .preview_shown()
                .is_some_and(|p| p.0 == rev && p.2 == transfer)
            {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        // Taller than the test window, so every track row is in the picture.
        harness.set_size(egui::vec2(1400.0, 1000.0));
        harness.run_steps(3);
        let image = harness.render().expect("render with wgpu");
        image.save(path).unwrap();
    }
}

/// Issue 9, acceptance 4 for the annotate job: a video without a project is annotated in the
/// background (clip-e, the recognizer's draft transcript: alignment and face tracking) while
/// the UI thread keeps drawing; reports its frame times, then the project opens.
#[test]
fn the_ui_stays_responsive_while_a_video_is_annotated() {
    let Some(video) = common::clip("clip-e.mpg") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip-e.retake");
    let mut harness = editor();
    harness.run_steps(2);
    harness
        .state_mut()
        .as_mut()
        .unwrap()
        .annotate_into(&video, out.clone());
    let started = std::time::Instant::now();
    let mut frame_ms = Vec::new();
    while harness.state().as_ref().unwrap().annotating() {
        let t = std::time::Instant::now();
        harness.run_steps(1);
        frame_ms.push(t.elapsed().as_secs_f64() * 1000.0);
        std::thread::sleep(std::time::Duration::from_millis(16));
        assert!(
            started.elapsed().as_secs() < 600,
            "annotating clip-e took over 10 minutes"
        );
    }
    let annotate_s = started.elapsed().as_secs_f64();
    // The finished job's project opens as the document.
    for _ in 0..20 {
        harness.run_steps(1);
        if harness.state().as_ref().unwrap().doc.is_some() {
            break;
        }
    }
    let app = harness.state().as_ref().unwrap();
    assert!(
        app.doc.is_some(),
        "the annotated project opened: {}",
        app.status
    );
    assert!(!texts(app).is_empty(), "the draft transcript has words");
    assert!(out.join("project.json").is_file());
    assert!(frame_ms.len() > 10, "annotate ran {annotate_s:.1} s");
    frame_ms.sort_by(f64::total_cmp);
    let pct = |p: f64| frame_ms[((frame_ms.len() - 1) as f64 * p) as usize];
    eprintln!(
        "UI frame time while annotating clip-e ({annotate_s:.1} s, {} frames): p50 {:.1} ms, p95 {:.1} ms, max {:.1} ms (logic and layout, no painting)",
        frame_ms.len(),
        pct(0.5),
        pct(0.95),
        pct(1.0)
    );
    assert!(
        pct(0.95) < 100.0,
        "the UI thread waited on the annotate job"
    );
}

/// Issue 9, acceptance 5 (the asking half; tests/crash_recovery.rs has the kill -9 half):
/// closing the window with unsaved edits asks first, "Keep editing" keeps them, "Save and
/// close" writes them; without edits it closes without asking.
#[test]
fn closing_with_unsaved_edits_asks_first() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-e.mpg", dir.path()) else {
        return;
    };
    let mut harness = opened(&project);
    let before = texts(harness.state().as_ref().unwrap()).len();
    assert!(before > 1);
    // What the window manager's close button sends.
    macro_rules! request_close {
        () => {
            harness
                .input_mut()
                .viewports
                .entry(egui::ViewportId::ROOT)
                .or_default()
                .events
                .push(egui::ViewportEvent::Close);
            harness.run_steps(2);
        };
    }
    request_close!();
    assert!(
        harness.query_by_label("Save and close").is_none(),
        "nothing to save: no question"
    );

    {
        let app = harness.state_mut().as_mut().unwrap();
        app.editor.select_words(0..1);
        app.execute(retake::app::Command::DeleteSelection);
    }
    harness.run_steps(2);
    request_close!();
    harness.get_by_label("Close without saving");
    harness.get_by_label("Keep editing").click();
    harness.run_steps(2);
    assert!(harness.query_by_label("Save and close").is_none());
    assert_eq!(texts(harness.state().as_ref().unwrap()).len(), before - 1);
    assert!(is_dirty(harness.state()));

    request_close!();
    harness.get_by_label("Save and close").click();
    harness.run_steps(2);
    let app = harness.state().as_ref().unwrap();
    assert!(!app.doc.as_ref().unwrap().is_dirty(), "{}", app.status);
    let reopened =
        retake::app::Document::open(retake::engine::project::Project::open(&project).unwrap())
            .unwrap();
    assert_eq!(reopened.words().len(), before - 1, "the saved edit reopens");
}

/// Recent files: opening a project puts it on the list (written atomically to the list's
/// file); a new editor window lists it in its empty state, and one click opens it.
#[test]
fn a_project_opened_once_is_one_click_away_in_the_next_session() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-e.mpg", dir.path()) else {
        return;
    };
    let list = dir.path().join("state/retake/recent.json");
    let mut first = editor();
    first.run_steps(2);
    {
        let app = first.state_mut().as_mut().unwrap();
        app.keep_recent_in(list.clone());
        app.open_path(&project);
    }
    first.run_steps(2);
    let saved = std::fs::read_to_string(&list).expect("the recent list was written");
    let canonical = std::fs::canonicalize(&project).unwrap();
    assert!(saved.contains(&*canonical.to_string_lossy()), "{saved}");
    drop(first);

    let mut second = editor();
    second.run_steps(2);
    second
        .state_mut()
        .as_mut()
        .unwrap()
        .keep_recent_in(list.clone());
    second.run_steps(2);
    assert!(second.state().as_ref().unwrap().doc.is_none());
    second.get_by_label("Recent projects");
    second.get_by_label(&canonical.to_string_lossy()).click();
    second.run_steps(3);
    let app = second.state().as_ref().unwrap();
    assert!(
        app.doc.is_some(),
        "the recent project opened: {}",
        app.status
    );
}

/// A file dropped on the window, as the platform delivers it.
#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &std::path::Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

/// Drag-and-drop: a project folder dropped onto the empty window opens; a dropped folder
/// that is not a project is refused with a message naming it, and nothing opens.
#[test]
fn a_dropped_project_opens_and_a_dropped_stranger_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-e.mpg", dir.path()) else {
        return;
    };
    let mut h = editor();
    h.run_steps(2);
    let stranger = dir.path().join("holiday photos");
    std::fs::create_dir_all(&stranger).unwrap();
    h.input_mut()
        .dropped_files
        .push(std::sync::Arc::new(Dropped(stranger.clone())));
    h.run_steps(2);
    let app = h.state().as_ref().unwrap();
    assert!(app.doc.is_none());
    assert!(
        app.status.contains("holiday photos") && app.status.contains("not a retake project"),
        "{}",
        app.status
    );
    h.input_mut()
        .dropped_files
        .push(std::sync::Arc::new(Dropped(project.clone())));
    h.run_steps(3);
    let app = h.state().as_ref().unwrap();
    assert!(
        app.doc.is_some(),
        "the dropped project opened: {}",
        app.status
    );
}
