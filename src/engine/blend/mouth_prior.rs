//! A speaker-independent prior for the mouth model (the paper's limitation 4, "transfer
//! expression parameters across individuals"): one ridge model fitted on other people's
//! recordings, from the phones around an instant to the pose-normalized deformation of the
//! 468 landmarks (model space, inter-ocular distance 1, the same for everyone), and handed to
//! a speaker's fit as what its weights are pulled towards where the speaker's own footage is
//! thin ([`super::PlanOptions::mouth_prior`]).
//!
//! Why deformations: δ is a coefficient on each person's own PCA basis, so δ of two people do
//! not compare; the deformation `basis·δ` does, and a speaker's basis is orthonormal, so the
//! prior's weights map to that speaker's δ by projection (`basis[d] · w`).
//!
//! The penalty of the pooled fit is chosen by leaving one recording (one speaker) out at a
//! time: the prior is judged by how well it predicts someone it has not seen.

use std::path::PathBuf;

use super::mouth_model::{MouthModel, Recording, LAMBDAS};
use super::{ExpressionTrack, FrameParams, ProjectFaceParams};
use crate::engine::face::FaceError;
use crate::engine::project::Project;
use crate::engine::search::CorpusPhone;

/// Other speakers' mouths, as one model in deformation space.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthPrior {
    pub(super) model: MouthModel,
    /// The recordings it was fitted on (their source paths), for reports.
    pub sources: Vec<String>,
    /// Usable frames it was fitted on, all recordings.
    pub frames: usize,
}

/// Why a prior could not be made.
#[derive(Debug, thiserror::Error)]
pub enum MouthPriorError {
    #[error("{0}: the project has no face parameters (expected a project made by `retake annotate` with face tracking)")]
    NoFace(PathBuf),
    #[error("{0}: the project's transcript is not aligned (expected phone timings from `retake annotate`)")]
    NotAligned(PathBuf),
    #[error(transparent)]
    Face(#[from] FaceError),
    #[error("the recordings {0:?} have too few usable frames to fit a mouth prior on")]
    TooLittle(Vec<String>),
}

impl MouthPrior {
    /// Fits on `projects` (annotated, with face parameters), each its own speaker.
    pub fn from_projects(projects: &[&Project]) -> Result<Self, MouthPriorError> {
        let mut data: Vec<(Vec<CorpusPhone>, ExpressionTrack, f64, u32)> = Vec::new();
        let mut sources = Vec::new();
        for project in projects {
            let dir = project.dir();
            let face = ProjectFaceParams::load(dir)?
                .ok_or_else(|| MouthPriorError::NoFace(dir.to_path_buf()))?;
            let alignment = project
                .transcript
                .alignment
                .as_ref()
                .ok_or_else(|| MouthPriorError::NotAligned(dir.to_path_buf()))?;
            let phones = alignment
                .phones
                .iter()
                .map(|p| CorpusPhone {
                    label: p.label.clone(),
                    start: p.start,
                    end: p.end,
                })
                .collect();
            let media = &project.meta.media;
            data.push((
                phones,
                deformations(&face, media.frames),
                media.fps,
                media.frames,
            ));
            sources.push(project.source_path().display().to_string());
        }
        let recordings: Vec<Recording<'_>> = data
            .iter()
            .map(|(phones, track, fps, frames)| Recording {
                phones,
                params: track,
                fps: *fps,
                frames: *frames,
            })
            .collect();
        let frames = data
            .iter()
            .map(|d| d.1.frames.iter().flatten().count())
            .sum();
        let model = MouthModel::fit_pooled(&recordings, crate::engine::face::SHAPE_DIM, &LAMBDAS)
            .ok_or_else(|| MouthPriorError::TooLittle(sources.clone()))?;
        Ok(Self {
            model,
            sources,
            frames,
        })
    }

    /// The ridge penalty the pooled fit chose.
    pub fn lambda(&self) -> f64 {
        self.model.lambda()
    }
}

/// Every usable frame's deformation `basis·δ` (model space, point-major xyz).
fn deformations(face: &ProjectFaceParams, frames: u32) -> ExpressionTrack {
    let basis = face.basis();
    let dims = crate::engine::face::SHAPE_DIM;
    ExpressionTrack {
        dims,
        frames: (0..frames)
            .map(|i| {
                let e = face.expression(i)?;
                let mut out = vec![0f32; dims];
                for (b, &d) in basis.iter().zip(e) {
                    for (o, v) in out.iter_mut().zip(b) {
                        *o += d * v;
                    }
                }
                Some(out)
            })
            .collect(),
    }
}
