//! Export: a plan rendered frame by frame (`engine::compose` on the GPU), watermarked, and
//! encoded with its audio; and self-reenactment of a clip, which measures a renderer.
//! The watermark is not optional anywhere here.

pub mod reenact;
