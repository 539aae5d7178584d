//! The preview on the device egui draws with. Given eframe's render state (here kittest's
//! wgpu renderer, on lavapipe), the preview worker renders edited frames into textures egui
//! draws from, never reading them back; what the window then shows of the edited frame is
//! the frame the read-back path shows (the same editor without the shared device).
//! Also, View ▸ Show deletions strikes deleted words through in place (accessibility nodes
//! stay the edited words); a double-click on one restores it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::annotated;
use common::ui::{app, app_mut, Editor};
use egui_kittest::kittest::Queryable;
use egui_kittest::wgpu::{create_render_state, default_wgpu_setup, WgpuTestRenderer};
use egui_kittest::Harness;
use retake::app::RetakeApp;
use retake::engine::compose::RendererKind;

/// The editor drawn by a wgpu renderer, and that renderer's device (which its preview
/// shares when `shared`).
fn editor_on_wgpu(shared: bool) -> (Editor, eframe::egui_wgpu::RenderState) {
    let rs = create_render_state(default_wgpu_setup(), Default::default());
    let gpu = shared.then(|| rs.clone());
    let h = Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .renderer(WgpuTestRenderer::from_render_state(rs.clone()))
        .build_ui_state(
            move |ui, app: &mut Option<RetakeApp>| {
                app.get_or_insert_with(|| RetakeApp::new(ui.ctx().clone()).with_gpu(gpu.clone()))
                    .ui_main(ui);
            },
            None,
        );
    (h, rs)
}

/// `clicks` primary clicks at `pos`, one frame each.
fn click_at(h: &mut Editor, pos: egui::Pos2, clicks: usize) {
    h.event(egui::Event::PointerMoved(pos));
    for _ in 0..clicks {
        for pressed in [true, false] {
            h.event(egui::Event::PointerButton {
                pos,
                button: egui::PointerButton::Primary,
                pressed,
                modifiers: egui::Modifiers::NONE,
            });
            h.run_steps(1);
        }
    }
}

/// Type "very " before "first" once the donor palette is decoded, wait for the transfer
/// frame of the edit under the playhead; the window as rendered, the viewer's rectangle,
/// the shown frame and the previews drawn from egui's device.
fn edited_frame(
    project: &std::path::Path,
    shared: bool,
) -> (image::RgbaImage, egui::Rect, u32, u32) {
    let (mut h, _) = editor_on_wgpu(shared);
    h.run_steps(2);
    app_mut(&mut h).open_path(project);
    h.run_steps(4);
    h.get_all_by_label("first")
        .next()
        .expect("the word first")
        .click();
    let t = std::time::Instant::now();
    while !app(&h).preview_donors_ready() && t.elapsed().as_secs() < 240 {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(
        app(&h).preview_donors_ready(),
        "the donor palette was decoded"
    );
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::ArrowLeft);
    h.run_steps(1);
    common::ui::type_text(&mut h, "very ");
    // Once the plan of the typed text is in, the playhead goes to the new word itself: where
    // the viewer's follow of the typing lands depends on which plans finished while typing
    // (on a loaded machine, "very" or "first"), and both runs must show the same frame.
    let t = std::time::Instant::now();
    while app(&h).edit_plan().is_none() && t.elapsed().as_secs() < 120 {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let very = app(&h)
        .doc
        .as_ref()
        .and_then(|d| d.words().iter().position(|w| w.text == "very"))
        .expect("the typed word");
    app_mut(&mut h).seek_word(very);
    let t = std::time::Instant::now();
    let mut shown = None;
    while t.elapsed().as_secs() < 120 {
        h.run_steps(1);
        let a = app(&h);
        let rev = a.doc.as_ref().map(|d| d.revision());
        let fps = a.fps();
        let at = (a.transport.time_s * fps).floor() as u32;
        shown = a
            .preview_shown()
            .filter(|p| Some(p.0) == rev && p.2 == Some(RendererKind::Transfer) && p.1 == at);
        if shown.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let shown = shown.expect("a transfer preview frame of the edit under the playhead");
    // One more frame so that the viewer draws it, then the window as the GPU drew it.
    h.run_steps(2);
    let rect = h.get_by_label("video frame").rect();
    let image = h.render().expect("the window renders");
    (image, rect, shown.1, app(&h).previews_on_gpu())
}

fn crop(image: &image::RgbaImage, r: egui::Rect) -> Vec<[u8; 3]> {
    let (x0, y0) = (r.min.x.ceil() as u32 + 1, r.min.y.ceil() as u32 + 1);
    let (x1, y1) = (
        (r.max.x.floor() as u32)
            .saturating_sub(1)
            .min(image.width()),
        (r.max.y.floor() as u32)
            .saturating_sub(1)
            .min(image.height()),
    );
    let mut out = Vec::new();
    for y in y0..y1 {
        for x in x0..x1 {
            let p = image.get_pixel(x, y).0;
            out.push([p[0], p[1], p[2]]);
        }
    }
    out
}

#[test]
fn the_preview_draws_from_egui_device_the_frame_the_read_back_path_shows() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let (gpu_image, gpu_rect, gpu_frame, on_gpu) = edited_frame(&project, true);
    assert!(on_gpu > 0, "preview frames were drawn from egui's device");
    let (cpu_image, cpu_rect, cpu_frame, on_gpu_cpu) = edited_frame(&project, false);
    assert_eq!(
        on_gpu_cpu, 0,
        "without the shared device every frame is read back"
    );
    assert_eq!(gpu_frame, cpu_frame, "both show the same output frame");
    assert_eq!(gpu_rect, cpu_rect);
    let (a, b) = (crop(&gpu_image, gpu_rect), crop(&cpu_image, cpu_rect));
    assert!(a.len() > 10_000, "the viewer is {} pixels", a.len());
    // A real frame, not an empty texture: its pixels vary.
    let mean = a.iter().map(|p| f64::from(p[1])).sum::<f64>() / a.len() as f64;
    let var = a
        .iter()
        .map(|p| (f64::from(p[1]) - mean).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    assert!(
        var.sqrt() > 10.0,
        "viewer pixels vary (std {:.1})",
        var.sqrt()
    );
    let diff = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            (0..3)
                .map(|c| (i32::from(p[c]) - i32::from(q[c])).abs())
                .sum::<i32>()
        })
        .map(f64::from)
        .sum::<f64>()
        / (3 * a.len()) as f64;
    eprintln!(
        "viewer {}x{} px, frame {gpu_frame}: mean abs difference GPU-drawn vs read back {diff:.3} / 255 ({on_gpu} frames drawn from egui's device)",
        gpu_rect.width(),
        gpu_rect.height()
    );
    assert!(
        diff < 1.0,
        "the shared-device preview matches the read-back one ({diff:.3})"
    );
}

