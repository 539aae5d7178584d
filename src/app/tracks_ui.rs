//! The tracks panel, aligned with the playhead: waveform, words, phonemes, visemes
//! (coloured by the 17 groups of Table 1), the edited regions of the current plan
//! (retimed vs synthesized) and the match segments of its last search (the corpus ranges
//! new words were made of, at their source times; click one to jump there). Click to seek;
//! Ctrl+± or the slider zooms; the wheel (or a horizontal swipe) scrolls; the window
//! follows the playhead when it moves out of view.

use super::RetakeApp;
use crate::timeline::plan::RegionKind;
use crate::transcript::{viseme_of, Viseme};

const ROW: f32 = 34.0;
/// Rows of the panel (their names are drawn at the end of `tracks_ui`).
const ROWS: f32 = 6.0;

/// A distinct colour per viseme group (`sp` grey).
pub fn viseme_colour(v: Viseme) -> egui::Color32 {
    if v == Viseme::SILENCE {
        return egui::Color32::from_gray(70);
    }
    let i = Viseme::ALL.iter().position(|x| *x == v).unwrap_or(0) as f32;
    let hue = i / 16.0;
    egui::ecolor::Hsva::new(hue, 0.55, 0.75, 1.0).into()
}

pub fn tracks_ui(app: &mut RetakeApp, ui: &mut egui::Ui) {
    let duration = app.duration_s().max(1e-3);
    ui.horizontal(|ui| {
        ui.label("Tracks");
        ui.add(
            egui::Slider::new(&mut app.tracks_zoom, 1.0..=50.0)
                .logarithmic(true)
                .text("zoom"),
        );
    });
    let width = ui.available_width();
    let visible = duration / app.tracks_zoom;
    let (rect, response) =
        ui.allocate_exact_size(egui::vec2(width, ROW * ROWS + 8.0), egui::Sense::click());
    let start = view_start(app, visible, duration, rect.width(), &response, ui);
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, egui::Color32::from_gray(20));
    let x_of = |t: f64| rect.left() + ((t - start) / visible) as f32 * rect.width();
    let row = |k: f32| {
        egui::Rect::from_min_size(
            rect.min + egui::vec2(0.0, 2.0 + k * ROW),
            egui::vec2(rect.width(), ROW - 4.0),
        )
    };

    if let Some(w) = &app.waveform {
        let r = row(0.0);
        let mid = r.center().y;
        let first = (start / w.step_s) as usize;
        let last = (((start + visible) / w.step_s) as usize).min(w.peaks.len());
        let step = ((last.saturating_sub(first)) as f32 / r.width()).max(1.0) as usize;
        for i in (first..last).step_by(step) {
            let x = x_of(i as f64 * w.step_s);
            let h = w.peaks[i] * r.height() / 2.0;
            painter.line_segment(
                [egui::pos2(x, mid - h), egui::pos2(x, mid + h)],
                egui::Stroke::new(1.0, egui::Color32::from_rgb(90, 170, 220)),
            );
        }
    } else {
        painter.text(
            row(0.0).left_center(),
            egui::Align2::LEFT_CENTER,
            "waveform…",
            egui::FontId::proportional(12.0),
            egui::Color32::GRAY,
        );
    }

    if let Some(doc) = &app.doc {
        let font = egui::FontId::proportional(11.0);
        // Original words still in the edit (copied words keep their times): one pass, not a
        // search per word, since this runs every frame.
        let kept: std::collections::HashSet<(u64, &str)> = doc
            .words()
            .iter()
            .filter_map(|k| Some((k.start?.0.to_bits(), k.text.as_str())))
            .collect();
        for w in doc.original_words() {
            let (Some(s), Some(e)) = (w.start, w.end) else {
                continue;
            };
            let r = row(1.0);
            let span = egui::Rect::from_x_y_ranges(x_of(s.0)..=x_of(e.0), r.y_range());
            if span.right() < rect.left() || span.left() > rect.right() {
                continue;
            }
            let kept = kept.contains(&(s.0.to_bits(), w.text.as_str()));
            let fill = if kept {
                egui::Color32::from_gray(55)
            } else {
                egui::Color32::from_rgb(120, 40, 40)
            };
            painter.rect_filled(span.shrink(0.5), 2.0, fill);
            painter.text(
                span.left_center() + egui::vec2(2.0, 0.0),
                egui::Align2::LEFT_CENTER,
                &w.text,
                font.clone(),
                egui::Color32::WHITE,
            );
        }
        if let Some(alignment) = &doc.project.transcript.alignment {
            for p in &alignment.phones {
                if p.end < start || p.start > start + visible {
                    continue;
                }
                let (r2, r3) = (row(2.0), row(3.0));
                let xs = x_of(p.start)..=x_of(p.end);
                let ph = egui::Rect::from_x_y_ranges(xs.clone(), r2.y_range());
                painter.rect_stroke(
                    ph.shrink(0.5),
                    1.0,
                    egui::Stroke::new(1.0, egui::Color32::from_gray(90)),
                    egui::StrokeKind::Inside,
                );
                if ph.width() > 14.0 {
                    painter.text(
                        ph.center(),
                        egui::Align2::CENTER_CENTER,
                        &p.label,
                        font.clone(),
                        egui::Color32::LIGHT_GRAY,
                    );
                }
                let v = viseme_of(&p.label).unwrap_or(Viseme::SILENCE);
                let vr = egui::Rect::from_x_y_ranges(xs, r3.y_range());
                painter.rect_filled(vr.shrink(0.5), 1.0, viseme_colour(v));
                if vr.width() > 18.0 {
                    painter.text(
                        vr.center(),
                        egui::Align2::CENTER_CENTER,
                        v.label(),
                        font.clone(),
                        egui::Color32::BLACK,
                    );
                }
            }
        }
    }
    if let Some(plan) = &app.plan {
        // Edited regions of the plan, at the source footage they retime (copy regions omitted).
        let r = row(4.0);
        for region in &plan.regions {
            let colour = match region.kind {
                RegionKind::Copy => continue,
                RegionKind::Retimed => egui::Color32::from_rgb(200, 140, 40),
                RegionKind::Synthesized => egui::Color32::from_rgb(190, 70, 190),
            };
            let span = egui::Rect::from_x_y_ranges(
                x_of(region.source_start_s)..=x_of(region.source_end_s),
                r.y_range(),
            );
            painter.rect_filled(span.shrink(0.5), 2.0, colour);
            let label = format!(
                "{:?} -> {:.2}-{:.2} s out",
                region.kind, region.start_s, region.end_s
            );
            painter.text(
                span.left_center() + egui::vec2(3.0, 0.0),
                egui::Align2::LEFT_CENTER,
                label,
                egui::FontId::proportional(11.0),
                egui::Color32::BLACK,
            );
        }
    }
    // The match segments of the plan's search: which corpus range each piece of new words
    // came from (query phones written on it).
    let clicked = response
        .interact_pointer_pos()
        .filter(|_| response.clicked());
    let mut jump: Option<(f64, String)> = None;
    if let Some(plan) = &app.plan {
        let r = row(5.0);
        let font = egui::FontId::proportional(11.0);
        let matches = plan.regions.iter().flat_map(|region| &region.matches);
        for (k, m) in matches.enumerate() {
            let span = egui::Rect::from_x_y_ranges(
                x_of(m.source_start_s)..=x_of(m.source_end_s).max(x_of(m.source_start_s) + 2.0),
                r.y_range(),
            );
            if span.right() < rect.left() || span.left() > rect.right() {
                continue;
            }
            let colour = if k % 2 == 0 {
                egui::Color32::from_rgb(70, 160, 120)
            } else {
                egui::Color32::from_rgb(40, 120, 150)
            };
            painter.rect_filled(span.shrink(0.5), 2.0, colour);
            let query = m.query.join(" ");
            if span.width() > 24.0 {
                painter.text(
                    span.left_center() + egui::vec2(2.0, 0.0),
                    egui::Align2::LEFT_CENTER,
                    &query,
                    font.clone(),
                    egui::Color32::BLACK,
                );
            }
            if clicked.is_some_and(|p| span.contains(p)) {
                jump = Some((
                    m.source_start_s,
                    format!(
                        "Match \"{query}\": plays at {:.2}–{:.2} s in the edit, made of source {:.2}–{:.2} s ({})",
                        m.out_start_s,
                        m.out_end_s,
                        m.source_start_s,
                        m.source_end_s,
                        m.corpus.join(" ")
                    ),
                ));
            }
        }
    }
    let x = x_of(app.transport.time_s);
    painter.line_segment(
        [egui::pos2(x, rect.top()), egui::pos2(x, rect.bottom())],
        egui::Stroke::new(2.0, egui::Color32::from_rgb(250, 210, 60)),
    );
    for (k, name) in [
        "wave",
        "words",
        "phones",
        "visemes",
        "edited regions (plan)",
        "matches (last search)",
    ]
    .iter()
    .enumerate()
    {
        painter.text(
            row(k as f32).left_top() + egui::vec2(2.0, 0.0),
            egui::Align2::LEFT_TOP,
            *name,
            egui::FontId::monospace(9.0),
            egui::Color32::from_gray(150),
        );
    }
    if let Some((t, what)) = jump {
        app.seek(t);
        app.status = what;
    } else if let Some(pos) = clicked {
        let t = start + ((pos.x - rect.left()) / rect.width()) as f64 * visible;
        app.seek(t);
    }
}

