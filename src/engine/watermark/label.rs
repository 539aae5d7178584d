//! The visible label: white text (default "AI-edited", Ubuntu Light from
//! `epaint_default_fonts`, rasterized with ab_glyph) on a dark rounded box in a corner of the
//! frame, composited at the label's opacity.
//!
//! [`Label::new`] rasterizes once per (frame size, options) into a small premultiplied box;
//! [`Label::draw`] only blends that box. The text's ink height is at least
//! [`MIN_LABEL_HEIGHT_FRAC`] of the frame height and the opacity at least
//! [`MIN_LABEL_OPACITY`]: smaller (or non-finite) requests are clamped up, never honoured.
//!
//! Must not touch pixels outside [`Label::bounds`], and must not allow an invisible or empty
//! label (empty text falls back to "AI-edited").

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

use super::{check_size, WatermarkError};

/// The smallest text ink height, as a fraction of the frame height.
pub const MIN_LABEL_HEIGHT_FRAC: f32 = 0.03;
/// The smallest label opacity.
pub const MIN_LABEL_OPACITY: f32 = 0.5;
/// The largest text ink height accepted (larger requests are clamped down).
pub const MAX_LABEL_HEIGHT_FRAC: f32 = 0.25;
const DEFAULT_TEXT: &str = "AI-edited";
/// Frames with a side above this are refused (the label would be huge to rasterize).
const MAX_FRAME_SIDE: u32 = 16_384;

/// Which corner the label sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    TopLeft,
    TopRight,
    BottomLeft,
    BottomRight,
}

/// How the label looks.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelOptions {
    pub text: String,
    pub corner: Corner,
    /// Text ink height as a fraction of the frame height (at least [`MIN_LABEL_HEIGHT_FRAC`]).
    pub height_frac: f32,
    /// Opacity of box and text, 0..1 (at least [`MIN_LABEL_OPACITY`]).
    pub opacity: f32,
}

impl Default for LabelOptions {
    fn default() -> Self {
        Self {
            text: DEFAULT_TEXT.to_string(),
            corner: Corner::BottomRight,
            height_frac: 0.04,
            opacity: 0.8,
        }
    }
}

impl LabelOptions {
    /// The options as they are drawn: minimums enforced, text never empty.
    pub fn clamped(&self) -> LabelOptions {
        let text = self.text.trim();
        LabelOptions {
            text: if text.is_empty() { DEFAULT_TEXT } else { text }.to_string(),
            corner: self.corner,
            height_frac: clamp_or_min(
                self.height_frac,
                MIN_LABEL_HEIGHT_FRAC,
                MAX_LABEL_HEIGHT_FRAC,
            ),
            opacity: clamp_or_min(self.opacity, MIN_LABEL_OPACITY, 1.0),
        }
    }
}

/// `v` clamped to `[lo, hi]`; NaN becomes `lo`.
fn clamp_or_min(v: f32, lo: f32, hi: f32) -> f32 {
    if v.is_nan() {
        lo
    } else {
        v.clamp(lo, hi)
    }
}

/// Rasterized label for one frame size (options clamped to the minimums).
#[derive(Debug, Clone)]
pub struct Label {
    width: u32,
    height: u32,
    options: LabelOptions,
    /// Box position and size in the frame.
    x0: usize,
    y0: usize,
    box_w: usize,
    box_h: usize,
    /// Per box pixel: blend weight 0..=256 and the grey level blended towards.
    alpha: Vec<u16>,
    value: Vec<u8>,
    ink_height: usize,
}

/// Text coverage (0..1) on a tight ink bitmap; `solid_h` counts the rows with a pixel at
/// least half covered (the text height that is promised).
struct Ink {
    w: usize,
    h: usize,
    cov: Vec<f32>,
    solid_h: usize,
}

impl Ink {
    fn empty() -> Self {
        Ink {
            w: 0,
            h: 0,
            cov: Vec::new(),
            solid_h: 0,
        }
    }
}

