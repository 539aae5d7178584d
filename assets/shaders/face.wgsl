// The face layer: the per-person mesh drawn at its planned pose and expression with the
// tracking camera (scaled orthographic: vertex positions arrive in target pixels, depth on
// the x scale). Two fragment stages:
//   fs_shaded   — albedo × spherical-harmonic shading (bands 0–2, the colour model of
//                 engine::face::lighting: c = β_c · Σ_k γ[9c + k] · Y_k(n)), the paper's
//                 conditioning image r_i;
//   fs_transfer — the donor frame's pixels, looked up at the donor's own projection of each
//                 vertex (`uv`), times a per-vertex lighting ratio (`gain`).
// Alpha is coverage (1 where the mesh is), read by mask_blend.wgsl.

struct Frame {
    // Target size in pixels.
    size: vec2<f32>,
    // Depth mapping: ndc_z = (z - depth.x) * depth.y, clamped to [0, 1].
    depth: vec2<f32>,
    // SH coefficients γ: sh[k].rgb holds coefficient k of the three channels.
    sh: array<vec4<f32>, 9>,
};

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var donor: texture_2d<f32>;
@group(0) @binding(2) var donor_sampler: sampler;

struct VertexIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) albedo: vec3<f32>,
    @location(3) uv: vec2<f32>,
    @location(4) gain: vec3<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) albedo: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) gain: vec3<f32>,
};

fn pixel_to_clip(p: vec3<f32>) -> vec4<f32> {
    let x = p.x / frame.size.x * 2.0 - 1.0;
    let y = 1.0 - p.y / frame.size.y * 2.0;
    let z = clamp((p.z - frame.depth.x) * frame.depth.y, 0.0, 1.0);
    return vec4<f32>(x, y, z, 1.0);
}

@vertex
fn vs_mesh(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = pixel_to_clip(v.pos);
    out.normal = v.normal;
    out.albedo = v.albedo;
    out.uv = v.uv;
    out.gain = v.gain;
    return out;
}

fn sh_shading(n: vec3<f32>) -> vec3<f32> {
    let y = array<f32, 9>(
        1.0, n.x, n.y, n.z,
        n.x * n.y, n.x * n.z, n.y * n.z,
        n.x * n.x - n.y * n.y, 3.0 * n.z * n.z - 1.0,
    );
    var s = vec3<f32>(0.0);
    for (var k = 0u; k < 9u; k = k + 1u) {
        s = s + frame.sh[k].rgb * y[k];
    }
    return s;
}

@fragment
fn fs_shaded(in: VertexOut) -> @location(0) vec4<f32> {
    let len = length(in.normal);
    var n = vec3<f32>(0.0, 0.0, -1.0);
    if (len > 1e-6) {
        n = in.normal / len;
    }
    let c = clamp(in.albedo * sh_shading(n), vec3<f32>(0.0), vec3<f32>(1.0));
    return vec4<f32>(c, 1.0);
}

@fragment
fn fs_transfer(in: VertexOut) -> @location(0) vec4<f32> {
    let c = textureSampleLevel(donor, donor_sampler, in.uv, 0.0).rgb;
    return vec4<f32>(clamp(c * in.gain, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}
