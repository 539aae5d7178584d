//! Binary, versioned storage of the fitted face in a project's `face/` folder:
//! `model.bin` (identity α, expression basis, pose weights) and `frames.bin` (per-frame
//! quality, raw and filtered pose T and expression δ). Written atomically.
//!
//! Both files are little-endian: an 8-byte magic, a `u32` format version, then
//!
//! * `model.bin` (`RTKFACEM`): `u32` landmarks N, `u32` components K, `f32` explained
//!   variance, N×3 `f32` mean, N `f32` weights, K `f32` variances, K×N×3 `f32` basis.
//! * `frames.bin` (`RTKFACEF`): `u32` K, `u32` frame count, `f64` fps, then per frame:
//!   `u32` index, `u32` flags (bit 0 face, bit 1 usable, bit 2 filtered fit usable), `f32`
//!   score, then twice (raw fit, filtered fit): `f32` residual, pose (7 `f32`: rotation
//!   vector, scale, translation), δ (K `f32`).
//! * `lighting.bin` (`RTKFACEL`): `u32` landmarks N, `u32` frame count, N×3 `f32` albedo β,
//!   then per frame: `u32` 1 when γ is present (else 0 and zeros follow), `f32` colour
//!   error, 27 `f32` γ.

use std::path::{Path, PathBuf};

use super::fit::{FaceModel, FrameFit, Pose, SHAPE_DIM};
use super::lighting::{Lighting, SH_COEFFS};
use super::tracker::NUM_LANDMARKS;
use super::FaceError;

pub const MODEL_FILE: &str = "model.bin";
pub const FRAMES_FILE: &str = "frames.bin";
pub const LIGHTING_FILE: &str = "lighting.bin";
pub const FORMAT_VERSION: u32 = 1;
const LIGHTING_MAGIC: &[u8; 8] = b"RTKFACEL";
const MODEL_MAGIC: &[u8; 8] = b"RTKFACEM";
const FRAMES_MAGIC: &[u8; 8] = b"RTKFACEF";

/// Everything fitted for one video: the model and the per-frame parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceParams {
    pub model: FaceModel,
    /// Frame rate of the source, for the filters and for retiming.
    pub fps: f64,
    /// Per-frame fit as measured (quality, pose, δ).
    pub fits: Vec<FrameFit>,
    /// The same frames with pose and δ temporally filtered; what rendering should use.
    pub smoothed: Vec<FrameFit>,
}