fn rasterize(font: &FontRef<'_>, text: &str, px: f32) -> Ink {
    let scale = PxScale::from(px);
    let scaled = font.as_scaled(scale);
    let ascent = scaled.ascent();
    let mut caret = 0.0f32;
    let mut prev = None;
    let mut outlines = Vec::new();
    for ch in text.chars() {
        let id = scaled.glyph_id(ch);
        if let Some(p) = prev {
            caret += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale, point(caret, ascent));
        caret += scaled.h_advance(id);
        prev = Some(id);
        if let Some(outlined) = font.outline_glyph(glyph) {
            outlines.push(outlined);
        }
    }
    if outlines.is_empty() {
        return Ink::empty();
    }
    let min_x = outlines
        .iter()
        .map(|o| o.px_bounds().min.x)
        .fold(f32::INFINITY, f32::min);
    let min_y = outlines
        .iter()
        .map(|o| o.px_bounds().min.y)
        .fold(f32::INFINITY, f32::min);
    let max_x = outlines
        .iter()
        .map(|o| o.px_bounds().max.x)
        .fold(f32::NEG_INFINITY, f32::max);
    let max_y = outlines
        .iter()
        .map(|o| o.px_bounds().max.y)
        .fold(f32::NEG_INFINITY, f32::max);
    let w = (max_x - min_x).ceil().max(1.0) as usize;
    let h = (max_y - min_y).ceil().max(1.0) as usize;
    let mut cov = vec![0f32; w * h];
    for o in &outlines {
        let b = o.px_bounds();
        let (ox, oy) = ((b.min.x - min_x) as usize, (b.min.y - min_y) as usize);
        o.draw(|x, y, c| {
            let (x, y) = (ox + x as usize, oy + y as usize);
            if x < w && y < h {
                let v = &mut cov[y * w + x];
                *v = (*v + c).min(1.0);
            }
        });
    }
    // Trim rows/columns without ink (px_bounds are rounded outwards).
    let visible = |v: f32| v > 0.02;
    let rows: Vec<usize> = (0..h)
        .filter(|&y| cov[y * w..(y + 1) * w].iter().any(|&v| visible(v)))
        .collect();
    let cols: Vec<usize> = (0..w)
        .filter(|&x| (0..h).any(|y| visible(cov[y * w + x])))
        .collect();
    let (Some(&y0), Some(&y1), Some(&x0), Some(&x1)) =
        (rows.first(), rows.last(), cols.first(), cols.last())
    else {
        return Ink::empty();
    };
    let (tw, th) = (x1 - x0 + 1, y1 - y0 + 1);
    let mut out = vec![0f32; tw * th];
    for y in 0..th {
        out[y * tw..(y + 1) * tw].copy_from_slice(&cov[(y0 + y) * w + x0..(y0 + y) * w + x0 + tw]);
    }
    let solid_h = (0..th)
        .filter(|&y| out[y * tw..(y + 1) * tw].iter().any(|&v| v >= 0.5))
        .count();
    Ink {
        w: tw,
        h: th,
        cov: out,
        solid_h,
    }
}

/// Coverage of a rounded rectangle `[0,w]×[0,h]` with corner radius `r` at pixel (x, y).
fn rounded_rect_coverage(x: usize, y: usize, w: usize, h: usize, r: f32) -> f32 {
    let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
    let (w, h) = (w as f32, h as f32);
    let cx = px.clamp(r, w - r);
    let cy = py.clamp(r, h - r);
    let d = ((px - cx).powi(2) + (py - cy).powi(2)).sqrt() - r;
    (0.5 - d).clamp(0.0, 1.0)
}

