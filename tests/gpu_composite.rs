//! The compositor on the headless device (lavapipe without a GPU): shaders compile on the
//! real driver, pixels outside the mask are the background's bytes exactly, inside it the
//! face layer (shaded or transferred from a donor) or the fill, and textures are pooled.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use retake::gpu::{Compositor, FaceDraw, FaceShading, GpuContext, MaskVertex, MeshVertex, ShDraw};

fn context() -> GpuContext {
    GpuContext::headless().expect("a headless wgpu device (lavapipe)")
}

fn background(w: u32, h: u32) -> Vec<u8> {
    (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w, i / w);
            [
                (x * 7 % 256) as u8,
                (y * 5 % 256) as u8,
                ((x ^ y) % 256) as u8,
                255,
            ]
        })
        .collect()
}

/// A quad covering x in 20..60, y in 30..70, with a flat albedo and ambient light.
fn quad(uv: bool) -> Vec<MeshVertex> {
    [[20.0, 30.0], [60.0, 30.0], [60.0, 70.0], [20.0, 70.0]]
        .iter()
        .map(|p: &[f32; 2]| MeshVertex {
            pos: [p[0], p[1], 0.0],
            normal: [0.0, 0.0, -1.0],
            albedo: [0.5, 0.25, 1.0],
            uv: if uv {
                [p[0] / 80.0, p[1] / 100.0]
            } else {
                [0.0; 2]
            },
            gain: [1.0, 1.0, 1.0],
        })
        .collect()
}

const QUAD_TRIS: [[u32; 3]; 2] = [[0, 1, 2], [0, 2, 3]];

/// Mask: solid square 10..50 × 20..60 (alpha 1 everywhere, no feather) — larger than the
/// mesh on the left/top so the fill shows there.
fn mask() -> Vec<MaskVertex> {
    [[10.0, 20.0], [50.0, 20.0], [50.0, 60.0], [10.0, 60.0]]
        .iter()
        .map(|p: &[f32; 2]| MaskVertex {
            pos: *p,
            alpha: 1.0,
        })
        .collect()
}

/// The quad, shaded by ambient light `ambient` (SH coefficient 0), with the mask and `fill`.
fn shaded_quad<'a>(
    verts: &'a [MeshVertex],
    mask: &'a [MaskVertex],
    ambient: [f32; 3],
    fill: [f32; 4],
) -> FaceDraw<'a> {
    let mut sh = ShDraw::default();
    sh.coeffs[0] = ambient;
    FaceDraw {
        vertices: verts,
        triangles: &QUAD_TRIS,
        shading: FaceShading::Shaded(sh),
        mask_vertices: mask,
        mask_triangles: &QUAD_TRIS,
        fill,
    }
}

fn px(img: &[u8], w: u32, x: u32, y: u32) -> [u8; 4] {
    let i = ((y * w + x) * 4) as usize;
    [img[i], img[i + 1], img[i + 2], img[i + 3]]
}

#[test]
fn shaded_composite_replaces_only_the_mask() {
    let (w, h) = (80, 100);
    let ctx = context();
    let mut comp = Compositor::new(&ctx, w, h).unwrap();
    let bg = background(w, h);
    let (verts, m) = (quad(false), mask());
    // ambient: colour = albedo × (1, 1, 0.5)
    let draw = shaded_quad(&verts, &m, [1.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]);
    let out = comp.composite(&bg, &draw).unwrap().data.to_vec();
    let mask = comp.mask(&draw).unwrap().data.to_vec();
    let mut outside = 0;
    for y in 0..h {
        for x in 0..w {
            if mask[(y * w + x) as usize] == 0 {
                outside += 1;
                assert_eq!(
                    px(&out, w, x, y),
                    px(&bg, w, x, y),
                    "({x},{y}) outside the mask changed"
                );
            }
        }
    }
    assert_eq!(outside, 80 * 100 - 40 * 40, "pixels outside the mask");
    assert_eq!(mask[(40 * w + 30) as usize], 255);
    // Inside mask and mesh: albedo × ambient = (0.5, 0.25, 0.5).
    let c = px(&out, w, 40, 45);
    assert!(
        (c[0] as i32 - 128).abs() <= 1
            && (c[1] as i32 - 64).abs() <= 1
            && (c[2] as i32 - 128).abs() <= 1,
        "{c:?}"
    );
    // Inside the mask, outside the mesh: the fill (black).
    assert_eq!(&px(&out, w, 15, 25)[..3], &[0, 0, 0]);
    // In the mesh but outside the mask: background.
    assert_eq!(px(&out, w, 55, 65), px(&bg, w, 55, 65));
}

