//! The viewer's state: which frame is shown and where it comes from — the source decoder
//! when there is no edit, the preview worker (re-rendered lower face) when there is — and
//! the texture egui draws it from.
//!
//! Owns the frame sources and the shown texture; reads the plan and the transport.

use super::error::AppError;
use super::media_worker::FrameSource;
use super::preview_worker::{PreviewImage, PreviewRequest, PreviewWorker};
use super::RetakeApp;
use crate::engine::compose::RendererKind;
use crate::timeline::plan::{Expression, Plan, RegionKind};

#[derive(Default)]
pub struct Viewer {
    pub frames: Option<FrameSource>,
    pub preview: Option<PreviewWorker>,
    /// The source frame the preview worker was last asked to decode ahead.
    warmed: Option<u32>,
    /// The last preview request sent (revision, output frame).
    requested: Option<(u64, u32)>,
    /// The preview shown: revision, output frame, the renderer of its lower face (`None`:
    /// background only), milliseconds from request to image.
    pub shown_preview: Option<(u64, u32, Option<RendererKind>, f64)>,
    /// Preview frames with a re-rendered lower face shown so far, and of them by transfer.
    pub rendered: u32,
    pub transfer: u32,
    /// The texture of decoded source frames and read-back previews (egui uploads them).
    texture: Option<egui::TextureHandle>,
    /// What the viewer draws: that texture, or a preview texture on egui's device.
    shown: Option<(egui::TextureId, egui::Vec2)>,
    /// Preview frames shown from egui's device (never read back) so far.
    pub on_gpu: u32,
    pub shown_frame: Option<u32>,
    /// eframe's device, shared with the preview worker (`None` under a renderer without one).
    pub gpu: Option<eframe::egui_wgpu::RenderState>,
}

impl Viewer {
    /// Frame sources for a newly opened document (the preview on `gpu` when given).
    pub fn for_document(
        doc: &super::Document,
        ctx: &egui::Context,
        gpu: Option<eframe::egui_wgpu::RenderState>,
    ) -> Self {
        let p = &doc.project;
        Self {
            frames: Some(FrameSource::spawn(
                p.source_path().to_path_buf(),
                ctx.clone(),
            )),
            preview: Some(PreviewWorker::spawn(
                p.dir().to_path_buf(),
                p.source_path().to_path_buf(),
                ctx.clone(),
                gpu.clone(),
            )),
            gpu,
            ..Self::default()
        }
    }

    /// A new preview worker (it loads a newly trained model); the old one is joined.
    pub fn restart_preview(&mut self, doc: &super::Document, ctx: &egui::Context) {
        // The old worker (and its textures) go first: the viewer must not draw a freed one.
        self.preview = None;
        self.shown = None;
        self.preview = Some(PreviewWorker::spawn(
            doc.project.dir().to_path_buf(),
            doc.project.source_path().to_path_buf(),
            ctx.clone(),
            self.gpu.clone(),
        ));
        self.requested = None;
    }

    /// The texture the viewer draws and its size in pixels.
    pub fn shown_texture(&self) -> Option<(egui::TextureId, egui::Vec2)> {
        self.shown
    }

    fn set_image(&mut self, ctx: &egui::Context, image: PreviewImage) {
        ctx.request_repaint();
        match image {
            PreviewImage::Gpu { texture, size } => {
                self.on_gpu += 1;
                self.shown = Some((texture, egui::vec2(size[0] as f32, size[1] as f32)));
            }
            PreviewImage::Cpu(image) => {
                let t = match &mut self.texture {
                    Some(t) => {
                        t.set(image, egui::TextureOptions::LINEAR);
                        t
                    }
                    None => self.texture.insert(ctx.load_texture(
                        "video-frame",
                        image,
                        egui::TextureOptions::LINEAR,
                    )),
                };
                self.shown = Some((t.id(), t.size_vec2()));
            }
        }
    }
}

impl RetakeApp {
    /// Whether the preview worker has its donor palette (photoreal previews without a seek).
    pub fn preview_donors_ready(&self) -> bool {
        self.viewer
            .preview
            .as_ref()
            .is_some_and(PreviewWorker::donor_palette_ready)
    }