impl FaceParams {
    /// Write `dir/model.bin` and `dir/frames.bin` (creating `dir`).
    pub fn save(&self, dir: &Path) -> Result<(), FaceError> {
        std::fs::create_dir_all(dir).map_err(|source| FaceError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        write(&dir.join(MODEL_FILE), &self.model_bytes())?;
        write(&dir.join(FRAMES_FILE), &self.frames_bytes())
    }

    /// Read what [`FaceParams::save`] wrote; every malformed input is a clear error.
    pub fn load(dir: &Path) -> Result<Self, FaceError> {
        let model_path = dir.join(MODEL_FILE);
        let frames_path = dir.join(FRAMES_FILE);
        let model = parse_model(&model_path, &read(&model_path)?)?;
        let (fps, fits, smoothed) = parse_frames(&frames_path, &read(&frames_path)?, &model)?;
        Ok(Self {
            model,
            fps,
            fits,
            smoothed,
        })
    }

    fn model_bytes(&self) -> Vec<u8> {
        let m = &self.model;
        let k = m.components();
        let mut b = Vec::with_capacity(32 + 4 * (NUM_LANDMARKS * 4 + k * (SHAPE_DIM + 1)));
        b.extend_from_slice(MODEL_MAGIC);
        put_u32(&mut b, FORMAT_VERSION);
        put_u32(&mut b, m.mean.len() as u32);
        put_u32(&mut b, k as u32);
        put_f32s(&mut b, &[m.explained]);
        m.mean.iter().for_each(|p| put_f32s(&mut b, p));
        put_f32s(&mut b, &m.weights);
        put_f32s(&mut b, &m.variances);
        m.basis.iter().for_each(|v| put_f32s(&mut b, v));
        b
    }

    fn frames_bytes(&self) -> Vec<u8> {
        let k = self.model.components();
        let mut b = Vec::new();
        b.extend_from_slice(FRAMES_MAGIC);
        put_u32(&mut b, FORMAT_VERSION);
        put_u32(&mut b, k as u32);
        put_u32(&mut b, self.fits.len() as u32);
        b.extend_from_slice(&self.fps.to_le_bytes());
        for (raw, smooth) in self.fits.iter().zip(&self.smoothed) {
            put_u32(&mut b, raw.index);
            let flags = u32::from(raw.face)
                | (u32::from(raw.usable) << 1)
                | (u32::from(smooth.usable) << 2);
            put_u32(&mut b, flags);
            put_f32s(&mut b, &[raw.score]);
            for f in [raw, smooth] {
                put_f32s(&mut b, &[f.residual]);
                put_f32s(&mut b, &pose_values(&f.pose));
                let mut d = f.expression.clone();
                d.resize(k, 0.0);
                put_f32s(&mut b, &d);
            }
        }
        b
    }
}

impl Lighting {
    /// Write `dir/lighting.bin` (creating `dir`).
    pub fn save(&self, dir: &Path) -> Result<(), FaceError> {
        std::fs::create_dir_all(dir).map_err(|source| FaceError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut b = Vec::new();
        b.extend_from_slice(LIGHTING_MAGIC);
        put_u32(&mut b, FORMAT_VERSION);
        put_u32(&mut b, self.albedo.len() as u32);
        put_u32(&mut b, self.gamma.len() as u32);
        self.albedo.iter().for_each(|a| put_f32s(&mut b, a));
        for (g, e) in self.gamma.iter().zip(&self.error) {
            put_u32(&mut b, u32::from(g.is_some()));
            put_f32s(&mut b, &[*e]);
            put_f32s(&mut b, &g.unwrap_or([0.0; SH_COEFFS]));
        }
        write(&dir.join(LIGHTING_FILE), &b)
    }

    /// Read what [`Lighting::save`] wrote.
    pub fn load(dir: &Path) -> Result<Self, FaceError> {
        let path = dir.join(LIGHTING_FILE);
        let bytes = read(&path)?;
        let mut r = Reader::new(&path, &bytes);
        r.header(LIGHTING_MAGIC)?;
        let n = r.u32("the landmark count")? as usize;
        if n != NUM_LANDMARKS {
            return Err(r.error(format!("expected {NUM_LANDMARKS} landmarks, found {n}")));
        }
        let count = r.u32("the frame count")? as usize;
        let record = 4 * (2 + SH_COEFFS);
        let expected = n * 12 + count.saturating_mul(record);
        if bytes.len().saturating_sub(r.at) != expected {
            return Err(r.error(format!(
                "{count} frames need {expected} bytes after the header, found {}",
                bytes.len().saturating_sub(r.at)
            )));
        }
        let albedo = r
            .f32s(n * 3, "the albedo")?
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let (mut gamma, mut error) = (Vec::with_capacity(count), Vec::with_capacity(count));
        for i in 0..count {
            let what = format!("frame {i}");
            let present = r.u32(&what)? != 0;
            error.push(r.f32s(1, &what)?[0]);
            let g = r.f32s(SH_COEFFS, &what)?;
            let mut arr = [0.0; SH_COEFFS];
            arr.copy_from_slice(&g);
            gamma.push(present.then_some(arr));
        }
        r.finish()?;
        Ok(Self {
            albedo,
            gamma,
            error,
        })
    }
}

fn pose_values(p: &Pose) -> [f32; 7] {
    let (r, t) = (p.rotation, p.translation);
    [r[0], r[1], r[2], p.scale, t[0], t[1], t[2]]
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), FaceError> {
    crate::engine::atomic::write_atomic(path, bytes).map_err(|source| FaceError::Write {
        path: path.to_path_buf(),
        source,
    })
}

fn read(path: &Path) -> Result<Vec<u8>, FaceError> {
    std::fs::read(path).map_err(|source| FaceError::Read {
        path: path.to_path_buf(),
        source,
    })
}

fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn put_f32s(b: &mut Vec<u8>, v: &[f32]) {
    v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
}

/// A bounds-checked little-endian reader over one file's bytes.
struct Reader<'a> {
    path: PathBuf,
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(path: &Path, bytes: &'a [u8]) -> Self {
        Self {
            path: path.to_path_buf(),
            bytes,
            at: 0,
        }
    }

