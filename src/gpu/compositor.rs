//! The compositor: per frame, the face layer (mesh with depth, shaded or transferred) into a
//! pooled texture, then the mask geometry blended onto the uploaded background, then a
//! read-back of the result. Pixels outside the mask are never written, so they are the
//! background's bytes exactly.

use wgpu::util::DeviceExt;

use super::context::{GpuContext, GpuError};
use super::pool::{PoolStats, TexturePool};
use super::shaders;
use super::types::{FaceDraw, FaceShading, MaskVertex, MeshVertex};

const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const MASK: wgpu::TextureFormat = wgpu::TextureFormat::R8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const FACE_UNIFORM_BYTES: u64 = 16 + 9 * 16;
const BLEND_UNIFORM_BYTES: u64 = 32;

/// A frame read back from the GPU: tightly packed RGBA8 (or R8 for masks).
#[derive(Debug, Clone, Copy)]
pub struct RenderedFrame<'a> {
    pub data: &'a [u8],
    pub width: u32,
    pub height: u32,
}

/// Renders lower-face composites of one frame size.
pub struct Compositor {
    ctx: GpuContext,
    width: u32,
    height: u32,
    shaded: wgpu::RenderPipeline,
    transfer: wgpu::RenderPipeline,
    blend: wgpu::RenderPipeline,
    mask: wgpu::RenderPipeline,
    face_layout: wgpu::BindGroupLayout,
    blend_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    face_uniform: wgpu::Buffer,
    blend_uniform: wgpu::Buffer,
    pool: TexturePool,
    readback: Option<wgpu::Buffer>,
    out: Vec<u8>,
}

fn face_vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 5] = wgpu::vertex_attr_array![
        0 => Float32x3, 1 => Float32x3, 2 => Float32x3, 3 => Float32x2, 4 => Float32x3
    ];
    wgpu::VertexBufferLayout {
        array_stride: (MeshVertex::FLOATS * 4) as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &ATTRS,
    }
}

fn mask_vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 2] =
        wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32];
    wgpu::VertexBufferLayout {
        array_stride: 12,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &ATTRS,
    }
}

fn uniform_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn texture_entry(binding: u32, filterable: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

struct PipelineSpec<'a> {
    label: &'a str,
    module: &'a wgpu::ShaderModule,
    layout: &'a wgpu::PipelineLayout,
    vertex: (&'a str, wgpu::VertexBufferLayout<'a>),
    fragment: &'a str,
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
    depth: bool,
}

