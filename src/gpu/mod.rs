//! GPU rendering with wgpu: a device that runs headless (Mesa lavapipe on a machine without a
//! GPU, real GPUs when present) or is shared with eframe ([`GpuContext`]); the WGSL shaders
//! of `assets/shaders/` ([`shaders`]); the face-layer and lower-face composite renderer
//! ([`Compositor`]) with its texture pool and read-back.
//!
//! Knows meshes, masks and images in pixels — nothing of projects, plans or face models
//! (the engine turns those into a [`FaceDraw`]). Must not depend on any other module of ours.

mod compositor;
mod context;
mod pool;
pub mod shaders;
mod types;

pub use compositor::{Compositor, RenderedFrame};
pub use context::{GpuContext, GpuError};
pub use pool::{PoolStats, TexturePool};
pub use types::{FaceDraw, FaceShading, MaskVertex, MeshVertex, ShDraw};
