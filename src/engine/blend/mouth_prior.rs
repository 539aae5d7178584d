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
//!
//! Saved as one file (`retake mouth-prior -o FILE`, [`MouthPrior::save`]); installed at
//! [`installed_path`] (`--install`) it is read once per process by the planners of the
//! editor, `--render` and `retake plan` ([`MouthPrior::installed`]; the editor needs a
//! restart to see a newly installed one). The file names the source videos it was fitted on
//! (paths and SHA-256), so evaluation refuses a prior that holds the video it judges.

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
    /// Their source videos' SHA-256 (to refuse a prior that holds the video it would
    /// judge).
    pub source_sha256: Vec<String>,
    /// Usable frames it was fitted on, all recordings (long ones read at a stride).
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
    #[error("{path}: not a retake mouth prior ({detail}); make one with `retake mouth-prior -o FILE PROJECT...`")]
    BadFile { path: PathBuf, detail: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// First bytes of a prior file ([`MouthPrior::save`]).
const MAGIC: &[u8] = b"retake mouth prior 1\n";

/// Name of the installed prior in the user's data folder ([`installed_path`]).
pub const INSTALLED_FILE: &str = "mouth-prior.bin";

/// The prior file's header (JSON), followed by the mean and the weights as little-endian f32.
#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    labels: Vec<String>,
    dims: usize,
    lambda: f64,
    sources: Vec<String>,
    source_sha256: Vec<String>,
    frames: usize,
    /// Values of the weights (features × dims).
    weights: usize,
}