/// The left edge of the tracks' window: where the user scrolled it (wheel or swipe over the
/// tracks), re-centred on the playhead when the playhead moves out of view.
fn view_start(
    app: &mut RetakeApp,
    visible: f64,
    duration: f64,
    width: f32,
    response: &egui::Response,
    ui: &egui::Ui,
) -> f64 {
    let scroll_px = if response.hovered() {
        let d = ui.input(|i| i.smooth_scroll_delta);
        if d.x != 0.0 {
            d.x
        } else {
            d.y
        }
    } else {
        0.0
    };
    let t = app.transport.time_s;
    let (start, followed) = app.tracks_view;
    let scroll_s = f64::from(scroll_px) / f64::from(width.max(1.0)) * visible;
    let start = next_start(start, followed, t, visible, duration, scroll_s);
    app.tracks_view = (start, t);
    start
}

/// The window's new left edge: scrolled by `scroll_s` (content moves right for positive),
/// re-centred on the playhead `t` if it moved (from `followed`) and is out of view, and
/// kept inside `0..duration`.
fn next_start(
    start: f64,
    followed: f64,
    t: f64,
    visible: f64,
    duration: f64,
    scroll_s: f64,
) -> f64 {
    let mut start = start;
    if t != followed && !(start..=start + visible).contains(&t) {
        start = t - visible / 2.0;
    }
    (start - scroll_s).clamp(0.0, (duration - visible).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::next_start;

    #[test]
    fn the_window_scrolls_and_follows_a_playhead_that_leaves_it() {
        // 60 s at 10 s visible, playhead at 5 s in view.
        assert_eq!(next_start(0.0, 5.0, 5.0, 10.0, 60.0, 0.0), 0.0);
        // Scrolling left (content moves left) shows later footage, even past the playhead.
        let s = next_start(0.0, 5.0, 5.0, 10.0, 60.0, -20.0);
        assert_eq!(s, 20.0);
        // The playhead does not move: the window stays where it was scrolled.
        assert_eq!(next_start(s, 5.0, 5.0, 10.0, 60.0, 0.0), 20.0);
        // Playback moves it: once it is out of view the window centres on it.
        assert_eq!(next_start(20.0, 5.0, 40.0, 10.0, 60.0, 0.0), 35.0);
        // Never beyond the ends.
        assert_eq!(next_start(0.0, 5.0, 5.0, 10.0, 60.0, 100.0), 0.0);
        assert_eq!(next_start(45.0, 5.0, 5.0, 10.0, 60.0, -100.0), 50.0);
        // Fully zoomed out there is nothing to scroll.
        assert_eq!(next_start(0.0, 5.0, 5.0, 60.0, 60.0, -10.0), 0.0);
    }
}
