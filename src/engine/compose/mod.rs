//! Rendering planned frames (sec. 3.5's input, Fig. 5): the lower face of a background frame
//! masked out and replaced by the face model at the planned pose and expression, on the GPU
//! (`gpu::Compositor`). Renderers ([`RendererKind`]):
//!
//! * `composite` — the paper's conditioning image r_i: albedo × SH-shaded mesh inside the
//!   mask, black where the mask has no mesh (mouth interior, neck). Uses no pixel of any frame
//!   inside the mask.
//! * `transfer` — a photoreal preview before any training: a donor frame's lower face (the
//!   frame whose expression best matches the planned one) warped through the mesh onto the
//!   target pose, relit by the ratio of the two frames' SH shading, feathered into the
//!   background.
//! * `neural` — the trained generator (`engine::neural`) turning the `composite` image and
//!   the `transfer` image of the same frame into a photoreal frame: both are cropped around
//!   the lower face, run through the network (recurrently, with its own last two outputs)
//!   and the result pasted back through the feathered mask. Needs a trained model
//!   ([`FrameComposer::with_neural`]) and a donor, like `transfer`.
//!
//! Must not encode, watermark or know about the CLI; export and reenact do that.

mod donor;
mod rig;

use std::path::Path;

pub use donor::{collect_crops, crop_bytes, crop_frame, DonorCrop, DonorIndex, DonorPolicy};
pub use rig::{FaceTopology, Posed, OUTER_LIPS};

use crate::engine::face::{FaceError, FaceParams, Lighting, Pose, LIGHTING_FILE, MODEL_FILE};
use crate::engine::neural::{CropBox, NeuralInputs, NeuralModel, NeuralStage};
use crate::gpu::{Compositor, FaceDraw, FaceShading, GpuContext, GpuError, ShDraw};

/// Which renderer makes the lower face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    Composite,
    #[default]
    Transfer,
    Neural,
}

impl RendererKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Composite => "composite",
            Self::Transfer => "transfer",
            Self::Neural => "neural",
        }
    }
}

impl std::str::FromStr for RendererKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "composite" => Ok(Self::Composite),
            "transfer" => Ok(Self::Transfer),
            "neural" => Ok(Self::Neural),
            _ => Err(format!(
                "unknown renderer `{s}`: expected composite, transfer or neural"
            )),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ComposeError {
    #[error(transparent)]
    Face(#[from] FaceError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(
        "{}: the project has no face parameters (face/{MODEL_FILE}); run `retake annotate` on it first — an edit cannot be rendered without them",
        dir.display()
    )]
    NoFace { dir: std::path::PathBuf },
    #[error(
        "the project has no lighting fit (face/{LIGHTING_FILE}); re-run `retake annotate` — the composite renderer shades the mesh with it"
    )]
    NoLighting,
    #[error(
        "the neural renderer needs the project's trained model (`retake train`); use --renderer transfer or composite until one exists"
    )]
    NeuralUnavailable,
    #[error(transparent)]
    Neural(#[from] crate::engine::neural::NeuralError),
}

/// Pixel box `[x0, y0, x1, y1]` around `pts` grown by `margin` × its size, in the frame.
pub fn bounds_of(
    pts: impl Iterator<Item = [f64; 3]>,
    margin: f64,
    w: u32,
    h: u32,
) -> Option<[u32; 4]> {
    rig::bounds(pts.map(|p| [p[0], p[1]]), margin, w, h)
}

/// One person's fitted face, ready to render: parameters, lighting, topologies.
pub struct FaceRig {
    pub params: FaceParams,
    pub lighting: Option<Lighting>,
    pub topology: FaceTopology,
}

impl FaceRig {
    /// The neural renderer's crop box of source frame `frame` (its smoothed pose, neutral
    /// expression); `None` without a usable face.
    pub fn crop_box(&self, frame: u32) -> Option<CropBox> {
        let pose = self.pose(frame)?;
        let neutral = Posed::new(&self.params.model, &self.topology, pose, &[]);
        CropBox::around(&neutral.pixels)
    }