    /// The texture the viewer draws and its size in pixels.
    pub fn frame_texture(&self) -> Option<(egui::TextureId, egui::Vec2)> {
        self.viewer.shown_texture()
    }

    /// Preview frames shown straight from egui's device (rendered there, never read back).
    pub fn previews_on_gpu(&self) -> u32 {
        self.viewer.on_gpu
    }

    pub fn shown_frame(&self) -> Option<u32> {
        self.viewer.shown_frame
    }

    /// The preview shown (revision, output frame, renderer, ms), when it is of an edit.
    pub fn preview_shown(&self) -> Option<(u64, u32, Option<RendererKind>, f64)> {
        self.viewer.shown_preview
    }

    /// Preview frames with a re-rendered lower face shown so far, and of them by transfer.
    pub fn preview_counts(&self) -> (u32, u32) {
        (self.viewer.rendered, self.viewer.transfer)
    }

    /// The frame under the playhead: the edited output when there is a plan of the edit,
    /// else the source.
    pub(super) fn tick_viewer(&mut self) {
        if self.shown_plan().is_some() {
            self.tick_preview();
            return;
        }
        let wanted = self.current_frame();
        let v = &mut self.viewer;
        let Some(frames) = &v.frames else { return };
        if v.shown_frame != Some(wanted) {
            frames.request(wanted);
        }
        if self.transport.rate == 0.0 && v.warmed != Some(wanted) {
            if let Some(worker) = &v.preview {
                worker.warm(wanted);
            }
            v.warmed = Some(wanted);
        }
        match frames.latest() {
            Some(Ok(f)) => {
                v.shown_frame = Some(f.index);
                v.shown_preview = None;
                v.set_image(&self.ctx, PreviewImage::Cpu(f.image));
            }
            Some(Err(problem)) => self.report(AppError::Media {
                what: "video",
                problem,
            }),
            None => {}
        }
    }

    /// The edited output under the playhead: ask the preview worker for it (re-rendered in
    /// edited regions), show what it finished.
    fn tick_preview(&mut self) {
        let (Some(plan), Some(rev)) = (self.shown_plan(), self.planning.done_for) else {
            return;
        };
        let k = ((self.transport.time_s * plan.fps).floor().max(0.0) as usize)
            .min(plan.frames.len().saturating_sub(1));
        let paused = self.transport.rate == 0.0;
        let request = plan.frames.get(k).map(|f| {
            let edited = f
                .region
                .and_then(|r| plan.regions.iter().find(|x| x.id == r))
                .is_some_and(|r| r.kind != RegionKind::Copy);
            PreviewRequest {
                revision: rev,
                frame: k as u32,
                background: f.background.0,
                expression: f.expression.clone(),
                edited,
            }
        });
        let v = &mut self.viewer;
        let Some(worker) = &v.preview else { return };
        if let Some(req) = request {
            let bg = req.background;
            // Paused: decode the source around this frame's background, for the next edit
            // (sent before the frame request: a warm message drops older requests).
            if paused && v.warmed != Some(bg) {
                worker.warm(bg);
                v.warmed = Some(bg);
                v.requested = None;
            }
            let want = (rev, req.frame);
            if v.requested != Some(want) {
                worker.request(req);
                v.requested = Some(want);
            }
        }
        match worker.latest() {
            Some(Ok(p)) => {
                v.shown_frame = Some(p.frame);
                v.shown_preview = Some((p.revision, p.frame, p.renderer, p.ms));
                match p.renderer {
                    Some(RendererKind::Transfer) => {
                        v.rendered += 1;
                        v.transfer += 1;
                    }
                    Some(_) => v.rendered += 1,
                    None => {}
                }
                v.set_image(&self.ctx, p.image);
            }
            Some(Err(problem)) => self.report(AppError::Media {
                what: "preview",
                problem,
            }),
            None => {}
        }
    }
}

/// (background, expression) of every frame in an edited region of `plan`.
pub fn edited_frames(plan: &Plan) -> Vec<(u32, Expression)> {
    plan.frames
        .iter()
        .filter(|f| {
            f.region
                .and_then(|r| plan.regions.iter().find(|x| x.id == r))
                .is_some_and(|r| r.kind != RegionKind::Copy)
        })
        .map(|f| (f.background.0, f.expression.clone()))
        .collect()
}