/// Priming (compiling the pipelines with a throwaway draw) allocates the frame-size
/// textures and leaves nothing behind: the next frame is the same as an unprimed one's.
#[test]
fn a_primed_compositor_renders_the_same_frame_as_a_fresh_one() {
    let (w, h) = (80, 100);
    let ctx = context();
    let bg = background(w, h);
    let (verts, m) = (quad(false), mask());
    let draw = shaded_quad(&verts, &m, [0.8, 0.6, 0.4], [0.2, 0.1, 0.0, 1.0]);
    let mut fresh = Compositor::new(&ctx, w, h).unwrap();
    let expected = fresh.composite(&bg, &draw).unwrap().data.to_vec();
    let mut primed = Compositor::new(&ctx, w, h).unwrap();
    assert_eq!(primed.pool_stats().created, 0);
    primed.prime().unwrap();
    let created = primed.pool_stats().created;
    assert!(created >= 3, "frame-size textures allocated: {created}");
    assert_eq!(primed.composite(&bg, &draw).unwrap().data, &expected[..]);
    assert_eq!(
        primed.pool_stats().created,
        created,
        "the frame after priming allocates nothing new"
    );
}

#[test]
fn transfer_samples_the_donor_at_each_vertex_uv() {
    let (w, h) = (80, 100);
    let ctx = context();
    let mut comp = Compositor::new(&ctx, w, h).unwrap();
    let bg = vec![10u8; (w * h * 4) as usize];
    // Donor: a horizontal ramp in red, 80×100; the quad's uv is the identity, so the output
    // inside the mesh is the donor's own pixel there.
    let donor: Vec<u8> = (0..w * h)
        .flat_map(|i| [(i % w * 3) as u8, 200, 0, 255])
        .collect();
    let verts = quad(true);
    let m = mask();
    let draw = FaceDraw {
        vertices: &verts,
        triangles: &QUAD_TRIS,
        shading: FaceShading::Transfer {
            rgba: &donor,
            width: w,
            height: h,
        },
        mask_vertices: &m,
        mask_triangles: &QUAD_TRIS,
        fill: [0.0, 0.0, 0.0, 0.0],
    };
    let out = comp.composite(&bg, &draw).unwrap().data.to_vec();
    for x in [25u32, 35, 45] {
        let c = px(&out, w, x, 40);
        assert!(
            (c[0] as i32 - (x * 3) as i32).abs() <= 2 && (c[1] as i32 - 200).abs() <= 1,
            "x={x}: {c:?}"
        );
    }
    // fill.a = 0: where the mask has no mesh, the background stays.
    assert_eq!(px(&out, w, 15, 25), [10, 10, 10, 10]);
    // Second frame reuses every texture.
    let before = comp.pool_stats();
    comp.composite(&bg, &draw).unwrap();
    let after = comp.pool_stats();
    assert_eq!(
        after.created, before.created,
        "a second frame allocated textures"
    );
    assert!(after.reused > before.reused);
}

#[test]
fn bad_sizes_and_indices_are_errors() {
    let ctx = context();
    let mut comp = Compositor::new(&ctx, 16, 16).unwrap();
    let verts = quad(false);
    let draw = FaceDraw {
        vertices: &verts,
        triangles: &[[0, 1, 9]],
        shading: FaceShading::Shaded(ShDraw::default()),
        mask_vertices: &[],
        mask_triangles: &[],
        fill: [0.0; 4],
    };
    let err = comp.composite(&[0u8; 10], &draw).unwrap_err().to_string();
    assert!(
        err.contains("background frame") && err.contains("1024"),
        "{err}"
    );
    let err = comp.composite(&[0u8; 1024], &draw).unwrap_err().to_string();
    assert!(err.contains("index 9"), "{err}");
    assert!(Compositor::new(&ctx, 0, 5).is_err());
}