    /// The rig of a project folder (`DIR/face/`).
    pub fn load(project_dir: &Path) -> Result<Self, ComposeError> {
        let dir = project_dir.join("face");
        if !dir.join(MODEL_FILE).is_file() {
            return Err(ComposeError::NoFace {
                dir: project_dir.to_path_buf(),
            });
        }
        let params = FaceParams::load(&dir)?;
        let lighting = if dir.join(LIGHTING_FILE).is_file() {
            Some(Lighting::load(&dir)?)
        } else {
            None
        };
        Ok(Self::new(params, lighting))
    }

    pub fn new(params: FaceParams, lighting: Option<Lighting>) -> Self {
        let topology = FaceTopology::new(&params.model);
        Self {
            params,
            lighting,
            topology,
        }
    }

    /// Smoothed pose of source frame `i`, when the face there was usable.
    pub fn pose(&self, i: u32) -> Option<&Pose> {
        self.params
            .smoothed
            .get(i as usize)
            .filter(|f| f.usable)
            .map(|f| &f.pose)
    }

    /// The target shape: the background frame's pose with `expression`.
    pub fn target(&self, background: u32, expression: &[f32]) -> Option<(Pose, Posed)> {
        let pose = *self.pose(background)?;
        let posed = Posed::new(&self.params.model, &self.topology, &pose, expression);
        Some((pose, posed))
    }

    /// Frame `i` as tracked (its own pose and raw expression): what its pixels show.
    pub fn observed(&self, i: u32) -> Option<Posed> {
        let f = self.params.fits.get(i as usize).filter(|f| f.usable)?;
        Some(Posed::new(
            &self.params.model,
            &self.topology,
            &f.pose,
            &f.expression,
        ))
    }

    /// γ of frame `i`, or of the nearest frame that has one.
    pub fn gamma(&self, i: u32) -> Option<&rig::Gamma> {
        let g = &self.lighting.as_ref()?.gamma;
        let i = i as usize;
        (0..g.len()).find_map(|d| {
            let after = g.get(i + d).and_then(Option::as_ref);
            let before = i
                .checked_sub(d)
                .and_then(|j| g.get(j))
                .and_then(Option::as_ref);
            after.or(before)
        })
    }
}

/// Renders planned frames of one size with one renderer.
pub struct FrameComposer {
    kind: RendererKind,
    compositor: Compositor,
    neural: Option<NeuralStage>,
    /// Output size over source size, per axis (1 unless a preview proxy).
    scale: [f32; 2],
}

/// One frame to render.
pub struct FrameRequest<'a> {
    /// Source frame used as background (its pose is the target pose).
    pub background: u32,
    pub background_rgba: &'a [u8],
    /// Planned expression δ.
    pub expression: &'a [f32],
    /// Donor frame's crop (transfer, and neural: its transfer image is an input).
    pub donor: Option<&'a DonorCrop>,
}

impl FrameComposer {
    pub fn new(
        ctx: &GpuContext,
        kind: RendererKind,
        width: u32,
        height: u32,
    ) -> Result<Self, ComposeError> {
        if kind == RendererKind::Neural {
            return Err(ComposeError::NeuralUnavailable);
        }
        Ok(Self {
            kind,
            compositor: Compositor::new(ctx, width, height)?,
            neural: None,
            scale: [1.0, 1.0],
        })
    }

    /// Render a smaller frame than the source (a preview proxy): this composer's size is
    /// `scale` × the source's, per axis; the face geometry, tracked in source pixels, is
    /// mapped onto it, and backgrounds must have the composer's size.
    pub fn with_scale(mut self, scale: [f32; 2]) -> Self {
        self.scale = scale;
        self
    }

    /// The `neural` renderer with a loaded, checked model.
    pub fn with_neural(
        ctx: &GpuContext,
        model: NeuralModel,
        width: u32,
        height: u32,
    ) -> Result<Self, ComposeError> {
        Ok(Self {
            kind: RendererKind::Neural,
            compositor: Compositor::new(ctx, width, height)?,
            neural: Some(NeuralStage::new(model)),
            scale: [1.0, 1.0],
        })
    }

