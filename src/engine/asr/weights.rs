//! Reader of CTranslate2's `model.bin` (binary format version 6), the file of the
//! faster-whisper models: a spec name, then named tensors (shape, data type, raw bytes),
//! then aliases (the decoder's output projection is an alias of its token embedding).
//!
//! Float tensors (float16 or float32) are widened to `f32`; small integer scalars (head
//! counts, flags) are kept as integers. Reads the file, never writes it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::AsrError;

/// One tensor of the model, row-major.
#[derive(Debug, Clone)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// Every tensor of a `model.bin`, by name.
pub struct Weights {
    path: PathBuf,
    pub spec: String,
    tensors: HashMap<String, Tensor>,
    /// Alias → tensor name; resolved when taken (so an unused alias costs nothing).
    aliases: HashMap<String, String>,
}

const FLOAT32: u8 = 0;
const INT8: u8 = 1;
const INT16: u8 = 2;
const INT32: u8 = 3;
const FLOAT16: u8 = 4;

impl Weights {
    pub fn load(path: &Path) -> Result<Self, AsrError> {
        let bytes = std::fs::read(path).map_err(|e| AsrError::ModelUnreadable {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        Self::parse(path, &bytes)
    }

    fn parse(path: &Path, bytes: &[u8]) -> Result<Self, AsrError> {
        let damaged = |detail: String| AsrError::ModelDamaged {
            path: path.to_path_buf(),
            detail,
        };
        let mut r = Reader { bytes, at: 0 };
        let version = r.u32().ok_or_else(|| damaged("empty file".into()))?;
        if version != 6 {
            return Err(damaged(format!(
                "binary version {version}, expected 6 (CTranslate2 4.x)"
            )));
        }
        let spec = r.string().ok_or_else(|| damaged("no spec name".into()))?;
        let _revision = r.u32();
        let count = r.u32().ok_or_else(|| damaged("no tensor count".into()))?;
        let mut tensors = HashMap::new();
        for i in 0..count {
            let t = r
                .tensor()
                .ok_or_else(|| damaged(format!("tensor {i} of {count} is cut short")))?;
            let (name, tensor) = t.map_err(damaged)?;
            tensors.insert(name, tensor);
        }
        let count = r.u32().unwrap_or(0);
        let mut aliases = HashMap::new();
        for _ in 0..count {
            let (Some(alias), Some(target)) = (r.string(), r.string()) else {
                return Err(damaged("an alias is cut short".into()));
            };
            aliases.insert(alias, target);
        }
        Ok(Self {
            path: path.to_path_buf(),
            spec,
            tensors,
            aliases,
        })
    }

    /// The tensor `name`, which must have `rank` dimensions.
    pub fn take(&mut self, name: &str, rank: usize) -> Result<Tensor, AsrError> {
        let own = self.tensors.remove(name);
        let aliased = || {
            let target = self.aliases.get(name)?;
            self.tensors.get(target).cloned()
        };
        let t = own.or_else(aliased).ok_or_else(|| AsrError::ModelDamaged {
            path: self.path.clone(),
            detail: format!("it has no tensor {name}"),
        })?;
        if t.shape.len() != rank {
            return Err(AsrError::ModelDamaged {
                path: self.path.clone(),
                detail: format!("{name} has shape {:?}, expected rank {rank}", t.shape),
            });
        }
        Ok(t)
    }

    /// A scalar (e.g. `encoder/num_heads`).
    pub fn scalar(&self, name: &str) -> Result<f32, AsrError> {
        self.tensors
            .get(name)
            .and_then(|t| t.data.first().copied())
            .ok_or_else(|| AsrError::ModelDamaged {
                path: self.path.clone(),
                detail: format!("it has no scalar {name}"),
            })
    }

    pub fn has(&self, name: &str) -> bool {
        self.tensors.contains_key(name) || self.aliases.contains_key(name)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

type Parsed = Result<(String, Tensor), String>;

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A length-prefixed, NUL-terminated UTF-8 string.
    fn string(&mut self) -> Option<String> {
        let n = self.u16()? as usize;
        let raw = self.take(n)?;
        let raw = raw.strip_suffix(&[0]).unwrap_or(raw);
        Some(String::from_utf8_lossy(raw).into_owned())
    }
    fn tensor(&mut self) -> Option<Parsed> {
        let name = self.string()?;
        let rank = self.u8()? as usize;
        let mut shape = Vec::with_capacity(rank);
        for _ in 0..rank {
            shape.push(self.u32()? as usize);
        }
        let dtype = self.u8()?;
        let nbytes = self.u32()? as usize;
        let raw = self.take(nbytes)?;
        let elems: usize = shape.iter().product::<usize>().max(1);
        let width = match dtype {
            FLOAT32 | INT32 => 4,
            FLOAT16 | INT16 => 2,
            INT8 => 1,
            other => return Some(Err(format!("{name} has unknown data type {other}"))),
        };
        if elems.checked_mul(width) != Some(nbytes) {
            return Some(Err(format!(
                "{name}: {nbytes} bytes for shape {shape:?} of {width}-byte values"
            )));
        }
        let data: Vec<f32> = match dtype {
            FLOAT32 => raw
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            FLOAT16 => raw
                .chunks_exact(2)
                .map(|b| half::f16::from_bits(u16::from_le_bytes([b[0], b[1]])).to_f32())
                .collect(),
            INT32 => raw
                .chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32)
                .collect(),
            INT16 => raw
                .chunks_exact(2)
                .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32)
                .collect(),
            _ => raw.iter().map(|&b| b as i8 as f32).collect(),
        };
        Some(Ok((name, Tensor { shape, data })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&((s.len() + 1) as u16).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
        out.push(0);
    }

    fn model(version: u32, cut: usize) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&version.to_le_bytes());
        string(&mut b, "WhisperSpec");
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(&2u32.to_le_bytes());
        string(&mut b, "a/weight");
        b.push(2);
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&2u32.to_le_bytes());
        b.push(FLOAT16);
        b.extend_from_slice(&4u32.to_le_bytes());
        for v in [1.5f32, -2.0] {
            b.extend_from_slice(&half::f16::from_f32(v).to_bits().to_le_bytes());
        }
        string(&mut b, "a/num_heads");
        b.push(0);
        b.push(INT16);
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(&8i16.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        string(&mut b, "b/weight");
        string(&mut b, "a/weight");
        b.truncate(b.len() - cut);
        b
    }

    #[test]
    fn parses_tensors_scalars_and_aliases() {
        let mut w = Weights::parse(Path::new("m.bin"), &model(6, 0)).unwrap();
        assert_eq!(w.spec, "WhisperSpec");
        assert_eq!(w.scalar("a/num_heads").unwrap(), 8.0);
        let b = w.take("b/weight", 2).unwrap();
        assert_eq!(
            (b.shape.clone(), b.data.clone()),
            (vec![1, 2], vec![1.5, -2.0])
        );
        assert!(w.take("a/weight", 1).is_err(), "wrong rank is refused");
    }

    #[test]
    fn refuses_other_versions_and_cut_files() {
        let e = Weights::parse(Path::new("m.bin"), &model(5, 0))
            .err()
            .unwrap();
        assert!(e.to_string().contains("binary version 5"), "{e}");
        let e = Weights::parse(Path::new("m.bin"), &model(6, 30))
            .err()
            .unwrap();
        assert!(e.to_string().contains("m.bin"), "{e}");
    }
}
