// The lower-face mask and the composite. The mask is geometry: a polygon whose inner part has
// alpha 1 and whose feather ring falls to alpha 0 at its outer edge, so pixels outside it are
// never touched and stay exactly the background.
//   fs_blend — drawn onto the background with alpha blending: inside the mask the face layer
//              where the mesh covers it, elsewhere `fill` (or, when fill.a is 0, the
//              background is kept there);
//   fs_mask  — the mask itself into a single-channel target (exported for training and
//              for measuring inside/outside the mask).

struct Blend {
    size: vec2<f32>,
    _pad: vec2<f32>,
    fill: vec4<f32>,
};

@group(0) @binding(0) var<uniform> blend: Blend;
@group(0) @binding(1) var face: texture_2d<f32>;

struct MaskIn {
    @location(0) pos: vec2<f32>,
    @location(1) alpha: f32,
};

struct MaskOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) alpha: f32,
};

@vertex
fn vs_mask(v: MaskIn) -> MaskOut {
    var out: MaskOut;
    out.clip = vec4<f32>(v.pos.x / blend.size.x * 2.0 - 1.0, 1.0 - v.pos.y / blend.size.y * 2.0, 0.0, 1.0);
    out.alpha = v.alpha;
    return out;
}

@fragment
fn fs_blend(in: MaskOut) -> @location(0) vec4<f32> {
    let texel = textureLoad(face, vec2<i32>(in.clip.xy), 0);
    if (texel.a > 0.5) {
        return vec4<f32>(texel.rgb, in.alpha);
    }
    return vec4<f32>(blend.fill.rgb, in.alpha * blend.fill.a);
}

@fragment
fn fs_mask(in: MaskOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.alpha, 0.0, 0.0, 1.0);
}