impl Label {
    /// Rasterizes the label for `width`×`height` frames. `Err` when the font cannot be read or
    /// the label (at its minimum size) does not fit the frame.
    pub fn new(width: u32, height: u32, options: &LabelOptions) -> Result<Self, WatermarkError> {
        if width > MAX_FRAME_SIDE || height > MAX_FRAME_SIDE {
            return Err(WatermarkError::TooLarge { width, height });
        }
        let options = options.clamped();
        let font = FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)
            .map_err(|e| WatermarkError::Font(e.to_string()))?;
        let target = (options.height_frac * height as f32).ceil().max(1.0) as usize;
        // Size the font so the text's ink is `target` pixels high.
        let probe = rasterize(&font, &options.text, 200.0);
        let mut px = if probe.solid_h > 0 {
            200.0 * target as f32 / probe.solid_h as f32
        } else {
            target as f32
        };
        let mut ink = rasterize(&font, &options.text, px);
        for _ in 0..8 {
            if ink.solid_h >= target {
                break;
            }
            px *= 1.0 + 0.5 / target as f32 + 0.02;
            ink = rasterize(&font, &options.text, px);
        }
        if ink.h == 0 {
            return Err(WatermarkError::Font(format!(
                "no glyphs for {:?}",
                options.text
            )));
        }
        let pad = ((0.35 * ink.h as f32).round() as usize).max(2);
        let margin = ((0.5 * ink.h as f32).round() as usize).max(2);
        let (box_w, box_h) = (ink.w + 2 * pad, ink.h + 2 * pad);
        let (fw, fh) = (width as usize, height as usize);
        if box_w + 2 * margin > fw || box_h + 2 * margin > fh {
            // The label scales with its height: the largest that fits, a little under.
            let (lw, lh) = ((box_w + 2 * margin) as f32, (box_h + 2 * margin) as f32);
            let fits = options.height_frac * (fw as f32 / lw).min(fh as f32 / lh) * 0.95;
            return Err(WatermarkError::LabelTooLarge {
                label_width: lw as u32,
                label_height: lh as u32,
                width,
                height,
                height_frac: options.height_frac,
                advice: if fits >= MIN_LABEL_HEIGHT_FRAC {
                    format!(
                        "use a label size (--label-size) of {:.3} or less",
                        fits - 0.0005
                    )
                } else {
                    format!("the frame is too small for the label even at the smallest size ({MIN_LABEL_HEIGHT_FRAC})")
                },
            });
        }
        let x0 = match options.corner {
            Corner::TopLeft | Corner::BottomLeft => margin,
            Corner::TopRight | Corner::BottomRight => fw - margin - box_w,
        };
        let y0 = match options.corner {
            Corner::TopLeft | Corner::TopRight => margin,
            Corner::BottomLeft | Corner::BottomRight => fh - margin - box_h,
        };
        let radius = (0.3 * box_h as f32).min(0.5 * box_w.min(box_h) as f32);
        let mut alpha = vec![0u16; box_w * box_h];
        let mut value = vec![0u8; box_w * box_h];
        for y in 0..box_h {
            for x in 0..box_w {
                let cov_box = rounded_rect_coverage(x, y, box_w, box_h, radius);
                let text = if (pad..pad + ink.w).contains(&x) && (pad..pad + ink.h).contains(&y) {
                    ink.cov[(y - pad) * ink.w + (x - pad)]
                } else {
                    0.0
                };
                alpha[y * box_w + x] = (options.opacity * cov_box * 256.0).round() as u16;
                value[y * box_w + x] = (text * 255.0).round() as u8;
            }
        }
        Ok(Self {
            width,
            height,
            options,
            x0,
            y0,
            box_w,
            box_h,
            alpha,
            value,
            ink_height: ink.solid_h,
        })
    }

    /// Blends the label into an RGBA8 frame of the size it was made for (alpha untouched).
    pub fn draw(&self, rgba: &mut [u8]) -> Result<(), WatermarkError> {
        check_size(rgba.len(), self.width, self.height)?;
        let stride = self.width as usize * 4;
        for y in 0..self.box_h {
            let start = (self.y0 + y) * stride + self.x0 * 4;
            let row = &mut rgba[start..start + self.box_w * 4];
            let a_row = &self.alpha[y * self.box_w..(y + 1) * self.box_w];
            let v_row = &self.value[y * self.box_w..(y + 1) * self.box_w];
            for ((px, &a), &v) in row.chunks_exact_mut(4).zip(a_row).zip(v_row) {
                if a == 0 {
                    continue;
                }
                let (a, v) = (u32::from(a), u32::from(v));
                for c in &mut px[..3] {
                    *c = ((u32::from(*c) * (256 - a) + v * a + 128) >> 8) as u8;
                }
            }
        }
        Ok(())
    }

    /// The label's pixel box [x0, y0, x1, y1] (end-exclusive); nothing outside it is touched.
    pub fn bounds(&self) -> [u32; 4] {
        [
            self.x0 as u32,
            self.y0 as u32,
            (self.x0 + self.box_w) as u32,
            (self.y0 + self.box_h) as u32,
        ]
    }

    /// The options as drawn (after clamping).
    pub fn options(&self) -> &LabelOptions {
        &self.options
    }

    /// Height of the text's ink in pixels (rows with a pixel at least half covered).
    pub fn text_height(&self) -> u32 {
        self.ink_height as u32
    }
}