    /// Mean milliseconds per generator step (ONNX Runtime only) of the neural renderer.
    pub fn model_ms(&self) -> Option<f64> {
        let n = self.neural.as_ref()?;
        (n.steps > 0).then(|| 1000.0 * n.infer_s / n.steps as f64)
    }

    /// Start a new run of frames: the neural renderer forgets its history (call at every
    /// region start and after a frame that was not rendered).
    pub fn reset_history(&mut self) {
        if let Some(n) = self.neural.as_mut() {
            n.reset();
        }
    }

    /// Compile the GPU pipelines and allocate the frame-size buffers now (see
    /// [`Compositor::prime`]): for an interactive caller whose first frame must be quick.
    pub fn prime(&mut self) -> Result<(), ComposeError> {
        Ok(self.compositor.prime()?)
    }

    pub fn kind(&self) -> RendererKind {
        self.kind
    }

    pub fn compositor_mut(&mut self) -> &mut Compositor {
        &mut self.compositor
    }

    /// The rendered frame (RGBA8), or `None` when the frame cannot be re-rendered (no usable
    /// face at the background frame, or no donor for transfer): the caller keeps the
    /// background then.
    pub fn render(
        &mut self,
        rig: &FaceRig,
        req: &FrameRequest<'_>,
    ) -> Result<Option<&[u8]>, ComposeError> {
        let Some(geometry) = self.geometry(rig, req, self.kind)? else {
            self.reset_history();
            return Ok(None);
        };
        let draw = geometry.draw(req);
        if self.neural.is_none() {
            return Ok(Some(
                self.compositor.composite(req.background_rgba, &draw)?.data,
            ));
        }
        // The neural renderer's inputs: the shaded composite r_t and the transfer image x_t
        // (the donor's real lower face on the target geometry), both cropped by one box.
        let transfer_geometry = self.geometry(rig, req, RendererKind::Transfer)?;
        let crop = rig.crop_box(req.background).map(|c| c.scaled(self.scale));
        let (Some(crop), Some(transfer_geometry)) = (crop, transfer_geometry) else {
            self.reset_history();
            return Ok(None);
        };
        let (w, h) = (self.compositor.width(), self.compositor.height());
        let composite = self
            .compositor
            .composite(req.background_rgba, &draw)?
            .data
            .to_vec();
        let mask = self.compositor.mask(&draw)?.data.to_vec();
        let transfer = self
            .compositor
            .composite(req.background_rgba, &transfer_geometry.draw(req))?
            .data
            .to_vec();
        let Some(stage) = self.neural.as_mut() else {
            return Ok(None);
        };
        let inputs = NeuralInputs {
            composite: &composite,
            transfer: &transfer,
            background: req.background_rgba,
            mask: &mask,
        };
        Ok(Some(stage.render(&inputs, w, h, &crop)?))
    }

    /// [`Self::render`] into `dest` (a texture of this composer's size, `Rgba8Unorm`,
    /// `COPY_DST`) instead of back to the CPU: the composite and transfer frames stay on the
    /// GPU (no read-back), a neural frame (made on the CPU) is uploaded. Returns whether the
    /// frame was rendered; when not, `dest` is untouched (the caller shows the background).
    pub fn render_into(
        &mut self,
        rig: &FaceRig,
        req: &FrameRequest<'_>,
        dest: &wgpu::Texture,
    ) -> Result<bool, ComposeError> {
        if self.neural.is_some() {
            let Some(rgba) = self.render(rig, req)?.map(<[u8]>::to_vec) else {
                return Ok(false);
            };
            self.compositor.upload_into(&rgba, dest)?;
            return Ok(true);
        }
        let Some(geometry) = self.geometry(rig, req, self.kind)? else {
            return Ok(false);
        };
        let draw = geometry.draw(req);
        self.compositor
            .composite_into(req.background_rgba, &draw, dest)?;
        Ok(true)
    }