    fn error(&self, detail: impl Into<String>) -> FaceError {
        FaceError::Format {
            path: self.path.clone(),
            detail: detail.into(),
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], FaceError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(self.error(format!(
                "truncated: {what} needs {n} bytes at offset {}, the file has {}",
                self.at,
                self.bytes.len()
            )));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn header(&mut self, magic: &[u8; 8]) -> Result<(), FaceError> {
        let got = self.take(8, "the magic")?;
        if got != magic {
            return Err(self.error(format!(
                "expected the magic {:?}, found {:?}",
                String::from_utf8_lossy(magic),
                String::from_utf8_lossy(got)
            )));
        }
        let version = self.u32("the format version")?;
        if version != FORMAT_VERSION {
            return Err(FaceError::Version {
                path: self.path.clone(),
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        Ok(())
    }

    fn u32(&mut self, what: &str) -> Result<u32, FaceError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f32>, FaceError> {
        let s = self.take(n.saturating_mul(4), what)?;
        Ok(s.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    fn finish(&self) -> Result<(), FaceError> {
        if self.at != self.bytes.len() {
            return Err(self.error(format!(
                "{} bytes of trailing data after offset {}",
                self.bytes.len() - self.at,
                self.at
            )));
        }
        Ok(())
    }
}

fn parse_model(path: &Path, bytes: &[u8]) -> Result<FaceModel, FaceError> {
    let mut r = Reader::new(path, bytes);
    r.header(MODEL_MAGIC)?;
    let n = r.u32("the landmark count")? as usize;
    if n != NUM_LANDMARKS {
        return Err(r.error(format!("expected {NUM_LANDMARKS} landmarks, found {n}")));
    }
    let k = r.u32("the component count")? as usize;
    if k > SHAPE_DIM {
        return Err(r.error(format!("{k} expression components; at most {SHAPE_DIM}")));
    }
    let explained = r.f32s(1, "the explained variance")?[0];
    let mean = r
        .f32s(n * 3, "the mean shape")?
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let weights = r.f32s(n, "the pose weights")?;
    let variances = r.f32s(k, "the variances")?;
    let basis = (0..k)
        .map(|i| r.f32s(SHAPE_DIM, &format!("basis vector {i}")))
        .collect::<Result<_, _>>()?;
    r.finish()?;
    Ok(FaceModel {
        mean,
        basis,
        variances,
        explained,
        weights,
    })
}

type Frames = (f64, Vec<FrameFit>, Vec<FrameFit>);

fn parse_frames(path: &Path, bytes: &[u8], model: &FaceModel) -> Result<Frames, FaceError> {
    let mut r = Reader::new(path, bytes);
    r.header(FRAMES_MAGIC)?;
    let k = r.u32("the component count")? as usize;
    if k != model.components() {
        return Err(r.error(format!(
            "{k} expression components, but {MODEL_FILE} next to it has {}",
            model.components()
        )));
    }
    let count = r.u32("the frame count")? as usize;
    let fps = f64::from_le_bytes(r.take(8, "the frame rate")?.try_into().unwrap_or([0; 8]));
    let record = 12 + 4 * 2 * (8 + k);
    if count.saturating_mul(record) != bytes.len().saturating_sub(r.at) {
        return Err(r.error(format!(
            "{count} frames of {record} bytes expected after the header, found {} bytes",
            bytes.len().saturating_sub(r.at)
        )));
    }
    let mut fits = Vec::with_capacity(count);
    let mut smoothed = Vec::with_capacity(count);
    for i in 0..count {
        let what = format!("frame {i}");
        let index = r.u32(&what)?;
        let flags = r.u32(&what)?;
        let score = r.f32s(1, &what)?[0];
        for (out, bit) in [(&mut fits, 2), (&mut smoothed, 4)] {
            let residual = r.f32s(1, &what)?[0];
            let p = r.f32s(7, &what)?;
            out.push(FrameFit {
                index,
                face: flags & 1 != 0,
                score,
                usable: flags & bit != 0,
                residual,
                pose: Pose {
                    rotation: [p[0], p[1], p[2]],
                    scale: p[3],
                    translation: [p[4], p[5], p[6]],
                },
                expression: r.f32s(k, &what)?,
            });
        }
    }
    r.finish()?;
    Ok((fps, fits, smoothed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::face::{fit_frames, FaceFrame, FitOptions, FitVideoOptions, TrackReport};

    /// A small model that needs no clip, for the storage tests.
    fn synthetic_params() -> FaceParams {
        let frames: Vec<FaceFrame> = (0..40)
            .map(|i| {
                let t = i as f32 * 0.3;
                FaceFrame {
                    index: i,
                    face: i != 7,
                    score: if i == 7 { 0.0 } else { 0.9 },
                    landmarks: if i == 7 {
                        Vec::new()
                    } else {
                        (0..NUM_LANDMARKS)
                            .map(|k| {
                                let a = k as f32 * 0.77;
                                let mouth = if k % 5 == 0 { t.sin() * 3.0 } else { 0.0 };
                                [
                                    200.0 + 60.0 * a.cos() + t,
                                    300.0 + 80.0 * a.sin() + mouth,
                                    20.0 * (a * 1.3).sin(),
                                ]
                            })
                            .collect()
                    },
                    detected: false,
                    roi: None,
                }
            })
            .collect();
        let report = TrackReport {
            source: "synthetic".into(),
            width: 400,
            height: 600,
            fps_processed: 0.0,
            frames,
        };
        let options = FitVideoOptions {
            fit: FitOptions {
                min_components: 4,
                max_components: 8,
                ..FitOptions::default()
            },
            ..FitVideoOptions::default()
        };
        fit_frames(&report, 25.0, &options).unwrap()
    }

    #[test]
    fn face_files_round_trip() {
        let params = synthetic_params();
        assert!(params.model.components() >= 1);
        assert!(!params.fits[7].usable && params.fits[8].usable);
        let dir = tempfile::tempdir().unwrap();
        let face = dir.path().join("face");
        params.save(&face).unwrap();
        let back = FaceParams::load(&face).unwrap();
        // Residual INFINITY and all other values survive bit for bit.
        assert!(back == params, "the loaded face differs from the saved one");
        let k = params.model.components();
        let model_len = std::fs::metadata(face.join(MODEL_FILE)).unwrap().len() as usize;
        assert_eq!(
            model_len,
            8 + 4 * 4 + 4 * (NUM_LANDMARKS * 4 + k * (SHAPE_DIM + 1))
        );
    }

    #[test]
    fn damaged_face_files_are_rejected_clearly() {
        let params = synthetic_params();
        let dir = tempfile::tempdir().unwrap();
        let face = dir.path().join("face");
        params.save(&face).unwrap();
        let model = std::fs::read(face.join(MODEL_FILE)).unwrap();
        let frames = std::fs::read(face.join(FRAMES_FILE)).unwrap();
        let check = |file: &str, bytes: &[u8], expect: &str| {
            std::fs::write(face.join(file), bytes).unwrap();
            let err = FaceParams::load(&face).unwrap_err();
            let msg = err.to_string();
            assert!(msg.contains(file) && msg.contains(expect), "{msg}");
            std::fs::write(face.join(MODEL_FILE), &model).unwrap();
            std::fs::write(face.join(FRAMES_FILE), &frames).unwrap();
        };
        let mut bad = model.clone();
        bad[0] = b'X';
        check(MODEL_FILE, &bad, "magic");
        let mut bad = frames.clone();
        bad[8..12].copy_from_slice(&7u32.to_le_bytes());
        check(FRAMES_FILE, &bad, "version 7");
        check(MODEL_FILE, &model[..model.len() - 3], "truncated");
        check(FRAMES_FILE, &frames[..frames.len() - 1], "frames of");
        let mut long = frames.clone();
        long.extend_from_slice(&[0; 4]);
        check(FRAMES_FILE, &long, "frames of");
        let mut bad = frames.clone();
        bad[12..16].copy_from_slice(&99u32.to_le_bytes());
        check(FRAMES_FILE, &bad, "99 expression components");
        std::fs::remove_file(face.join(FRAMES_FILE)).unwrap();
        let err = FaceParams::load(&face).unwrap_err();
        assert!(matches!(err, FaceError::Read { .. }), "{err}");
    }

    #[test]
    fn lighting_file_round_trips_and_rejects_truncation() {
        let mut g = [0.0f32; SH_COEFFS];
        g[0] = 0.8;
        g[13] = -0.25;
        let l = Lighting {
            albedo: (0..NUM_LANDMARKS)
                .map(|i| [i as f32 / 500.0, 0.5, 0.25])
                .collect(),
            gamma: vec![Some(g), None, Some(g)],
            error: vec![0.01, f32::INFINITY, 0.02],
        };
        let dir = tempfile::tempdir().unwrap();
        l.save(dir.path()).unwrap();
        assert!(Lighting::load(dir.path()).unwrap() == l);
        let path = dir.path().join(LIGHTING_FILE);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 4]).unwrap();
        let msg = Lighting::load(dir.path()).unwrap_err().to_string();
        assert!(
            msg.contains(LIGHTING_FILE) && msg.contains("3 frames need"),
            "{msg}"
        );
    }
}
