//! The project's fitted face parameters as the plan's [`FrameParams`]: the temporally
//! smoothed expression δ of every usable frame (frames without a usable face give `None`, so
//! the planner refuses edits that need them).

use std::path::Path;

use super::FrameParams;
use crate::engine::face::{FaceError, FaceParams};
use crate::timeline::plan::Expression;

/// Expression vectors of a project's `face/` folder.
pub struct ProjectFaceParams {
    params: FaceParams,
    /// The usable frames' smoothed vectors, shared with the plans that use them.
    shared: Vec<Option<Expression>>,
}

impl ProjectFaceParams {
    /// Load `DIR/face/`; `Ok(None)` when the project has no face parameters.
    pub fn load(project_dir: &Path) -> Result<Option<Self>, FaceError> {
        let dir = project_dir.join("face");
        if !dir.join(crate::engine::face::MODEL_FILE).is_file() {
            return Ok(None);
        }
        let params = FaceParams::load(&dir)?;
        let shared = params
            .smoothed
            .iter()
            .map(|f| f.usable.then(|| Expression::from(f.expression.as_slice())))
            .collect();
        Ok(Some(Self { params, shared }))
    }

    /// The face model's expression basis (δ → pose-normalized deformation).
    pub fn basis(&self) -> &[Vec<f32>] {
        &self.params.model.basis
    }
}

impl FrameParams for ProjectFaceParams {
    fn dims(&self) -> usize {
        self.params.model.components()
    }

    fn expression(&self, frame: u32) -> Option<&[f32]> {
        self.params
            .smoothed
            .get(frame as usize)
            .filter(|f| f.usable)
            .map(|f| f.expression.as_slice())
    }

    fn shared_expression(&self, frame: u32) -> Option<Expression> {
        self.shared.get(frame as usize)?.clone()
    }

    fn basis(&self) -> Option<&[Vec<f32>]> {
        Some(ProjectFaceParams::basis(self))
    }
}
