//! One output frame of an export, made: the source frame untouched outside edited
//! segments, or the renderer's frame (or the background where it could not draw a face)
//! with the label and mark inside them. Shared by the full re-encode and smart rendering,
//! so both paths produce the same pixels.

use std::collections::{BTreeSet, HashMap};
use std::time::Instant;

use super::source::BackgroundFrames;
use super::writer::Marker;
use super::ExportError;
use crate::engine::compose::{
    collect_crops, ComposeError, DonorCrop, DonorIndex, DonorPolicy, FaceRig, FrameComposer,
    FrameRequest, RendererKind,
};
use crate::engine::job::JobContext;
use crate::engine::media::VideoFrame;
use crate::engine::project::Project;
use crate::gpu::GpuContext;
use crate::timeline::plan::Plan;

/// A made frame, ready for an encoder.
pub(crate) enum Made {
    /// The decoded source frame, unchanged.
    Source(VideoFrame),
    /// Rendered or labelled RGBA8 pixels.
    Rgba(Vec<u8>),
}

/// The GPU compositor of `renderer`, when there are synthesized `segments` to render.
fn open_composer(
    project: &Project,
    segments: &[(usize, usize)],
    renderer: RendererKind,
    (w, h): (u32, u32),
) -> Result<Option<FrameComposer>, ExportError> {
    if segments.is_empty() {
        return Ok(None);
    }
    let gpu = GpuContext::headless()?;
    Ok(Some(match renderer {
        RendererKind::Neural => {
            let model =
                crate::engine::neural::load_for_project(project.dir(), &project.meta.source.sha256)
                    .map_err(ComposeError::from)?;
            FrameComposer::with_neural(&gpu, model, w, h)?
        }
        kind => FrameComposer::new(&gpu, kind, w, h)?,
    }))
}

/// The synthesized segment of each of `frames` output frames.
pub(crate) fn frame_segments(frames: usize, segments: &[(usize, usize)]) -> Vec<Option<usize>> {
    let mut in_segment = vec![None; frames];
    for (s, &(a, b)) in segments.iter().enumerate() {
        if let Some(run) = in_segment.get_mut(a..b) {
            run.iter_mut().for_each(|x| *x = Some(s));
        }
    }
    in_segment
}

pub(crate) struct FrameMaker<'a> {
    pub frames: BackgroundFrames,
    pub rig: Option<&'a FaceRig>,
    pub composer: Option<FrameComposer>,
    pub donor_of: Vec<Option<u32>>,
    pub crops: HashMap<u32, DonorCrop>,
    /// The synthesized segment of each output frame.
    pub in_segment: Vec<Option<usize>>,
    pub marker: &'a Marker,
    /// Edited frames the renderer could not redraw.
    pub kept: u32,
    pub render_s: f64,
    pub watermark_s: f64,
    /// Seconds spent choosing and decoding donor frames.
    pub donors_s: f64,
}

