//! The tracks panel, aligned with the playhead: waveform, words, phonemes, visemes
//! (coloured by the 17 groups of Table 1), the edited regions of the current plan
//! (retimed vs synthesized) and the match segments of its last search (the corpus ranges
//! new words were made of; click one for where it came from). With a current plan of an
//! edit, every row is in output time, like the playhead: source words and phones where they
//! are heard (deleted ones gone, a red tick at each cut), new words and their phones where
//! the plan says them, synthesized audio as a band. Click to seek;
//! Ctrl+± or the slider zooms; the wheel (or a horizontal swipe) scrolls; the window
//! follows the playhead when it moves out of view.

use super::shape_recorder::ShapeRecorder;
use super::RetakeApp;
use crate::timeline::output_map;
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

/// What the tracks' recorded content was drawn for: the rectangle, the view (start,
/// length), the document's revision, the plan's revision, whether the waveform was there and
/// the UI scale the text was laid out at.
pub type TracksKey = [u64; 10];

/// Words narrower than this (pixels) are drawn without their text.
const MIN_LABEL_PX: f32 = 12.0;

/// Level of detail for a row of items in time order: an item that ends inside the last
/// one drawn is left out, and one narrower than a pixel is drawn a pixel wide. A row then costs at most one shape per pixel, however many items the view holds
/// (an hour-long video at full view: 10 000 words and 35 000 phones in 1000 pixels).
#[derive(Debug, Default)]
struct Thinning {
    drawn_to: Option<f32>,
}

impl Thinning {
    /// The x range to draw `left..right` at, or `None` to leave it out.
    fn admit(&mut self, left: f32, right: f32) -> Option<std::ops::RangeInclusive<f32>> {
        if self.drawn_to.is_some_and(|x| right <= x) {
            return None;
        }
        let right = right.max(left + 1.0);
        self.drawn_to = Some(right);
        Some(left..=right)
    }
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

    // With a current plan of an edit, every row is drawn in output time (where things are
    // heard, under the output playhead); otherwise output time is source time.
    let plan = app.edit_plan();
    let spans = plan.map_or_else(|| output_map::identity(duration), output_map::source_spans);
    let window = [start, start + visible];
    let font = egui::FontId::proportional(11.0);
    let synth = egui::Color32::from_rgb(190, 70, 190);