#[test]
fn show_deletions_strikes_deleted_words_through_and_a_double_click_restores_them() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-a.mp4", dir.path()) else {
        return;
    };
    let mut h = common::ui::opened(&project);
    let words = common::ui::texts(&h);
    // A word whose neighbours and itself occur once (their nodes are found by text).
    let once = |w: &String| words.iter().filter(|x| *x == w).count() == 1;
    let k = (1..words.len() - 1)
        .find(|&k| once(&words[k - 1]) && once(&words[k]) && once(&words[k + 1]))
        .expect("a word with unique neighbours");
    let deleted = words[k].clone();
    // The word selected (as a click on the tracks does), Delete removes it.
    h.get_by_label(&deleted).click();
    h.run_steps(1);
    app_mut(&mut h).editor.select_words(k..k + 1);
    h.run_steps(1);
    common::ui::press(&mut h, egui::Modifiers::NONE, egui::Key::Delete);
    h.run_steps(2);
    let after = common::ui::texts(&h);
    assert_eq!(after.len(), words.len() - 1, "{deleted} deleted: {after:?}");
    assert!(!after.contains(&deleted));
    // Ctrl+Shift+D (View ▸ Show deletions): the word is back in the text, struck through,
    // the edit unchanged.
    h.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::D,
    );
    h.run_steps(2);
    assert!(app(&h).editor.show_deletions);
    assert_eq!(
        common::ui::texts(&h),
        after,
        "showing deletions changes no word"
    );
    let prev = h.get_by_label(&after[k - 1]).rect();
    let next = h
        .get_all_by_label(&after[k])
        .next()
        .expect("the next word")
        .rect();
    let gap = if (prev.min.y - next.min.y).abs() < 1.0 {
        next.min.x - prev.max.x
    } else {
        f32::INFINITY
    };
    assert!(
        gap > 40.0,
        "the struck-through word sits between its neighbours (gap {gap} px)"
    );
    // A click on the struck-through word puts the caret in its gap, before the next word:
    // what is typed there is a new word before it.
    let click = egui::pos2((prev.max.x + next.min.x) / 2.0, next.center().y);
    click_at(&mut h, click, 1);
    common::ui::type_text(&mut h, "so ");
    h.run_steps(2);
    let typed = common::ui::texts(&h);
    assert_eq!(typed.len(), after.len() + 1, "{typed:?}");
    assert_eq!(typed[k], "so", "typed into the deletion's gap: {typed:?}");
    assert_eq!(typed[k + 1], after[k]);
    common::ui::press(&mut h, egui::Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(2);
    assert_eq!(common::ui::texts(&h), after);
    // A double-click on it restores the deleted word, as one undo step (the harness steps
    // a quarter second per frame: the double-click delay is widened to count its clicks).
    h.ctx
        .options_mut(|o| o.input_options.max_double_click_delay = 1.0);
    click_at(&mut h, click, 2);
    h.run_steps(1);
    assert_eq!(common::ui::texts(&h), words, "the deleted word is back");
    let restored = app(&h).doc.as_ref().unwrap().edit().clone();
    assert!(
        !retake::transcript::word_edit::changes_video(&restored),
        "restored as the spoken word, not a new one"
    );
    common::ui::press(&mut h, egui::Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(2);
    assert_eq!(common::ui::texts(&h), after, "undo deletes it again");
    // Toggling back hides it again.
    h.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::D,
    );
    h.run_steps(2);
    assert!(!app(&h).editor.show_deletions);
    let prev = h.get_by_label(&after[k - 1]).rect();
    let next = h
        .get_all_by_label(&after[k])
        .next()
        .expect("the next word")
        .rect();
    if (prev.min.y - next.min.y).abs() < 1.0 {
        assert!(
            next.min.x - prev.max.x < 12.0,
            "hidden again: one space between"
        );
    }
}

