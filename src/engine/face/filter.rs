//! Temporal filtering: a One Euro filter (Casiez, Roussel & Vogel, CHI 2012) on every
//! landmark coordinate, its adaptive cutoff driven by the speed in inter-ocular distances
//! (IOD) per second (as MediaPipe's landmark smoothing scales by the face's size), so jitter
//! of a still face is removed and fast lip and head motion passes. Pose T and expression δ
//! are then refitted to the filtered landmarks ([`super::fit::refit_frames`]), which keeps
//! them consistent with each other: filtering T and δ separately breaks the split between
//! rigid and non-rigid motion that the fit chose, and moved the mesh several % of the IOD.
//! The filters restart after every frame that is not usable, so nothing leaks across a gap.

use super::fit::{LEFT_EYE_OUTER, RIGHT_EYE_OUTER};
use super::tracker::{FaceFrame, NUM_LANDMARKS};

/// One Euro parameters: cutoff (Hz) = `min_cutoff + beta · |speed|`, speed in units/s
/// low-passed at `d_cutoff` Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroParams {
    pub min_cutoff: f64,
    pub beta: f64,
    pub d_cutoff: f64,
}

/// A One Euro filter over one scalar signal.
#[derive(Debug, Clone, Copy)]
pub struct OneEuro {
    params: OneEuroParams,
    prev: Option<(f64, f64)>,
}

fn smoothing(cutoff: f64, rate: f64) -> f64 {
    1.0 / (1.0 + rate / (2.0 * std::f64::consts::PI * cutoff.max(1e-9)))
}

impl OneEuro {
    pub fn new(params: OneEuroParams) -> Self {
        Self { params, prev: None }
    }

    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// The filtered value of sample `x` at `rate` samples per second.
    pub fn step(&mut self, x: f64, rate: f64) -> f64 {
        self.step_scaled(x, rate, 1.0)
    }

    /// As [`OneEuro::step`], with the speed measured in units of `1 / value_scale` (the
    /// signal is filtered as given; only the adaptive cutoff sees the scale).
    pub fn step_scaled(&mut self, x: f64, rate: f64, value_scale: f64) -> f64 {
        let Some((prev, prev_speed)) = self.prev else {
            self.prev = Some((x, 0.0));
            return x;
        };
        let speed = (x - prev) * rate * value_scale;
        let a_d = smoothing(self.params.d_cutoff, rate);
        let speed = a_d * speed + (1.0 - a_d) * prev_speed;
        let cutoff = self.params.min_cutoff + self.params.beta * speed.abs();
        let a = smoothing(cutoff, rate);
        let out = a * x + (1.0 - a) * prev;
        self.prev = Some((out, speed));
        out
    }
}

/// Filter settings of the face parameters over time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothOptions {
    /// One Euro on every landmark coordinate; speeds in inter-ocular distances per second.
    /// The defaults (min cutoff 0.05 Hz, β 80, derivative cutoff 1 Hz, the values MediaPipe
    /// uses for face landmarks) removed 81 % of the frame-to-frame jitter of a still face
    /// and kept the mesh within 0.6 % of the IOD of the tracked landmarks on the clips.
    pub landmarks: OneEuroParams,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        Self {
            landmarks: OneEuroParams {
                min_cutoff: 0.05,
                beta: 80.0,
                d_cutoff: 1.0,
            },
        }
    }
}

