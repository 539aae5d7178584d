//! Tests of `state`.
use super::*;

#[test]
fn the_palette_spreads_over_the_usable_frames_within_its_bounds() {
    let usable: Vec<u32> = (0..600).filter(|i| i % 7 != 0).collect();
    // Small crops: at most PALETTE_MAX frames, every other usable one.
    let p = palette_frames(&usable, 1000);
    assert!(
        p.len() <= PALETTE_MAX && p.len() >= PALETTE_MAX / 2,
        "{}",
        p.len()
    );
    assert!(p.windows(2).all(|w| w[0] < w[1]));
    assert!(p.iter().all(|i| usable.contains(i)));
    assert!(p[0] < 5 && *p.last().unwrap() > 590);
    // Large crops: the memory budget bounds it.
    let big = 4 << 20;
    let p = palette_frames(&usable, big);
    assert!(
        p.len() * big <= PALETTE_BUDGET_BYTES && p.len() >= 20,
        "{}",
        p.len()
    );
    assert!(palette_frames(&[], 1000).is_empty());
    assert!(palette_frames(&usable, usize::MAX).is_empty());
}

#[test]
fn the_warm_window_spans_the_playhead_within_the_clip_and_the_memory_budget() {
    // 2 s before and 0.6 s after, at 30 fps.
    assert_eq!(warm_window(100, 30.0, 600, 1000), 40..119);
    // Clamped at the clip's ends.
    assert_eq!(warm_window(3, 30.0, 600, 1000), 0..22);
    assert_eq!(warm_window(595, 30.0, 600, 1000), 535..600);
    // A 4K RGBA frame is 33 MB: at most 256 MB, so 7 frames, mostly before.
    let w = warm_window(100, 30.0, 600, 3840 * 2160 * 4);
    assert_eq!(w, 95..102);
    assert!(w.len() * 3840 * 2160 * 4 <= WARM_BUDGET_BYTES);
}