/// Benchmark (`make bench`, release): the preview's per-frame cost with the shared device
/// and with read-back, on clip-a: 24 frames of a synthesized region, each from moving the
/// playhead there to its first re-rendered frame being ready to draw (shown by the viewer
/// and the GPU idle). Prints `preview per_frame shared_p50_ms=… readback_p50_ms=…`.
#[test]
#[ignore = "benchmark: make bench"]
fn bench_preview_frame_cost_shared_vs_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = annotated("clip-a.mp4", dir.path()) else {
        panic!("clip-a is needed");
    };
    let mut rows = Vec::new();
    for shared in [true, false] {
        let (mut h, rs) = editor_on_wgpu(shared);
        h.run_steps(2);
        app_mut(&mut h).open_path(&project);
        h.run_steps(4);
        h.get_all_by_label("first").next().expect("first").click();
        h.run_steps(2);
        h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::ArrowLeft);
        h.run_steps(1);
        common::ui::type_text(&mut h, "very ");
        assert!(common::ui::wait_for_plan(&mut h, 60.0), "planned");
        let plan = app(&h).edit_plan().cloned().expect("a plan");
        let fps = plan.fps;
        let region: Vec<u32> = plan
            .frames
            .iter()
            .enumerate()
            .filter(|(_, f)| {
                f.region
                    .and_then(|r| plan.regions.iter().find(|x| x.id == r))
                    .is_some_and(|r| r.kind == retake::timeline::plan::RegionKind::Synthesized)
            })
            .map(|(k, _)| k as u32)
            .collect();
        assert!(
            region.len() >= 8,
            "a synthesized region of {} frames",
            region.len()
        );
        let mut ms = Vec::new();
        let mut worker_ms = Vec::new();
        for &k in region.iter().cycle().take(24 + 2) {
            let t = std::time::Instant::now();
            app_mut(&mut h).transport.time_s = (f64::from(k) + 0.5) / fps;
            loop {
                h.run_steps(1);
                let a = app(&h);
                let rev = a.doc.as_ref().map(|d| d.revision());
                if let Some(p) = a.preview_shown() {
                    if Some(p.0) == rev && p.1 == k && p.2.is_some() {
                        worker_ms.push(p.3);
                        break;
                    }
                }
                assert!(t.elapsed().as_secs() < 30, "frame {k} previewed");
            }
            let _ = rs.device.poll(wgpu::PollType::wait_indefinitely());
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        // The first two warm up (shader caches, first donor decodes).
        let p50 = |v: &mut Vec<f64>| {
            v.drain(..2);
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (a, b) = (p50(&mut ms), p50(&mut worker_ms));
        eprintln!(
            "{}: per frame p50 {a:.1} ms (worker {b:.1} ms), {} drawn from egui's device",
            if shared { "shared device" } else { "read-back" },
            app(&h).previews_on_gpu()
        );
        rows.push(a);
    }
    println!(
        "preview per_frame shared_p50_ms={:.1} readback_p50_ms={:.1} frames=24 clip=clip-a",
        rows[0], rows[1]
    );
}
