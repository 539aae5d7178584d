//! Retiming and blending (placeholder while being written).