impl<'a> FrameMaker<'a> {
    /// The maker of `plan`'s frames, whose synthesized `segments` `renderer` draws: donors
    /// chosen and decoded (transfer and neural), the GPU compositor opened when there is
    /// something to render.
    pub fn new(
        project: &Project,
        rig: Option<&'a FaceRig>,
        marker: &'a Marker,
        plan: &Plan,
        segments: &[(usize, usize)],
        renderer: RendererKind,
        ctx: &JobContext,
    ) -> Result<Self, ExportError> {
        let (w, h) = (project.meta.media.width, project.meta.media.height);
        // Donors for transfer (and neural, whose input includes the transfer image): one
        // per edited frame, decoded once in file order — on a thread of their own while the
        // GPU is set up here.
        let t = Instant::now();
        let mut donor_of = vec![None; plan.frames.len()];
        let mut needed = BTreeSet::new();
        let wants_donors = matches!(renderer, RendererKind::Transfer | RendererKind::Neural);
        if let (Some(rig), true) = (rig, wants_donors) {
            let policy = DonorPolicy::near_edit(plan.source_fps.as_f64());
            let centres: BTreeSet<u32> = segments
                .iter()
                .flat_map(|&(a, b)| plan.frames[a..b.min(plan.frames.len())].iter())
                .map(|f| f.background.0)
                .collect();
            // Only the frames the window can reach are indexed.
            let index = DonorIndex::near(rig, &centres, policy.within.unwrap_or(u32::MAX));
            for &(a, b) in segments {
                for (k, f) in plan.frames.iter().enumerate().take(b).skip(a) {
                    if f.expression.is_empty() {
                        continue;
                    }
                    let d = index.choose(rig, &f.expression, f.background.0, &policy);
                    donor_of[k] = d;
                    needed.extend(d);
                }
            }
        }
        let donor_ctx = ctx.sub(0.1, 0.15);
        let (crops, composer, donors_s) = std::thread::scope(|scope| {
            let donors = scope.spawn(|| -> Result<(HashMap<u32, DonorCrop>, f64), ExportError> {
                let crops = match rig {
                    Some(rig) if !needed.is_empty() => {
                        collect_crops(project.source_path(), rig, &needed, &donor_ctx)?
                    }
                    _ => HashMap::new(),
                };
                Ok((crops, t.elapsed().as_secs_f64()))
            });
            let composer = open_composer(project, segments, renderer, (w, h));
            let donors = donors.join().unwrap_or_else(|_| {
                Err(ExportError::Write {
                    path: project.source_path().to_path_buf(),
                    detail: "the donor frames' decoder stopped unexpectedly".into(),
                })
            });
            donors.and_then(|(crops, s)| Ok((crops, composer?, s)))
        })?;
        ctx.check_cancelled()?;
        let in_segment = frame_segments(plan.frames.len(), segments);
        Ok(Self {
            frames: BackgroundFrames::open(project.source_path())?,
            rig,
            composer,
            donor_of,
            crops,
            in_segment,
            marker,
            kept: 0,
            render_s: 0.0,
            watermark_s: 0.0,
            donors_s,
        })
    }

    /// Output frame `k` of `plan`.
    pub fn make(&mut self, plan: &Plan, k: usize) -> Result<Made, ExportError> {
        let Some(f) = plan.frames.get(k) else {
            return Err(ExportError::Write {
                path: "plan".into(),
                detail: format!("output frame {k} is past the plan's end"),
            });
        };
        let segment = self.in_segment.get(k).copied().flatten();
        match (segment, self.rig, self.composer.as_mut()) {
            (Some(segment), Some(rig), Some(composer)) => {
                if k == 0 || self.in_segment.get(k - 1).copied().flatten() != Some(segment) {
                    composer.reset_history();
                }
                let rgba = self.frames.rgba(f.background.0)?;
                let t = Instant::now();
                let req_frame = FrameRequest {
                    background: f.background.0,
                    background_rgba: rgba,
                    expression: &f.expression,
                    donor: self.donor_of[k].and_then(|d| self.crops.get(&d)),
                };
                let rendered = if f.expression.is_empty() {
                    None
                } else {
                    composer.render(rig, &req_frame)?.map(<[u8]>::to_vec)
                };
                self.render_s += t.elapsed().as_secs_f64();
                let mut pixels = match rendered {
                    Some(p) => p,
                    None => {
                        self.kept += 1;
                        rgba.to_vec()
                    }
                };
                let t = Instant::now();
                self.marker.mark(&mut pixels, segment)?;
                self.watermark_s += t.elapsed().as_secs_f64();
                Ok(Made::Rgba(pixels))
            }
            _ if self.marker.labels_whole_video() => {
                let mut pixels = self.frames.rgba(f.background.0)?.to_vec();
                let t = Instant::now();
                self.marker.label_only(&mut pixels)?;
                self.watermark_s += t.elapsed().as_secs_f64();
                Ok(Made::Rgba(pixels))
            }
            _ => Ok(Made::Source(self.frames.frame(f.background.0)?)),
        }
    }
}
