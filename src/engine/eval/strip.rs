//! The side-by-side strip of `retake eval`: for a few held-out frames, the lower face of the
//! ground truth and of every renderer, one row per frame, one labelled column per source.

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

/// Tile side in pixels.
pub const TILE: u32 = 256;
const HEADER: u32 = 28;

/// A picture being assembled (RGBA8).
pub struct Strip {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Strip {
    /// A dark canvas for `rows × columns` tiles with a header row of `labels`.
    pub fn new(rows: u32, labels: &[&str]) -> Self {
        let width = TILE * labels.len() as u32;
        let height = HEADER + TILE * rows;
        let mut s = Self {
            width,
            height,
            rgba: [24u8, 24, 24, 255].repeat((width * height) as usize),
        };
        for (k, l) in labels.iter().enumerate() {
            s.text(l, k as u32 * TILE + 8, 4, 20.0);
        }
        s
    }

    /// Put an RGB `TILE × TILE` tile at `row`, `col`.
    pub fn tile(&mut self, row: u32, col: u32, rgb: &[u8]) {
        for v in 0..TILE {
            for u in 0..TILE {
                let src = ((v * TILE + u) * 3) as usize;
                let x = col * TILE + u;
                let y = HEADER + row * TILE + v;
                let dst = ((y * self.width + x) * 4) as usize;
                if let (Some(s), true) = (rgb.get(src..src + 3), dst + 3 < self.rgba.len()) {
                    self.rgba[dst..dst + 3].copy_from_slice(s);
                }
            }
        }
    }

    /// White text with its top-left at `(x, y)`.
    pub fn text(&mut self, text: &str, x: u32, y: u32, px: f32) {
        let Ok(font) = FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT) else {
            return;
        };
        let scale = PxScale::from(px);
        let scaled = font.as_scaled(scale);
        let mut caret = x as f32;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            let glyph = id.with_scale_and_position(scale, point(caret, y as f32 + scaled.ascent()));
            caret += scaled.h_advance(id);
            let Some(outlined) = font.outline_glyph(glyph) else {
                continue;
            };
            let b = outlined.px_bounds();
            let (w, h) = (self.width, self.height);
            let rgba = &mut self.rgba;
            outlined.draw(|gx, gy, c| {
                let (px, py) = (
                    b.min.x as i64 + i64::from(gx),
                    b.min.y as i64 + i64::from(gy),
                );
                if px < 0 || py < 0 || px >= i64::from(w) || py >= i64::from(h) {
                    return;
                }
                let i = ((py as u32 * w + px as u32) * 4) as usize;
                for k in 0..3 {
                    let v = f32::from(rgba[i + k]) * (1.0 - c) + 255.0 * c;
                    rgba[i + k] = v.round().clamp(0.0, 255.0) as u8;
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_land_in_their_cells_and_labels_draw_ink() {
        let mut s = Strip::new(2, &["truth", "neural"]);
        assert_eq!((s.width, s.height), (2 * TILE, HEADER + 2 * TILE));
        let red = [200u8, 10, 10].repeat((TILE * TILE) as usize);
        s.tile(1, 1, &red);
        let at = |s: &Strip, x: u32, y: u32| s.rgba[((y * s.width + x) * 4) as usize];
        assert_eq!(at(&s, TILE + 5, HEADER + TILE + 5), 200);
        assert_eq!(at(&s, 5, HEADER + 5), 24);
        let header_ink = (0..HEADER).flat_map(|y| (0..TILE).map(move |x| (x, y)));
        assert!(
            header_ink.clone().any(|(x, y)| at(&s, x, y) > 120),
            "label drawn"
        );
    }
}
