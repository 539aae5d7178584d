//! The mandatory watermark of every exported video that contains synthesized frames:
//! a visible "AI-edited" label ([`Label`]) and an invisible mark ([`InvisibleMark`], version 3:
//! a synchronised periodic tile that survives crops, rescales, compression, level changes and
//! blur) in every synthesized frame, carrying a [`Payload`] (project id and segment index).
//! [`frame_evidence`] + [`Detector`] find the synthesized time ranges and their payloads from
//! the pixels alone (`retake verify`), for v3 and for the v2 and v1 marks of older exports.
//!
//! Layout: [`sync`] (v2/v3 tiles, geometry hypotheses, search), [`fft`] (the v3 search),
//! [`fold`] (the detector's view of a frame) and [`grid`] (v1 grid and cell means) are the shared signal; [`invisible`] embeds v3 (and v2 for tests), [`v1`] embeds v1 (tests only),
//! [`detect`] decides; neither embedder imports the detector or the other way round.
//!
//! Order per synthesized frame: the label first, then the invisible mark
//! ([`mark_synthesized_frame`] does both).
//!
//! Must not offer any way to switch either part off, and must not do I/O, decode or encode
//! video: it works on RGBA8 buffers (row-major, stride = width·4) handed to it.

mod detect;
mod ecc;
mod fft;
mod fold;
mod grid;
mod invisible;
mod label;
mod prng;
#[cfg(test)]
mod proxy;
mod sync;
#[cfg(test)]
pub(crate) mod testutil;
#[cfg(test)]
mod v1;

pub use detect::{frame_evidence, Detector, FrameEvidence, THRESHOLD, WEAK_THRESHOLD};
pub use invisible::InvisibleMark;
pub use label::{
    Corner, Label, LabelOptions, MAX_LABEL_HEIGHT_FRAC, MIN_LABEL_HEIGHT_FRAC, MIN_LABEL_OPACITY,
};

/// What the invisible mark carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Payload {
    pub project_id: u32,
    /// Index of the synthesized segment in the export.
    pub segment: u16,
}

/// The verdict on a whole video.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Detection {
    pub watermarked: bool,
    /// Detected synthesized ranges [start_s, end_s] (end = last marked frame's time + one frame
    /// duration) with their payloads.
    pub ranges: Vec<DetectedRange>,
    /// Strongest per-frame score seen (an upper bound of every range score) and the decision
    /// threshold (for reports).
    pub max_score: f32,
    pub threshold: f32,
}

/// One detected synthesized range.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetectedRange {
    pub start_s: f64,
    pub end_s: f64,
    /// `None` when the pilot is certain but the payload did not pass its CRC.
    pub payload: Option<Payload>,
    /// The range's pilot score (a z-score; see [`THRESHOLD`]).
    pub score: f32,
}

/// Errors of this module.
#[derive(Debug, thiserror::Error)]
pub enum WatermarkError {
    #[error("frame is {got} bytes, expected {expected} for {width}x{height} RGBA")]
    SizeMismatch {
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
    },
    #[error("frame size {width}x{height} is too large")]
    TooLarge { width: u32, height: u32 },
    #[error("segment {segment} has no mark (the export has {segments} synthesized segments)")]
    NoSuchSegment { segment: usize, segments: usize },
    #[error("label font could not be loaded: {0}")]
    Font(String),
    #[error("the visible label at size {height_frac} (--label-size) is {label_width}x{label_height} px and does not fit the {width}x{height} frame; {advice}")]
    LabelTooLarge {
        label_width: u32,
        label_height: u32,
        width: u32,
        height: u32,
        height_frac: f32,
        advice: String,
    },
}

/// Checks that an RGBA8 buffer of `len` bytes is `width`×`height`.
pub(crate) fn check_size(len: usize, width: u32, height: u32) -> Result<(), WatermarkError> {
    let expected = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(4))
        .ok_or(WatermarkError::TooLarge { width, height })?;
    if len == expected {
        Ok(())
    } else {
        Err(WatermarkError::SizeMismatch {
            got: len,
            expected,
            width,
            height,
        })
    }
}

/// Watermarks one synthesized frame in the required order: the visible label, then the
/// invisible mark. Both must be for the frame's size.
pub fn mark_synthesized_frame(
    rgba: &mut [u8],
    label: &Label,
    mark: &InvisibleMark,
) -> Result<(), WatermarkError> {
    label.draw(rgba)?;
    mark.apply(rgba)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The import cycle `detect.rs` ↔ `invisible.rs` stays broken: the shared signal lives in
    /// `sync.rs` and `grid.rs` (their non-test code names neither the detector nor an embedder).
    #[test]
    fn embedders_and_detector_do_not_import_each_other() {
        fn code(text: &str) -> &str {
            text.find("#[cfg(test)]").map_or(text, |at| &text[..at])
        }
        let rules: [(&str, &str, &[&str]); 6] = [
            (
                "detect.rs",
                include_str!("detect.rs"),
                &["invisible::", "v1::"],
            ),
            (
                "invisible.rs",
                include_str!("invisible.rs"),
                &["detect::", "v1::"],
            ),
            (
                "sync.rs",
                include_str!("sync.rs"),
                &["detect::", "invisible::"],
            ),
            (
                "fft.rs",
                include_str!("fft.rs"),
                &["detect::", "invisible::", "v1::"],
            ),
            (
                "fold.rs",
                include_str!("fold.rs"),
                &["detect::", "invisible::", "v1::"],
            ),
            (
                "grid.rs",
                include_str!("grid.rs"),
                &["detect::", "invisible::", "v1::"],
            ),
        ];
        for (name, text, forbidden) in rules {
            for line in code(text)
                .lines()
                .filter(|l| l.trim_start().starts_with("use "))
            {
                for f in forbidden {
                    assert!(!line.contains(f), "{name} imports {f}: {line}");
                }
            }
        }
        assert!(
            code("use super::detect::x;\n#[cfg(test)] use super::invisible::y;")
                .contains("detect::")
        );
    }

    #[test]
    fn types_can_cross_threads() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<InvisibleMark>();
        send_sync::<Label>();
        send_sync::<Detector>();
        send_sync::<FrameEvidence>();
        send_sync::<WatermarkError>();
    }

    #[test]
    fn synthesized_frames_get_the_label_then_the_mark() {
        let (w, h) = (640u32, 360u32);
        let p = Payload {
            project_id: 5,
            segment: 0,
        };
        let label = Label::new(w, h, &LabelOptions::default()).unwrap();
        let mark = InvisibleMark::new(w, h, p);
        let host = testutil::synthetic_frame(w, h, 2);
        let mut expected = host.clone();
        label.draw(&mut expected).unwrap();
        mark.apply(&mut expected).unwrap();
        let mut got = host.clone();
        mark_synthesized_frame(&mut got, &label, &mark).unwrap();
        assert_eq!(got, expected);
        let mut det = Detector::new();
        for i in 0..8 {
            let mut f = got.clone();
            testutil::jitter(&mut f, i, 1);
            det.push(
                f64::from(i as u32) / 25.0,
                frame_evidence(&f, w, h).unwrap(),
            );
        }
        let d = det.finish();
        assert!(d.watermarked && d.ranges[0].score >= THRESHOLD, "{d:?}");
        // The label alone is no mark.
        let mut labelled = host;
        label.draw(&mut labelled).unwrap();
        assert!(frame_evidence(&labelled, w, h).unwrap().score() < 6.5);
        assert!(mark_synthesized_frame(&mut [0u8; 4], &label, &mark).is_err());
    }
}