#[cfg(test)]
mod tests {
    use super::super::prng::SplitMix64;
    use super::*;

    fn noise_frame(w: u32, h: u32, seed: u64) -> Vec<u8> {
        let mut rng = SplitMix64::new(seed);
        (0..w * h)
            .flat_map(|_| {
                let v = rng.next_u64().to_le_bytes();
                [v[0], v[1], v[2], 255]
            })
            .collect()
    }

    #[test]
    fn options_are_clamped_up_never_down() {
        let d = LabelOptions::default();
        assert_eq!(d.text, "AI-edited");
        assert_eq!(d.corner, Corner::BottomRight);
        assert_eq!((d.height_frac, d.opacity), (0.04, 0.8));
        let low = LabelOptions {
            text: "  ".into(),
            corner: Corner::TopLeft,
            height_frac: 0.001,
            opacity: 0.1,
        }
        .clamped();
        assert_eq!(low.text, "AI-edited");
        assert_eq!(low.height_frac, MIN_LABEL_HEIGHT_FRAC);
        assert_eq!(low.opacity, MIN_LABEL_OPACITY);
        let nan = LabelOptions {
            height_frac: f32::NAN,
            opacity: f32::NAN,
            ..LabelOptions::default()
        }
        .clamped();
        assert_eq!(
            (nan.height_frac, nan.opacity),
            (MIN_LABEL_HEIGHT_FRAC, MIN_LABEL_OPACITY)
        );
        let high = LabelOptions {
            height_frac: 0.9,
            opacity: 7.0,
            ..LabelOptions::default()
        }
        .clamped();
        assert_eq!((high.height_frac, high.opacity), (0.25, 1.0));
        assert_eq!(d.clamped(), d);
    }

    #[test]
    fn draws_only_inside_its_box_and_is_big_enough() {
        for (w, h) in [(1080u32, 1920u32), (1920, 1080), (640, 360), (256, 256)] {
            for corner in [
                Corner::TopLeft,
                Corner::TopRight,
                Corner::BottomLeft,
                Corner::BottomRight,
            ] {
                let opts = LabelOptions {
                    corner,
                    height_frac: 0.0, // clamped up to 3 %
                    opacity: 0.0,     // clamped up to 50 %
                    ..LabelOptions::default()
                };
                let label = Label::new(w, h, &opts).unwrap();
                let [x0, y0, x1, y1] = label.bounds();
                assert!(x1 <= w && y1 <= h && x0 < x1 && y0 < y1);
                let (left, top) = (x0 < w / 2, y0 < h / 2);
                assert_eq!(
                    (left, top),
                    match corner {
                        Corner::TopLeft => (true, true),
                        Corner::TopRight => (false, true),
                        Corner::BottomLeft => (true, false),
                        Corner::BottomRight => (false, false),
                    }
                );
                assert!(label.text_height() as f32 >= MIN_LABEL_HEIGHT_FRAC * h as f32);
                let orig = noise_frame(w, h, 9);
                let mut f = orig.clone();
                label.draw(&mut f).unwrap();
                let mut changed_inside = 0usize;
                for y in 0..h {
                    for x in 0..w {
                        let i = ((y * w + x) * 4) as usize;
                        let inside = (x0..x1).contains(&x) && (y0..y1).contains(&y);
                        if !inside {
                            assert_eq!(f[i..i + 4], orig[i..i + 4], "{w}x{h} ({x},{y})");
                        } else if f[i..i + 3] != orig[i..i + 3] {
                            changed_inside += 1;
                        }
                        assert_eq!(f[i + 3], 255);
                    }
                }
                let area = ((x1 - x0) * (y1 - y0)) as usize;
                assert!(
                    changed_inside * 10 >= area * 9,
                    "{changed_inside} of {area}"
                );
            }
        }
    }