fn pipeline(device: &wgpu::Device, spec: PipelineSpec<'_>) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(spec.label),
        layout: Some(spec.layout),
        vertex: wgpu::VertexState {
            module: spec.module,
            entry_point: Some(spec.vertex.0),
            compilation_options: Default::default(),
            buffers: &[Some(spec.vertex.1)],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: spec.depth.then(|| wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: spec.module,
            entry_point: Some(spec.fragment),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: spec.format,
                blend: spec.blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A render pass drawing into `view` alone (no depth), loading or clearing it first.
fn color_pass<'e>(
    enc: &'e mut wgpu::CommandEncoder,
    label: &str,
    view: &'e wgpu::TextureView,
    load: wgpu::LoadOp<wgpu::Color>,
) -> wgpu::RenderPass<'e> {
    enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load,
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

/// Draw indexed `buffers` with `pipeline` and bind group 0.
fn draw(
    pass: &mut wgpu::RenderPass<'_>,
    pipeline: &wgpu::RenderPipeline,
    group: &wgpu::BindGroup,
    buffers: &Option<(wgpu::Buffer, wgpu::Buffer, u32)>,
) {
    if let Some((vb, ib, n)) = buffers {
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.set_vertex_buffer(0, vb.slice(..));
        pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..*n, 0, 0..1);
    }
}

/// Bytes per row of a read-back buffer: a multiple of 256, as wgpu requires.
fn padded_row(bytes: u32) -> u32 {
    bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

fn floats_bytes(f: &[f32]) -> &[u8] {
    bytemuck::cast_slice(f)
}

fn check_indices(triangles: &[[u32; 3]], vertices: usize) -> Result<(), GpuError> {
    match triangles
        .iter()
        .flatten()
        .find(|&&i| i as usize >= vertices)
    {
        Some(&index) => Err(GpuError::BadIndex { index, vertices }),
        None => Ok(()),
    }
}

impl Compositor {
    /// A compositor for `width × height` frames on `ctx`'s device.
    pub fn new(ctx: &GpuContext, width: u32, height: u32) -> Result<Self, GpuError> {
        let max = ctx.max_texture_side();
        if width == 0 || height == 0 || width > max || height > max {
            return Err(GpuError::FrameSize { width, height, max });
        }
        let device = &ctx.device;
        let face_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("face.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::FACE.into()),
        });
        let blend_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mask_blend.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::MASK_BLEND.into()),
        });
        let both = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let face_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("face"),
            entries: &[
                uniform_entry(0, both),
                texture_entry(1, true),
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let blend_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("blend"),
            entries: &[uniform_entry(0, both), texture_entry(1, false)],
        });
        let face_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("face"),
            bind_group_layouts: &[Some(&face_layout)],
            immediate_size: 0,
        });
        let blend_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("blend"),
            bind_group_layouts: &[Some(&blend_layout)],
            immediate_size: 0,
        });
        let face_spec = |label, fragment| PipelineSpec {
            label,
            module: &face_module,
            layout: &face_pl,
            vertex: ("vs_mesh", face_vertex_layout()),
            fragment,
            format: COLOR,
            blend: None,
            depth: true,
        };
        let shaded = pipeline(device, face_spec("face shaded", "fs_shaded"));
        let transfer = pipeline(device, face_spec("face transfer", "fs_transfer"));
        let blend = pipeline(
            device,
            PipelineSpec {
                label: "mask blend",
                module: &blend_module,
                layout: &blend_pl,
                vertex: ("vs_mask", mask_vertex_layout()),
                fragment: "fs_blend",
                format: COLOR,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                depth: false,
            },
        );
        let mask = pipeline(
            device,
            PipelineSpec {
                label: "mask",
                module: &blend_module,
                layout: &blend_pl,
                vertex: ("vs_mask", mask_vertex_layout()),
                fragment: "fs_mask",
                format: MASK,
                blend: None,
                depth: false,
            },
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("donor"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            ..Default::default()
        });
        let uniform = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Ok(Self {
            face_uniform: uniform("face uniform", FACE_UNIFORM_BYTES),
            blend_uniform: uniform("blend uniform", BLEND_UNIFORM_BYTES),
            ctx: ctx.clone(),
            width,
            height,
            shaded,
            transfer,
            blend,
            mask,
            face_layout,
            blend_layout,
            sampler,
            pool: TexturePool::default(),
            readback: None,
            out: Vec::new(),
        })
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Frame width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Frame height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn adapter(&self) -> &str {
        &self.ctx.adapter
    }

    pub fn pool_stats(&self) -> PoolStats {
        self.pool.stats()
    }

    /// Draw one small face through every pipeline (shaded and transfer composites, mask) so
    /// the driver compiles its shaders and the frame-size textures and read-back buffer are
    /// allocated now, not on the first real frame (on lavapipe the first composite costs
    /// ~60 ms more than the next ones). The output of the drawing is discarded.
    pub fn prime(&mut self) -> Result<(), GpuError> {
        let (w, h) = (self.width as f32, self.height as f32);
        let corner = |x: f32, y: f32| MeshVertex {
            pos: [x * w, y * h, 0.0],
            normal: [0.0, 0.0, -1.0],
            albedo: [0.5; 3],
            uv: [x, y],
            gain: [1.0; 3],
        };
        let vertices = [corner(0.4, 0.4), corner(0.6, 0.4), corner(0.5, 0.6)];
        let mask_vertices: Vec<MaskVertex> = vertices
            .iter()
            .map(|v| MaskVertex {
                pos: [v.pos[0], v.pos[1]],
                alpha: 1.0,
            })
            .collect();
        let triangles = [[0, 1, 2]];
        let background = vec![0u8; self.width as usize * self.height as usize * 4];
        let donor = [128u8; 2 * 2 * 4];
        let shadings = [
            FaceShading::Shaded(Default::default()),
            FaceShading::Transfer {
                rgba: &donor,
                width: 2,
                height: 2,
            },
        ];
        for shading in shadings {
            let face = FaceDraw {
                vertices: &vertices,
                triangles: &triangles,
                shading,
                mask_vertices: &mask_vertices,
                mask_triangles: &triangles,
                fill: [0.0; 4],
            };
            self.composite(&background, &face)?;
            self.mask(&face)?;
        }
        Ok(())
    }

    fn check_image(&self, what: &'static str, rgba: &[u8], w: u32, h: u32) -> Result<(), GpuError> {
        let expected = w as usize * h as usize * 4;
        if rgba.len() != expected || w == 0 || h == 0 {
            return Err(GpuError::ImageSize {
                what,
                got: rgba.len(),
                expected,
                width: w,
                height: h,
            });
        }
        let max = self.ctx.max_texture_side();
        if w > max || h > max {
            return Err(GpuError::FrameSize {
                width: w,
                height: h,
                max,
            });
        }
        Ok(())
    }

    fn upload(&self, texture: &wgpu::Texture, rgba: &[u8]) {
        self.ctx.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(texture.width() * 4),
                rows_per_image: Some(texture.height()),
            },
            texture.size(),
        );
    }

    fn face_uniform_bytes(&self, face: &FaceDraw<'_>) -> Vec<f32> {
        let (mut zmin, mut zmax) = (f32::MAX, f32::MIN);
        for v in face.vertices {
            zmin = zmin.min(v.pos[2]);
            zmax = zmax.max(v.pos[2]);
        }
        let span = (zmax - zmin).max(1e-3);
        // Leave a margin so the nearest and farthest vertices stay inside [0, 1].
        let (lo, scale) = (zmin - 0.05 * span, 1.0 / (1.1 * span));
        let mut u = vec![self.width as f32, self.height as f32, lo, scale];
        let sh = match face.shading {
            FaceShading::Shaded(sh) => sh.coeffs,
            FaceShading::Transfer { .. } => [[0.0; 3]; 9],
        };
        for c in sh {
            u.extend_from_slice(&[c[0], c[1], c[2], 0.0]);
        }
        u
    }

    fn mesh_buffers(&self, face: &FaceDraw<'_>) -> Option<(wgpu::Buffer, wgpu::Buffer, u32)> {
        if face.vertices.is_empty() || face.triangles.is_empty() {
            return None;
        }
        let mut v = Vec::with_capacity(face.vertices.len() * MeshVertex::FLOATS);
        face.vertices.iter().for_each(|x| x.push_to(&mut v));
        let idx: Vec<u32> = face.triangles.iter().flatten().copied().collect();
        Some(self.buffers(&v, &idx))
    }

    fn mask_buffers(
        &self,
        vertices: &[MaskVertex],
        tris: &[[u32; 3]],
    ) -> Option<(wgpu::Buffer, wgpu::Buffer, u32)> {
        if vertices.is_empty() || tris.is_empty() {
            return None;
        }
        let v: Vec<f32> = vertices
            .iter()
            .flat_map(|m| [m.pos[0], m.pos[1], m.alpha])
            .collect();
        let idx: Vec<u32> = tris.iter().flatten().copied().collect();
        Some(self.buffers(&v, &idx))
    }

    fn buffers(&self, v: &[f32], idx: &[u32]) -> (wgpu::Buffer, wgpu::Buffer, u32) {
        let device = &self.ctx.device;
        let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertices"),
            contents: floats_bytes(v),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let ib = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: bytemuck::cast_slice(idx),
            usage: wgpu::BufferUsages::INDEX,
        });
        (vb, ib, idx.len() as u32)
    }

    /// Bind group of `mask_blend.wgsl`: the blend uniform and the face layer `view`.
    fn blend_group(&self, view: &wgpu::TextureView) -> wgpu::BindGroup {
        self.ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("blend"),
                layout: &self.blend_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.blend_uniform.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(view),
                    },
                ],
            })
    }

    fn write_blend_uniform(&self, fill: [f32; 4]) {
        let u = [
            self.width as f32,
            self.height as f32,
            0.0,
            0.0,
            fill[0],
            fill[1],
            fill[2],
            fill[3],
        ];
        self.ctx
            .queue
            .write_buffer(&self.blend_uniform, 0, floats_bytes(&u));
    }

    fn validate(&self, face: &FaceDraw<'_>) -> Result<(), GpuError> {
        check_indices(face.triangles, face.vertices.len())?;
        check_indices(face.mask_triangles, face.mask_vertices.len())?;
        if let FaceShading::Transfer {
            rgba,
            width,
            height,
        } = face.shading
        {
            self.check_image("donor frame", rgba, width, height)?;
        }
        Ok(())
    }

    /// `background` (RGBA8, this compositor's size) with the lower-face mask replaced by the
    /// face layer of `face`. Returns the read-back frame (valid until the next call).
    pub fn composite(
        &mut self,
        background: &[u8],
        face: &FaceDraw<'_>,
    ) -> Result<RenderedFrame<'_>, GpuError> {
        let (enc, target) = self.encode_composite(background, face)?;
        let result = self.read_back(enc, &target, 4);
        self.pool.give(target);
        result?;
        Ok(RenderedFrame {
            data: &self.out,
            width: self.width,
            height: self.height,
        })
    }

    /// The same composite, copied into `dest` on the GPU instead of read back: for a caller
    /// that shows it from there (the editor's preview, on the device egui draws with).
    /// `dest` must have this compositor's size, format `Rgba8Unorm` and `COPY_DST` usage.
    /// Returns once the work is submitted; the queue orders it before any later use of `dest`.
    pub fn composite_into(
        &mut self,
        background: &[u8],
        face: &FaceDraw<'_>,
        dest: &wgpu::Texture,
    ) -> Result<(), GpuError> {
        self.check_destination(dest)?;
        let (mut enc, target) = self.encode_composite(background, face)?;
        enc.copy_texture_to_texture(target.as_image_copy(), dest.as_image_copy(), target.size());
        self.ctx.queue.submit([enc.finish()]);
        self.pool.give(target);
        Ok(())
    }

    /// Upload `rgba` (tightly packed RGBA8 of this compositor's size) into `dest` (as
    /// [`Self::composite_into`]): a frame shown as it is, or one rendered on the CPU.
    pub fn upload_into(&self, rgba: &[u8], dest: &wgpu::Texture) -> Result<(), GpuError> {
        self.check_image("frame", rgba, self.width, self.height)?;
        self.check_destination(dest)?;
        self.upload(dest, rgba);
        Ok(())
    }

    fn check_destination(&self, dest: &wgpu::Texture) -> Result<(), GpuError> {
        let ok = dest.width() == self.width
            && dest.height() == self.height
            && dest.format() == COLOR
            && dest.usage().contains(wgpu::TextureUsages::COPY_DST);
        if ok {
            return Ok(());
        }
        Err(GpuError::Destination {
            detail: format!(
                "{}x{} {:?} {:?}, expected {}x{} {COLOR:?} with COPY_DST",
                dest.width(),
                dest.height(),
                dest.format(),
                dest.usage(),
                self.width,
                self.height
            ),
        })
    }

    /// Encode the composite's passes; returns the encoder (not submitted) and the target
    /// texture holding the frame once it is (give it back to the pool after use).
    fn encode_composite(
        &mut self,
        background: &[u8],
        face: &FaceDraw<'_>,
    ) -> Result<(wgpu::CommandEncoder, wgpu::Texture), GpuError> {
        self.check_image("background frame", background, self.width, self.height)?;
        self.validate(face)?;
        let device = self.ctx.device.clone();
        let (w, h) = (self.width, self.height);
        let usage_target = wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::COPY_DST
            | wgpu::TextureUsages::COPY_SRC;
        let usage_layer =
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
        let target = self.pool.take(&device, w, h, COLOR, usage_target);
        let layer = self.pool.take(&device, w, h, COLOR, usage_layer);
        let depth = self
            .pool
            .take(&device, w, h, DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let donor_usage = wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST;
        let (donor, transfer) = match face.shading {
            FaceShading::Transfer {
                rgba,
                width,
                height,
            } => {
                let t = self.pool.take(&device, width, height, COLOR, donor_usage);
                self.upload(&t, rgba);
                (t, true)
            }
            FaceShading::Shaded(_) => (self.pool.take(&device, 1, 1, COLOR, donor_usage), false),
        };
        self.upload(&target, background);
        self.ctx.queue.write_buffer(
            &self.face_uniform,
            0,
            floats_bytes(&self.face_uniform_bytes(face)),
        );
        self.write_blend_uniform(face.fill);
        let layer_view = layer.create_view(&Default::default());
        let donor_view = donor.create_view(&Default::default());
        let face_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("face"),
            layout: &self.face_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.face_uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&donor_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        let blend_group = self.blend_group(&layer_view);
        let mesh = self.mesh_buffers(face);
        let mask = self.mask_buffers(face.mask_vertices, face.mask_triangles);
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let depth_view = depth.create_view(&Default::default());
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("face layer"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &layer_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let pipeline = if transfer {
                &self.transfer
            } else {
                &self.shaded
            };
            draw(&mut pass, pipeline, &face_group, &mesh);
        }
        {
            let target_view = target.create_view(&Default::default());
            let load = wgpu::LoadOp::Load;
            let mut pass = color_pass(&mut enc, "lower-face blend", &target_view, load);
            draw(&mut pass, &self.blend, &blend_group, &mask);
        }
        // Handed back before the submit: safe, as every caller submits this encoder before
        // it (holding `&mut self`) can take one again.
        self.pool.give(layer);
        self.pool.give(depth);
        self.pool.give(donor);
        Ok((enc, target))
    }

    /// The mask of `face` alone: one byte per pixel, 255 inside, 0 outside, feathered between.
    pub fn mask(&mut self, face: &FaceDraw<'_>) -> Result<RenderedFrame<'_>, GpuError> {
        check_indices(face.mask_triangles, face.mask_vertices.len())?;
        let device = self.ctx.device.clone();
        let (w, h) = (self.width, self.height);
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let target = self.pool.take(&device, w, h, MASK, usage);
        let dummy = self.pool.take(
            &device,
            1,
            1,
            COLOR,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        self.write_blend_uniform(face.fill);
        let dummy_view = dummy.create_view(&Default::default());
        let group = self.blend_group(&dummy_view);
        let mask = self.mask_buffers(face.mask_vertices, face.mask_triangles);
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let view = target.create_view(&Default::default());
            let clear = wgpu::LoadOp::Clear(wgpu::Color::BLACK);
            let mut pass = color_pass(&mut enc, "mask", &view, clear);
            draw(&mut pass, &self.mask, &group, &mask);
        }
        let result = self.read_back(enc, &target, 1);
        self.pool.give(target);
        self.pool.give(dummy);
        result?;
        Ok(RenderedFrame {
            data: &self.out,
            width: w,
            height: h,
        })
    }

    /// Copy `texture` to the read-back buffer, submit `enc`, wait, and unpad into `self.out`.
    fn read_back(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        bytes_per_pixel: u32,
    ) -> Result<(), GpuError> {
        let (w, h) = (texture.width(), texture.height());
        let row = padded_row(w * bytes_per_pixel);
        let size = u64::from(row) * u64::from(h);
        let buffer = match self.readback.take() {
            Some(b) if b.size() >= size => b,
            _ => self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("read-back"),
                size: padded_row(w * 4) as u64 * u64::from(h),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            texture.size(),
        );
        self.ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.map_async(wgpu::MapMode::Read, 0..size, move |r| {
            let _ = tx.send(r);
        });
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback {
                detail: e.to_string(),
            })?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                return Err(GpuError::Readback {
                    detail: e.to_string(),
                })
            }
            Err(e) => {
                return Err(GpuError::Readback {
                    detail: e.to_string(),
                })
            }
        }
        {
            let view = buffer
                .get_mapped_range(0..size)
                .map_err(|e| GpuError::Readback {
                    detail: format!("{e:?}"),
                })?;
            let tight = (w * bytes_per_pixel) as usize;
            self.out.clear();
            self.out.reserve(tight * h as usize);
            for r in 0..h as usize {
                let start = r * row as usize;
                self.out.extend_from_slice(&view[start..start + tight]);
            }
        }
        buffer.unmap();
        self.readback = Some(buffer);
        Ok(())
    }
}