impl MouthPrior {
    /// Fits on `projects` (annotated, with face parameters), each its own speaker.
    pub fn from_projects(projects: &[&Project]) -> Result<Self, MouthPriorError> {
        let mut data: Vec<(Vec<CorpusPhone>, ExpressionTrack, f64, u32)> = Vec::new();
        let mut sources = Vec::new();
        let mut source_sha256 = Vec::new();
        for project in projects {
            let dir = project.dir();
            let face = ProjectFaceParams::load(dir)?
                .ok_or_else(|| MouthPriorError::NoFace(dir.to_path_buf()))?;
            let phones = super::aligned_phones(project)
                .ok_or_else(|| MouthPriorError::NotAligned(dir.to_path_buf()))?;
            let media = &project.meta.media;
            data.push((
                phones,
                deformations(&face, media.frames),
                media.fps,
                media.frames,
            ));
            sources.push(project.source_path().display().to_string());
            source_sha256.push(project.meta.source.sha256.clone());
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
            source_sha256,
            frames,
        })
    }

    /// The ridge penalty the pooled fit chose.
    pub fn lambda(&self) -> f64 {
        self.model.lambda()
    }

    /// Writes the prior to `path` (atomically): a magic line, the length of a JSON header,
    /// the header, then the mean and the weights as little-endian f32.
    pub fn save(&self, path: &std::path::Path) -> Result<(), MouthPriorError> {
        let (labels, dims, mean, weights) = self.model.parts();
        let header = serde_json::to_vec(&Header {
            labels: labels.to_vec(),
            dims,
            lambda: self.lambda(),
            sources: self.sources.clone(),
            source_sha256: self.source_sha256.clone(),
            frames: self.frames,
            weights: weights.len(),
        })
        .map_err(|e| MouthPriorError::BadFile {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&(header.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&header);
        for v in mean.iter().chain(weights) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        crate::engine::atomic::write_atomic(path, &bytes).map_err(|source| MouthPriorError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a prior [`Self::save`] wrote, checking every length.
    pub fn load(path: &std::path::Path) -> Result<Self, MouthPriorError> {
        let bad = |detail: &str| MouthPriorError::BadFile {
            path: path.to_path_buf(),
            detail: detail.to_string(),
        };
        let bytes = std::fs::read(path).map_err(|source| MouthPriorError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let rest = bytes
            .strip_prefix(MAGIC)
            .ok_or_else(|| bad("it does not start with the prior's magic line"))?;
        let (len, rest) = rest
            .split_first_chunk::<8>()
            .ok_or_else(|| bad("it ends before its header"))?;
        let len = usize::try_from(u64::from_le_bytes(*len)).unwrap_or(usize::MAX);
        if len > rest.len() {
            return Err(bad("it ends inside its header"));
        }
        let (header, values) = rest.split_at(len);
        let h: Header =
            serde_json::from_slice(header).map_err(|e| bad(&format!("its header: {e}")))?;
        let expected = h.dims.checked_add(h.weights).and_then(|n| n.checked_mul(4));
        if expected != Some(values.len()) {
            return Err(bad(&format!(
                "{} bytes of values, expected {} f32 (the mean and the weights)",
                values.len(),
                h.dims.saturating_add(h.weights)
            )));
        }
        let floats: Vec<f32> = values
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if floats.iter().any(|v| !v.is_finite()) {
            return Err(bad("it holds values that are not finite"));
        }
        let (mean, weights) = floats.split_at(h.dims);
        let model =
            MouthModel::from_parts(h.labels, h.dims, mean.to_vec(), weights.to_vec(), h.lambda)
                .ok_or_else(|| bad("its weights do not match its phonemes and dimensions"))?;
        Ok(Self {
            model,
            sources: h.sources,
            source_sha256: h.source_sha256,
            frames: h.frames,
        })
    }

    /// The prior installed for this user ([`installed_path`]), read once per process;
    /// `None` when there is none or it cannot be read (the planners then use the speaker's
    /// footage alone; the error is printed once).
    pub fn installed() -> Option<std::sync::Arc<Self>> {
        static PRIOR: std::sync::OnceLock<Option<std::sync::Arc<MouthPrior>>> =
            std::sync::OnceLock::new();
        PRIOR
            .get_or_init(|| {
                let path = installed_path()?;
                if !path.is_file() {
                    return None;
                }
                match Self::load(&path) {
                    Ok(p) => Some(std::sync::Arc::new(p)),
                    Err(e) => {
                        eprintln!("retake: the installed mouth prior is not used: {e}");
                        None
                    }
                }
            })
            .clone()
    }
}

/// `$XDG_DATA_HOME/retake/mouth-prior.bin` (default `~/.local/share/retake/…`): the prior
/// every planner of the editor and of `--render` uses, made by `retake mouth-prior --install`;
/// `None` when neither variable is set.
pub fn installed_path() -> Option<PathBuf> {
    crate::engine::data_dir::user_data_dir().map(|d| d.join(INSTALLED_FILE))
}

/// Most frames of one recording the prior is fitted on: longer recordings are read at a
/// stride. A frame's deformation is 1404 floats, so this holds a recording's share at about
/// 50 MB (an hour at 30 fps would be 500 MB). The cap (5 minutes at 30 fps) is a choice,
/// not measured: every recording here is far shorter.
const MAX_FRAMES_PER_RECORDING: u32 = 9000;

/// The usable frames' deformations `basis·δ` (model space, point-major xyz), at most
/// [`MAX_FRAMES_PER_RECORDING`] of them (evenly strided); the others are `None`.
fn deformations(face: &ProjectFaceParams, frames: u32) -> ExpressionTrack {
    let basis = face.basis();
    let dims = crate::engine::face::SHAPE_DIM;
    let stride = frames.div_ceil(MAX_FRAMES_PER_RECORDING).max(1);
    ExpressionTrack {
        dims,
        frames: (0..frames)
            .map(|i| {
                if i % stride != 0 {
                    return None;
                }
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn prior() -> MouthPrior {
        MouthPrior {
            model: MouthModel::made_up(&["AA", "IY", "M"], 6),
            sources: vec!["/videos/b.mp4".into()],
            source_sha256: vec!["ab".repeat(32)],
            frames: 900,
        }
    }

    #[test]
    fn a_saved_prior_reads_back_the_same() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.bin");
        let p = prior();
        p.save(&path).unwrap();
        assert_eq!(MouthPrior::load(&path).unwrap(), p);
    }

    /// Every way the file can be wrong is refused naming the file, never a panic: any
    /// truncation, a wrong magic line, a header that lies about the lengths, NaN values.
    #[test]
    fn broken_prior_files_are_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.bin");
        prior().save(&path).unwrap();
        let good = std::fs::read(&path).unwrap();
        let bad = dir.path().join("bad.bin");
        let refused = |bytes: &[u8]| {
            std::fs::write(&bad, bytes).unwrap();
            let e = MouthPrior::load(&bad).unwrap_err().to_string();
            assert!(
                e.contains("bad.bin") && e.contains("not a retake mouth prior"),
                "{e}"
            );
        };
        for cut in [
            0,
            5,
            MAGIC.len() + 3,
            MAGIC.len() + 20,
            good.len() / 2,
            good.len() - 1,
        ] {
            refused(&good[..cut]);
        }
        let mut wrong = good.clone();
        wrong[0] = b'R';
        refused(&wrong);
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 4]);
        refused(&longer);
        let mut nan = good.clone();
        let n = nan.len();
        nan[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        refused(&nan);
        let mut huge = good.clone();
        huge[MAGIC.len()..MAGIC.len() + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        refused(&huge);
        let missing = MouthPrior::load(&dir.path().join("none.bin"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("none.bin"), "{missing}");
    }
}
