//! Textures reused across frames: a long render asks for the same few sizes and formats
//! every frame, so each is created once and handed back after use.

use std::collections::HashMap;

type Key = (u32, u32, wgpu::TextureFormat, wgpu::TextureUsages);

/// Free textures by size, format and usage.
#[derive(Default)]
pub struct TexturePool {
    free: HashMap<Key, Vec<wgpu::Texture>>,
    created: usize,
    reused: usize,
}

/// How often the pool allocated and how often it reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolStats {
    pub created: usize,
    pub reused: usize,
}

impl TexturePool {
    /// A texture of this kind: a free one if there is one, else a new one.
    pub fn take(
        &mut self,
        device: &wgpu::Device,
        width: u32,
        height: u32,
        format: wgpu::TextureFormat,
        usage: wgpu::TextureUsages,
    ) -> wgpu::Texture {
        let key = (width, height, format, usage);
        if let Some(t) = self.free.get_mut(&key).and_then(Vec::pop) {
            self.reused += 1;
            return t;
        }
        self.created += 1;
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some("retake pooled texture"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    }

    /// Hand a texture back for reuse.
    pub fn give(&mut self, texture: wgpu::Texture) {
        let key = (
            texture.width(),
            texture.height(),
            texture.format(),
            texture.usage(),
        );
        self.free.entry(key).or_default().push(texture);
    }

    pub fn stats(&self) -> PoolStats {
        PoolStats {
            created: self.created,
            reused: self.reused,
        }
    }
}
