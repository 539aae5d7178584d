//! Live preview of an edit: a worker thread that renders the planned output frame under the
//! playhead with the GPU renderers (`engine::compose`, on its own headless device) — the
//! lower face re-rendered for edited frames, the retimed background elsewhere. The newest
//! request wins; results come back over a channel, so the UI thread never waits.
//!
//! Preview frames are shown in the editor only; they carry no watermark because they never
//! leave the program (export watermarks every synthesized frame).

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::Instant;

use crate::engine::compose::{
    crop_frame, DonorIndex, DonorPolicy, FaceRig, FrameComposer, FrameRequest, RendererKind,
};
use crate::engine::media::{RgbaConverter, VideoReader};
use crate::gpu::GpuContext;

/// One output frame to preview.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewRequest {
    /// Document revision of the plan this frame is from.
    pub revision: u64,
    /// Output frame index.
    pub frame: u32,
    /// Source frame shown as background.
    pub background: u32,
    /// Planned expression (empty: show the background as it is).
    pub expression: Vec<f32>,
    /// Whether the frame is in an edited region (re-rendered).
    pub edited: bool,
}

pub struct PreviewFrame {
    pub revision: u64,
    pub frame: u32,
    pub image: egui::ColorImage,
    /// Whether the lower face was re-rendered (false: background only).
    pub rendered: bool,
    /// From taking the request to the finished image, milliseconds.
    pub ms: f64,
}

pub struct PreviewWorker {
    requests: Sender<PreviewRequest>,
    frames: Receiver<Result<PreviewFrame, String>>,
}

struct State {
    rig: Option<FaceRig>,
    composer: Option<FrameComposer>,
    donors: Option<DonorIndex>,
    bg: VideoReader,
    donor_reader: VideoReader,
    conv: RgbaConverter,
    renderer: RendererKind,
}

impl State {
    fn open(
        project: &std::path::Path,
        video: &std::path::Path,
        renderer: RendererKind,
    ) -> Result<Self, String> {
        let bg = VideoReader::open(video).map_err(|e| e.to_string())?;
        let donor_reader = VideoReader::open(video).map_err(|e| e.to_string())?;
        let (w, h) = (bg.info().width, bg.info().height);
        let rig = FaceRig::load(project).ok();
        let composer = match &rig {
            Some(_) => {
                let gpu = GpuContext::headless().map_err(|e| e.to_string())?;
                Some(FrameComposer::new(&gpu, renderer, w, h).map_err(|e| e.to_string())?)
            }
            None => None,
        };
        let donors = rig.as_ref().map(DonorIndex::new);
        Ok(Self {
            rig,
            composer,
            donors,
            bg,
            donor_reader,
            conv: RgbaConverter::default(),
            renderer,
        })
    }

    fn render(&mut self, req: &PreviewRequest) -> Result<PreviewFrame, String> {
        let t0 = Instant::now();
        let frame = self
            .bg
            .frame_at(req.background)
            .map_err(|e| e.to_string())?;
        let bg = self
            .conv
            .convert(&frame, u32::MAX)
            .map_err(|e| e.to_string())?;
        let mut out: Option<Vec<u8>> = None;
        if let (true, false, Some(rig), Some(composer)) = (
            req.edited,
            req.expression.is_empty(),
            self.rig.as_ref(),
            self.composer.as_mut(),
        ) {
            let donor = match (self.renderer, &self.donors) {
                (RendererKind::Transfer, Some(index)) => index
                    .choose(
                        rig,
                        &req.expression,
                        req.background,
                        &DonorPolicy::default(),
                    )
                    .map(|d| crop_frame(&mut self.donor_reader, &mut self.conv, rig, d))
                    .transpose()
                    .map_err(|e| e.to_string())?
                    .flatten(),
                _ => None,
            };
            let r = FrameRequest {
                background: req.background,
                background_rgba: &bg.pixels,
                expression: &req.expression,
                donor: donor.as_ref(),
            };
            out = composer
                .render(rig, &r)
                .map_err(|e| e.to_string())?
                .map(<[u8]>::to_vec);
        }
        let rendered = out.is_some();
        let pixels = out.unwrap_or(bg.pixels);
        let image = egui::ColorImage::from_rgba_unmultiplied(
            [bg.width as usize, bg.height as usize],
            &pixels,
        );
        Ok(PreviewFrame {
            revision: req.revision,
            frame: req.frame,
            image,
            rendered,
            ms: t0.elapsed().as_secs_f64() * 1000.0,
        })
    }
}

impl PreviewWorker {
    /// A worker for the project at `project` (its source `video`), rendering with `renderer`.
    pub fn spawn(
        project: PathBuf,
        video: PathBuf,
        renderer: RendererKind,
        repaint: egui::Context,
    ) -> Self {
        let (req_tx, req_rx) = channel::<PreviewRequest>();
        let (out_tx, out_rx) = channel();
        std::thread::spawn(move || {
            let mut state = match State::open(&project, &video, renderer) {
                Ok(s) => s,
                Err(e) => {
                    let _ = out_tx.send(Err(format!("preview: {e}")));
                    return;
                }
            };
            while let Ok(mut req) = req_rx.recv() {
                while let Ok(newer) = req_rx.try_recv() {
                    req = newer;
                }
                let result = state.render(&req);
                if out_tx.send(result).is_err() {
                    return;
                }
                repaint.request_repaint();
            }
        });
        Self {
            requests: req_tx,
            frames: out_rx,
        }
    }

    pub fn request(&self, req: PreviewRequest) {
        let _ = self.requests.send(req);
    }

    /// The newest finished preview since the last call, if any.
    pub fn latest(&self) -> Option<Result<PreviewFrame, String>> {
        self.frames.try_iter().last()
    }
}