/// The frames with every landmark coordinate One-Euro filtered over each run of frames
/// marked `usable` (speeds in inter-ocular distances per second); other frames unchanged.
pub fn smooth_landmarks(
    frames: &[FaceFrame],
    usable: &[bool],
    fps: f64,
    params: OneEuroParams,
) -> Vec<FaceFrame> {
    let rate = if fps.is_finite() && fps > 0.0 {
        fps
    } else {
        30.0
    };
    let mut out = frames.to_vec();
    let mut filters: Option<Vec<OneEuro>> = None;
    for (i, frame) in out.iter_mut().enumerate() {
        let n = frame.landmarks.len();
        if !usable.get(i).copied().unwrap_or(false) || n != NUM_LANDMARKS {
            filters = None;
            continue;
        }
        let iod = {
            let (a, b) = (
                frame.landmarks[RIGHT_EYE_OUTER],
                frame.landmarks[LEFT_EYE_OUTER],
            );
            f64::from((a[0] - b[0]).hypot(a[1] - b[1])).max(1e-6)
        };
        let f = filters.get_or_insert_with(|| vec![OneEuro::new(params); n * 3]);
        for (p, fs) in frame.landmarks.iter_mut().zip(f.chunks_exact_mut(3)) {
            for (x, filter) in p.iter_mut().zip(fs) {
                *x = filter.step_scaled(f64::from(*x), rate, 1.0 / iod) as f32;
            }
        }
    }
    out
}

/// Frames after the step at `step` until `values` first crosses half-way from its level
/// before the step to its level at the end (0 = it crossed on the step frame itself).
pub fn step_delay(values: &[f64], step: usize) -> Option<usize> {
    let (&before, &after) = (values.get(step.checked_sub(1)?)?, values.last()?);
    let half = 0.5 * (before + after);
    let rising = after > before;
    (step..values.len())
        .find(|&i| {
            if rising {
                values[i] >= half
            } else {
                values[i] <= half
            }
        })
        .map(|i| i - step)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(params: OneEuroParams, xs: &[f64]) -> Vec<f64> {
        let mut f = OneEuro::new(params);
        xs.iter().map(|&x| f.step(x, 30.0)).collect()
    }

    fn noise(i: usize) -> f64 {
        // A fixed pseudo-random sequence in [-1, 1].
        ((i as f64 * 12.9898).sin() * 43758.5453).fract() * 2.0 - 1.0
    }

    #[test]
    fn removes_jitter_on_a_still_signal() {
        // 0.3 % of the IOD of jitter around a still point (IOD = 1).
        let xs: Vec<f64> = (0..300).map(|i| 1.0 + 0.003 * noise(i)).collect();
        let ys = series(SmoothOptions::default().landmarks, &xs);
        let motion = |v: &[f64]| v.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>();
        let (raw, smooth) = (motion(&xs[30..]), motion(&ys[30..]));
        assert!(smooth < 0.5 * raw, "raw {raw}, smoothed {smooth}");
    }

    #[test]
    fn follows_a_step_within_one_frame() {
        for size in [0.05, 0.1, 0.3] {
            let xs: Vec<f64> = (0..40).map(|i| if i < 20 { 0.0 } else { size }).collect();
            let ys = series(SmoothOptions::default().landmarks, &xs);
            let delay = step_delay(&ys, 20).unwrap();
            assert!(delay <= 1, "step {size}: delay {delay} frames, {ys:?}");
        }
    }

    #[test]
    fn step_delay_measures_the_half_way_crossing() {
        let v = [0.0, 0.0, 0.2, 0.6, 1.0, 1.0];
        assert_eq!(step_delay(&v, 2), Some(1));
        assert_eq!(step_delay(&[1.0, 1.0, 0.0, 0.0], 2), Some(0));
        assert_eq!(step_delay(&v, 0), None);
    }

    #[test]
    fn restarts_after_an_unusable_frame() {
        let frame = |x: f32| FaceFrame {
            index: 0,
            face: true,
            score: 1.0,
            landmarks: (0..NUM_LANDMARKS)
                .map(|i| [x + i as f32, i as f32 * 0.5, 0.0])
                .collect(),
            detected: false,
            roi: None,
        };
        let frames = vec![frame(0.0), frame(0.0), frame(9.0), frame(50.0)];
        let usable = [true, true, false, true];
        let out = smooth_landmarks(&frames, &usable, 30.0, SmoothOptions::default().landmarks);
        assert_eq!(out[2], frames[2]);
        assert_eq!(out[3], frames[3]);
        let moved = smooth_landmarks(
            &frames,
            &[true; 4],
            30.0,
            SmoothOptions::default().landmarks,
        );
        assert_ne!(moved[3], frames[3]);
    }
}
