//! A painter that records shapes instead of painting them, with the painting calls the
//! tracks use: a view whose content did not change is drawn again from its recorded shapes
//! (an hour-long video's words, phones and waveform were laid out again every frame).

use egui::{Align2, Color32, FontId, Painter, Pos2, Rect, Shape, Stroke, StrokeKind};

/// Records what would be painted; `painter` lays out text.
pub struct ShapeRecorder<'a> {
    painter: &'a Painter,
    shapes: std::cell::RefCell<Vec<Shape>>,
}

impl<'a> ShapeRecorder<'a> {
    pub fn new(painter: &'a Painter) -> Self {
        Self {
            painter,
            shapes: std::cell::RefCell::new(Vec::new()),
        }
    }

    pub fn rect_filled(&self, rect: Rect, corner_radius: f32, fill: Color32) {
        self.shapes
            .borrow_mut()
            .push(Shape::rect_filled(rect, corner_radius, fill));
    }

    pub fn rect_stroke(&self, rect: Rect, corner_radius: f32, stroke: Stroke, kind: StrokeKind) {
        self.shapes
            .borrow_mut()
            .push(Shape::rect_stroke(rect, corner_radius, stroke, kind));
    }

    pub fn line_segment(&self, points: [Pos2; 2], stroke: Stroke) {
        self.shapes
            .borrow_mut()
            .push(Shape::line_segment(points, stroke));
    }

    /// As [`Painter::text`]: one line of `text` anchored at `pos`.
    pub fn text(
        &self,
        pos: Pos2,
        anchor: Align2,
        text: impl ToString,
        font: FontId,
        color: Color32,
    ) -> Rect {
        let galley = self.painter.layout_no_wrap(text.to_string(), font, color);
        let rect = anchor.anchor_size(pos, galley.size());
        self.shapes
            .borrow_mut()
            .push(Shape::galley(rect.min, galley, color));
        rect
    }

    pub fn finish(self) -> Vec<Shape> {
        self.shapes.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_each_call_as_one_shape_in_order() {
        let ctx = egui::Context::default();
        let mut shapes = Vec::new();
        let mut out = ctx.run_pass(egui::RawInput::default(), |ctx| {
            let painter = ctx.layer_painter(egui::LayerId::background());
            let r = ShapeRecorder::new(&painter);
            let rect = Rect::from_min_size(Pos2::ZERO, egui::vec2(10.0, 5.0));
            r.rect_filled(rect, 1.0, Color32::RED);
            r.line_segment(
                [Pos2::ZERO, Pos2::new(3.0, 3.0)],
                Stroke::new(1.0, Color32::BLUE),
            );
            let text = r.text(
                Pos2::new(50.0, 50.0),
                Align2::LEFT_CENTER,
                "word",
                FontId::proportional(11.0),
                Color32::WHITE,
            );
            assert!(text.width() > 0.0 && (text.center().y - 50.0).abs() < 0.5);
            shapes = r.finish();
        });
        out.textures_delta.clear();
        assert_eq!(shapes.len(), 3);
        assert!(matches!(shapes[0], Shape::Rect(_)));
        assert!(matches!(shapes[1], Shape::LineSegment { .. }));
        assert!(matches!(shapes[2], Shape::Text(_)));
    }
}
