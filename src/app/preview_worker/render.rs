//! Rendering one preview frame: the background under it, the donor when the renderer needs
//! one, the lower face re-rendered by the composer of the requested kind — into the
//! [`super::display::Display`] ring on egui's device, or read back as an image.

use std::time::Instant;

use super::state::{trace, State};
use super::{PreviewFrame, PreviewImage, PreviewRequest};
use crate::engine::compose::{FrameRequest, RendererKind};

impl State {
    /// The frame with `kind` (`None`: background only).
    pub(super) fn render(
        &mut self,
        req: &PreviewRequest,
        kind: Option<RendererKind>,
        t0: Instant,
    ) -> Result<PreviewFrame, String> {
        let slot = self.background(req.background)?;
        let donor = match kind {
            Some(RendererKind::Transfer | RendererKind::Neural) => match self.donor_of(req) {
                Some(d) => {
                    self.decode_donor(d)?;
                    self.palette.get(&d).or_else(|| self.crops.get(&d))
                }
                None => None,
            },
            _ => None,
        };
        let (_, bg) = &self.backgrounds[slot];
        if kind == Some(RendererKind::Neural) {
            let follows = self.neural_last == Some((req.revision, req.frame.wrapping_sub(1)));
            if let (false, Some(n)) = (follows, self.neural.as_mut()) {
                n.reset_history();
            }
            self.neural_last = Some((req.revision, req.frame));
        }
        let composer = match kind {
            Some(RendererKind::Composite) => self.composite.as_mut(),
            Some(RendererKind::Transfer) => self.transfer.as_mut(),
            Some(RendererKind::Neural) => self.neural.as_mut(),
            None => None,
        };
        let r = FrameRequest {
            background: req.background,
            background_rgba: &bg.pixels,
            expression: &req.expression,
            donor,
        };
        let (image, renderer) = match (self.display.as_mut(), self.rig.as_ref(), composer) {
            // On egui's device: into the next texture of the ring, the background when the
            // frame cannot be re-rendered.
            (Some(display), rig, composer) => {
                let (texture, id) = display.next_slot();
                let drawn = match (rig, composer) {
                    (Some(rig), Some(composer)) => composer
                        .render_into(rig, &r, &texture)
                        .map_err(|e| e.to_string())?,
                    _ => false,
                };
                if !drawn {
                    display.write(&texture, &bg.pixels)?;
                }
                let renderer = drawn.then_some(kind).flatten();
                let size = display.size();
                (PreviewImage::Gpu { texture: id, size }, renderer)
            }
            (None, rig, composer) => {
                let mut out = None;
                if let (Some(rig), Some(composer)) = (rig, composer) {
                    out = composer
                        .render(rig, &r)
                        .map_err(|e| e.to_string())?
                        .map(<[u8]>::to_vec);
                }
                let renderer = out.is_some().then_some(kind).flatten();
                // Video frames are opaque (alpha 255), so premultiplied is the same image,
                // without a per-pixel conversion (~8 ms at the proxy size).
                let image = egui::ColorImage::from_rgba_premultiplied(
                    [bg.width as usize, bg.height as usize],
                    out.as_deref().unwrap_or(&bg.pixels),
                );
                (PreviewImage::Cpu(image), renderer)
            }
        };
        trace(|| {
            format!(
                "rendered rev {} frame {} {kind:?} at {:.0} ms",
                req.revision,
                req.frame,
                t0.elapsed().as_secs_f64() * 1e3
            )
        });
        Ok(PreviewFrame {
            revision: req.revision,
            frame: req.frame,
            image,
            renderer,
            ms: t0.elapsed().as_secs_f64() * 1000.0,
        })
    }
}
