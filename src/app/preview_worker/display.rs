//! Where preview frames are shown from when the editor draws with wgpu: a ring of textures
//! on eframe's own device, registered with egui, that the worker renders (composite,
//! transfer) or uploads (backgrounds, neural frames) each frame into. A frame made on the
//! GPU is drawn from there: no read-back to the CPU and no second upload by egui.
//!
//! Queue submissions are ordered, so egui reads a slot either before or after a whole
//! frame's work, never half of it. Three slots keep the slot being shown from being
//! overwritten by the next frames while the UI thread has not yet drawn it.

use eframe::egui_wgpu::RenderState;

const SLOTS: usize = 3;

pub struct Display {
    render_state: RenderState,
    slots: Vec<(wgpu::Texture, egui::TextureId)>,
    next: usize,
    size: [usize; 2],
}

impl Display {
    /// A ring of `width × height` RGBA8 textures on `render_state`'s device.
    pub fn new(render_state: RenderState, width: u32, height: u32) -> Self {
        let device = &render_state.device;
        let slots = (0..SLOTS)
            .map(|_| {
                let texture = device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("preview frame"),
                    size: wgpu::Extent3d {
                        width,
                        height,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    // egui samples user textures as Rgba8Unorm (gamma-encoded, as video is).
                    format: wgpu::TextureFormat::Rgba8Unorm,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING
                        | wgpu::TextureUsages::COPY_DST
                        | wgpu::TextureUsages::COPY_SRC,
                    view_formats: &[],
                });
                let view = texture.create_view(&Default::default());
                let id = render_state.renderer.write().register_native_texture(
                    device,
                    &view,
                    wgpu::FilterMode::Linear,
                );
                (texture, id)
            })
            .collect();
        Self {
            render_state,
            slots,
            next: 0,
            size: [width as usize, height as usize],
        }
    }

    pub fn size(&self) -> [usize; 2] {
        self.size
    }

    /// The slot for the next frame: its texture (to draw into) and egui's id of it.
    pub fn next_slot(&mut self) -> (wgpu::Texture, egui::TextureId) {
        let k = self.next;
        self.next = (k + 1) % self.slots.len();
        self.slots[k].clone()
    }

    /// Upload `rgba` (tightly packed, this ring's size) into `texture`, a slot of this ring.
    pub fn write(&self, texture: &wgpu::Texture, rgba: &[u8]) -> Result<(), String> {
        let [w, h] = self.size;
        if rgba.len() != w * h * 4 {
            return Err(format!(
                "preview frame of {} bytes, expected {w}x{h} RGBA8",
                rgba.len()
            ));
        }
        self.render_state.queue.write_texture(
            texture.as_image_copy(),
            rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(w as u32 * 4),
                rows_per_image: Some(h as u32),
            },
            texture.size(),
        );
        Ok(())
    }
}

impl Drop for Display {
    /// Unregister the textures (a restarted worker makes new ones).
    fn drop(&mut self) {
        let mut renderer = self.render_state.renderer.write();
        for (_, id) in &self.slots {
            renderer.free_texture(id);
        }
    }
}
