//! What a caller hands the compositor for one frame: the face mesh in target pixels, how to
//! colour it, and the lower-face mask geometry.

/// One mesh vertex, in target pixels (x right, y down) with depth `z` on the x scale.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeshVertex {
    pub pos: [f32; 3],
    /// Camera-space unit normal (visible normals have z < 0).
    pub normal: [f32; 3],
    /// Albedo β, RGB in [0, 1].
    pub albedo: [f32; 3],
    /// Where this vertex is in the donor image, normalized [0, 1] (transfer only).
    pub uv: [f32; 2],
    /// Per-channel lighting ratio applied to the donor's colour (transfer only).
    pub gain: [f32; 3],
}

impl MeshVertex {
    pub(crate) const FLOATS: usize = 14;

    pub(crate) fn push_to(&self, out: &mut Vec<f32>) {
        out.extend_from_slice(&self.pos);
        out.extend_from_slice(&self.normal);
        out.extend_from_slice(&self.albedo);
        out.extend_from_slice(&self.uv);
        out.extend_from_slice(&self.gain);
    }
}

/// One vertex of the mask geometry: target pixels and mask value (1 inside, 0 at the
/// feathered outer edge).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MaskVertex {
    pub pos: [f32; 2],
    pub alpha: f32,
}

/// Spherical-harmonic lighting γ: `coeffs[k]` is coefficient k for R, G, B.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShDraw {
    pub coeffs: [[f32; 3]; 9],
}

/// How the face layer is coloured.
#[derive(Debug, Clone, Copy)]
pub enum FaceShading<'a> {
    /// Albedo × SH shading (the conditioning image).
    Shaded(ShDraw),
    /// The donor image's pixels at each vertex's `uv`, times `gain`. `rgba` is RGBA8,
    /// `width × height`.
    Transfer {
        rgba: &'a [u8],
        width: u32,
        height: u32,
    },
}

/// One frame's face: mesh, shading, mask, and what fills the mask where the mesh is not.
#[derive(Debug, Clone, Copy)]
pub struct FaceDraw<'a> {
    pub vertices: &'a [MeshVertex],
    /// Triangles (counter-clockwise on screen or not: culling is off).
    pub triangles: &'a [[u32; 3]],
    pub shading: FaceShading<'a>,
    pub mask_vertices: &'a [MaskVertex],
    pub mask_triangles: &'a [[u32; 3]],
    /// RGBA in [0, 1]: the colour inside the mask where no mesh is; alpha 0 keeps the
    /// background there instead.
    pub fill: [f32; 4],
}