    // The words, phones and waveform as last drawn, while neither the view nor the edit
    // changed (an hour at full view is thousands of shapes to lay out).
    let key = [
        u64::from(rect.min.x.to_bits()),
        u64::from(rect.min.y.to_bits()),
        u64::from(rect.max.x.to_bits()),
        u64::from(rect.max.y.to_bits()),
        start.to_bits(),
        visible.to_bits(),
        app.doc.as_ref().map_or(u64::MAX, |d| d.revision()),
        plan.and(app.planning.done_for).unwrap_or(u64::MAX),
        u64::from(app.waveform.is_some()),
        u64::from(ui.ctx().pixels_per_point().to_bits()),
    ];
    let recorded = app
        .tracks_cache
        .borrow()
        .as_ref()
        .filter(|(k, _)| *k == key)
        .map(|(_, s)| s.clone());
    let shapes = recorded.unwrap_or_else(|| {
        let painter = ShapeRecorder::new(&painter);
        if let Some(w) = &app.waveform {
            let r = row(0.0);
            let mid = r.center().y;
            let px_s = visible / f64::from(r.width().max(1.0));
            for s in &spans {
                let (lo, hi) = (s.out_start_s.max(window[0]), s.out_end_s.min(window[1]));
                // One peak per pixel at most.
                let mut t = lo;
                while t < hi {
                    let i = ((s.src_start_s + (t - s.out_start_s)) / w.step_s) as usize;
                    if let Some(&peak) = w.peaks.get(i) {
                        let (x, h) = (x_of(t), peak * r.height() / 2.0);
                        painter.line_segment(
                            [egui::pos2(x, mid - h), egui::pos2(x, mid + h)],
                            egui::Stroke::new(1.0, egui::Color32::from_rgb(90, 170, 220)),
                        );
                    }
                    t += px_s.max(w.step_s);
                }
            }
            for a in plan.map(output_map::other_audio).unwrap_or_default() {
                let band = egui::Rect::from_x_y_ranges(x_of(a[0])..=x_of(a[1]), r.y_range());
                painter.rect_filled(band.shrink(0.5), 2.0, synth.gamma_multiply(0.35));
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
            let r = row(1.0);
            let words_seen = std::cell::RefCell::new(Thinning::default());
            let word = |span: egui::Rect, text: &str, fill: egui::Color32| {
                if span.right() < rect.left() || span.left() > rect.right() {
                    return;
                }
                let Some(xs) = words_seen.borrow_mut().admit(span.left(), span.right()) else {
                    return;
                };
                let span = egui::Rect::from_x_y_ranges(xs, span.y_range());
                painter.rect_filled(span.shrink(0.5), 2.0, fill);
                if span.width() > MIN_LABEL_PX {
                    painter.text(
                        span.left_center() + egui::vec2(2.0, 0.0),
                        egui::Align2::LEFT_CENTER,
                        text,
                        font.clone(),
                        egui::Color32::WHITE,
                    );
                }
            };
            let timed: Vec<(&str, [f64; 2])> = doc
                .original_words()
                .iter()
                .filter_map(|w| Some((w.text.as_str(), [w.start?.0, w.end?.0])))
                .collect();
            if let Some(plan) = plan {
                // Source words where they are heard; new words where the plan says them.
                for (k, [a, b]) in output_map::items_in_output(&spans, &timed, |w| w.1, window) {
                    let span = egui::Rect::from_x_y_ranges(x_of(a)..=x_of(b), r.y_range());
                    word(span, timed[k].0, egui::Color32::from_gray(55));
                }
                for (w, t) in doc.words().iter().zip(&plan.word_times) {
                    if w.start.is_none() {
                        let span =
                            egui::Rect::from_x_y_ranges(x_of(t[0])..=x_of(t[1]), r.y_range());
                        word(span, &w.text, synth);
                    }
                }
                for c in output_map::cuts(&spans, plan.duration_s) {
                    let x = x_of(c);
                    painter.line_segment(
                        [egui::pos2(x, r.top()), egui::pos2(x, r.bottom())],
                        egui::Stroke::new(2.0, egui::Color32::from_rgb(220, 60, 60)),
                    );
                }
            } else {
                // Original words still in the edit (copied words keep their times): one pass,
                // not a search per word, since this runs every frame; deleted ones in red.
                let kept: std::collections::HashSet<(u64, &str)> = doc
                    .words()
                    .iter()
                    .filter_map(|k| Some((k.start?.0.to_bits(), k.text.as_str())))
                    .collect();
                for (text, [a, b]) in &timed {
                    let span = egui::Rect::from_x_y_ranges(x_of(*a)..=x_of(*b), r.y_range());
                    let fill = if kept.contains(&(a.to_bits(), *text)) {
                        egui::Color32::from_gray(55)
                    } else {
                        egui::Color32::from_rgb(120, 40, 40)
                    };
                    word(span, text, fill);
                }
            }
            // Phones and their visemes: the source's where they are heard, and the new words'.
            let mut phones: Vec<(&str, [f64; 2])> = Vec::new();
            if let Some(alignment) = &doc.project.transcript.alignment {
                let all = &alignment.phones;
                for (k, t) in output_map::items_in_output(&spans, all, |p| [p.start, p.end], window)
                {
                    phones.push((all[k].label.as_str(), t));
                }
            }
            for m in plan
                .iter()
                .flat_map(|p| &p.regions)
                .flat_map(|r| &r.matches)
            {
                phones.extend(
                    m.query
                        .iter()
                        .map(String::as_str)
                        .zip(m.query_out_s.iter().copied()),
                );
            }
            let (r2, r3) = (row(2.0), row(3.0));
            let mut phones_seen = Thinning::default();
            for (label, [a, b]) in phones {
                if b < window[0] || a > window[1] {
                    continue;
                }
                let Some(xs) = phones_seen.admit(x_of(a), x_of(b)) else {
                    continue;
                };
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
                        label,
                        font.clone(),
                        egui::Color32::LIGHT_GRAY,
                    );
                }
                let v = viseme_of(label).unwrap_or(Viseme::SILENCE);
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
        let shapes = painter.finish();
        *app.tracks_cache.borrow_mut() = Some((key, shapes.clone()));
        shapes
    });
    painter.extend(shapes);
    if let Some(plan) = plan {
        // Edited regions of the plan where they play (copy regions omitted), each naming
        // the source footage it retimes.
        let r = row(4.0);
        for region in &plan.regions {
            let colour = match region.kind {
                RegionKind::Copy => continue,
                RegionKind::Retimed => egui::Color32::from_rgb(200, 140, 40),
                RegionKind::Synthesized => synth,
            };
            let span =
                egui::Rect::from_x_y_ranges(x_of(region.start_s)..=x_of(region.end_s), r.y_range());
            painter.rect_filled(span.shrink(0.5), 2.0, colour);
            let label = format!(
                "{:?} <- source {:.2}-{:.2} s",
                region.kind, region.source_start_s, region.source_end_s
            );
            painter.text(
                span.left_center() + egui::vec2(3.0, 0.0),
                egui::Align2::LEFT_CENTER,
                label,
                font.clone(),
                egui::Color32::BLACK,
            );
        }
    }
    // The match segments of the plan's search, where they play: which corpus range each
    // piece of new words was made of (query phones written on it; click for the details).
    let clicked = response
        .interact_pointer_pos()
        .filter(|_| response.clicked());
    let mut jump: Option<(f64, String)> = None;
    if let Some(plan) = plan {
        let r = row(5.0);
        let matches = plan.regions.iter().flat_map(|region| &region.matches);
        for (k, m) in matches.enumerate() {
            let span = egui::Rect::from_x_y_ranges(
                x_of(m.out_start_s)..=x_of(m.out_end_s).max(x_of(m.out_start_s) + 2.0),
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
                    m.out_start_s,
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
    use super::{next_start, Thinning};

    #[test]
    fn thinning_draws_at_most_one_item_per_pixel_and_keeps_wide_ones() {
        let mut t = Thinning::default();
        // 10 000 items of a tenth of a pixel each, over 1000 pixels.
        let drawn = (0..10_000)
            .filter(|&i| {
                let x = i as f32 * 0.1;
                t.admit(x, x + 0.1).is_some()
            })
            .count();
        assert!((900..=1001).contains(&drawn), "{drawn} drawn");
        let mut t = Thinning::default();
        assert_eq!(t.admit(0.0, 0.2), Some(0.0..=1.0));
        assert_eq!(t.admit(0.5, 0.9), None);
        assert_eq!(t.admit(0.9, 30.0), Some(0.9..=30.0));
        assert_eq!(t.admit(30.0, 60.0), Some(30.0..=60.0));
    }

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