    #[test]
    fn text_is_legible_at_minimum_opacity() {
        let (w, h) = (640u32, 360u32);
        let opts = LabelOptions {
            opacity: 0.2,
            ..LabelOptions::default()
        };
        let label = Label::new(w, h, &opts).unwrap();
        assert_eq!(label.options().opacity, MIN_LABEL_OPACITY);
        // On white, the box darkens to about half; on black the text lights to about half.
        let mut white = vec![255u8; (w * h * 4) as usize];
        label.draw(&mut white).unwrap();
        let mut black = vec![0u8; (w * h * 4) as usize];
        for px in black.chunks_exact_mut(4) {
            px[3] = 255;
        }
        label.draw(&mut black).unwrap();
        let [x0, y0, x1, y1] = label.bounds();
        let at = |f: &[u8], x: u32, y: u32| f[((y * w + x) * 4) as usize];
        // Padding just inside the left edge, vertically centred: box only.
        let (px, py) = (x0 + 2, (y0 + y1) / 2);
        assert!((i32::from(at(&white, px, py)) - 128).abs() <= 2);
        let lit_rows = (y0..y1)
            .filter(|&y| (x0..x1).any(|x| at(&black, x, y) > 100))
            .count();
        assert!(
            lit_rows as f32 >= MIN_LABEL_HEIGHT_FRAC * h as f32,
            "{lit_rows}"
        );
        assert!((x0..x1).all(|x| at(&black, x, py) <= 128));
    }

    #[test]
    fn errors() {
        let label = Label::new(640, 360, &LabelOptions::default()).unwrap();
        assert!(matches!(
            label.draw(&mut [0u8; 16]),
            Err(WatermarkError::SizeMismatch { .. })
        ));
        let long = LabelOptions {
            text: "AI-edited with a very long explanation".into(),
            ..LabelOptions::default()
        };
        assert!(matches!(
            Label::new(120, 400, &long),
            Err(WatermarkError::LabelTooLarge { .. })
        ));
        // Too large a size is refused with the largest that fits, and that one fits.
        let big = LabelOptions {
            height_frac: 0.9,
            ..LabelOptions::default()
        };
        let e = Label::new(360, 288, &big).unwrap_err().to_string();
        let advice = e
            .split("(--label-size) of ")
            .nth(1)
            .expect("names the size that fits");
        let fits: f32 = advice.split(' ').next().unwrap().parse().unwrap();
        assert!(fits > 0.03 && fits < 0.9, "{e}");
        let ok = LabelOptions {
            height_frac: fits,
            ..LabelOptions::default()
        };
        Label::new(360, 288, &ok).unwrap();
        assert!(Label::new(0, 0, &LabelOptions::default()).is_err());
        assert!(matches!(
            Label::new(100_000, 100, &LabelOptions::default()),
            Err(WatermarkError::TooLarge { .. })
        ));
        // A single narrow glyph: the box is narrower than its corner radius would like.
        let narrow = LabelOptions {
            text: "I".into(),
            ..LabelOptions::default()
        };
        let label = Label::new(640, 360, &narrow).unwrap();
        let mut f = vec![200u8; 640 * 360 * 4];
        label.draw(&mut f).unwrap();
        assert!(label.text_height() >= 11);
    }
}
