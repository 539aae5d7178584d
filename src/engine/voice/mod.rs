//! Voice (placeholder while being written).
