//! The viewer: the frame under the playhead and the transport controls.

use super::{Command, RetakeApp};

pub fn viewer_ui(app: &mut RetakeApp, ui: &mut egui::Ui) {
    let avail = ui.available_size() - egui::vec2(0.0, 40.0);
    ui.vertical_centered(|ui| match app.frame_texture() {
        Some((id, size)) => {
            let scale = (avail.x / size.x).min(avail.y / size.y).max(0.01);
            ui.add(egui::Image::from_texture((id, size * scale)).alt_text("video frame"));
        }
        None => {
            ui.add_space(avail.y / 2.0);
            ui.label("decoding…");
        }
    });
    ui.horizontal(|ui| {
        let playing = app.transport.rate != 0.0;
        if ui.button(if playing { "Pause" } else { "Play" }).clicked() {
            app.execute(Command::PlayPause);
        }
        if ui.button("< frame").clicked() {
            app.execute(Command::FrameBack);
        }
        if ui.button("frame >").clicked() {
            app.execute(Command::FrameForward);
        }
        let fps = app.fps();
        ui.label(format!(
            "{} / {}  (frame {})",
            timecode(app.transport.time_s, fps),
            timecode(app.duration_s(), fps),
            app.shown_frame().map_or("–".into(), |f| f.to_string())
        ));
        match app.preview_shown() {
            Some((_, _, Some(kind), ms)) => {
                ui.label(format!(
                    "edited output · lower face re-rendered ({}, {ms:.0} ms)",
                    kind.name()
                ));
            }
            Some((_, _, None, _)) => {
                ui.label("edited output");
            }
            None => {}
        }
        if app.transport.rate.abs() > 1.0 {
            ui.label(format!("{:+.0}×", app.transport.rate));
        }
        ui.weak(&app.sound.out.status);
    });
}

/// `MM:SS.FF` (frames).
pub fn timecode(t: f64, fps: f64) -> String {
    let t = t.max(0.0);
    let minutes = (t / 60.0).floor();
    let seconds = (t - minutes * 60.0).floor();
    let frames = ((t - t.floor()) * fps).floor();
    format!("{minutes:02.0}:{seconds:02.0}.{frames:02.0}")
}
