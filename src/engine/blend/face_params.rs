//! The project's fitted face parameters as the plan's [`FrameParams`]: the temporally
//! smoothed expression δ of every usable frame (frames without a usable face give `None`, so
//! the planner refuses edits that need them).

use std::path::Path;

use super::FrameParams;
use crate::engine::face::{FaceError, FaceParams};

/// Expression vectors of a project's `face/` folder.
pub struct ProjectFaceParams {
    params: FaceParams,
}

impl ProjectFaceParams {
    /// Load `DIR/face/`; `Ok(None)` when the project has no face parameters.
    pub fn load(project_dir: &Path) -> Result<Option<Self>, FaceError> {
        let dir = project_dir.join("face");
        if !dir.join(crate::engine::face::MODEL_FILE).is_file() {
            return Ok(None);
        }
        Ok(Some(Self {
            params: FaceParams::load(&dir)?,
        }))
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
}