    /// The mask of a frame (one byte per pixel), as the renderer uses it.
    pub fn mask(
        &mut self,
        rig: &FaceRig,
        req: &FrameRequest<'_>,
    ) -> Result<Option<Vec<u8>>, ComposeError> {
        let Some(geometry) = self.geometry(rig, req, self.kind)? else {
            return Ok(None);
        };
        let draw = geometry.draw(req);
        Ok(Some(self.compositor.mask(&draw)?.data.to_vec()))
    }

    fn geometry(
        &self,
        rig: &FaceRig,
        req: &FrameRequest<'_>,
        kind: RendererKind,
    ) -> Result<Option<Geometry>, ComposeError> {
        let Some((pose, target)) = rig.target(req.background, req.expression) else {
            return Ok(None);
        };
        let background = rig.observed(req.background);
        let (mask_vertices, mask_triangles) =
            rig::mask_geometry(&rig.topology, &target, background.as_ref(), &pose);
        let g = match kind {
            RendererKind::Composite | RendererKind::Neural => {
                let lighting = rig.lighting.as_ref().ok_or(ComposeError::NoLighting)?;
                let Some(gamma) = rig.gamma(req.background) else {
                    return Ok(None);
                };
                let mut sh = ShDraw::default();
                for (k, c) in sh.coeffs.iter_mut().enumerate() {
                    *c = [gamma[k], gamma[9 + k], gamma[18 + k]];
                }
                Geometry {
                    vertices: rig::shaded_vertices(&target, &lighting.albedo),
                    triangles: rig.topology.open.clone(),
                    mask_vertices,
                    mask_triangles,
                    shading: Shading::Shaded(sh),
                }
            }
            RendererKind::Transfer => {
                let Some(crop) = req.donor else {
                    return Ok(None);
                };
                let Some(donor) = rig.observed(crop.index) else {
                    return Ok(None);
                };
                let lights = rig.gamma(req.background).zip(rig.gamma(crop.index));
                Geometry {
                    vertices: rig::transfer_vertices(
                        &target,
                        &donor,
                        lights,
                        [crop.origin[0] as f32, crop.origin[1] as f32],
                        [crop.width, crop.height],
                    ),
                    triangles: rig.topology.filled.clone(),
                    mask_vertices,
                    mask_triangles,
                    shading: Shading::Transfer,
                }
            }
        };
        Ok(Some(g.scaled(self.scale)))
    }
}

enum Shading {
    Shaded(ShDraw),
    Transfer,
}

struct Geometry {
    vertices: Vec<crate::gpu::MeshVertex>,
    triangles: Vec<[u32; 3]>,
    mask_vertices: Vec<crate::gpu::MaskVertex>,
    mask_triangles: Vec<[u32; 3]>,
    shading: Shading,
}

impl Geometry {
    /// Source pixel positions mapped onto a frame `scale` × the source's size (positions
    /// are in frame-edge coordinates, 0..width, as the shaders take them).
    fn scaled(mut self, scale: [f32; 2]) -> Self {
        if scale == [1.0, 1.0] {
            return self;
        }
        let map = |p: &mut [f32], k: usize| p[k] *= scale[k];
        for v in &mut self.vertices {
            map(&mut v.pos, 0);
            map(&mut v.pos, 1);
        }
        for v in &mut self.mask_vertices {
            map(&mut v.pos, 0);
            map(&mut v.pos, 1);
        }
        self
    }

    fn draw<'a>(&'a self, req: &FrameRequest<'a>) -> FaceDraw<'a> {
        let (shading, fill) = match (&self.shading, req.donor) {
            (Shading::Shaded(sh), _) => (FaceShading::Shaded(*sh), [0.0, 0.0, 0.0, 1.0]),
            (Shading::Transfer, Some(c)) => (
                FaceShading::Transfer {
                    rgba: &c.rgba,
                    width: c.width,
                    height: c.height,
                },
                [0.0; 4],
            ),
            (Shading::Transfer, None) => (FaceShading::Shaded(ShDraw::default()), [0.0; 4]),
        };
        FaceDraw {
            vertices: &self.vertices,
            triangles: &self.triangles,
            shading,
            mask_vertices: &self.mask_vertices,
            mask_triangles: &self.mask_triangles,
            fill,
        }
    }
}
