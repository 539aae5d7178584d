//! `RETAKE_TRACE_UI=1`: where a slow UI frame's time went, on stderr (frames over
//! [`SLOW_MS`] only). For finding what grows with a long video; off, it costs one load.

use std::sync::OnceLock;
use std::time::Instant;

const SLOW_MS: f64 = 15.0;

/// The sections of one UI frame, timed one after another.
pub struct FrameTrace {
    on: bool,
    start: Instant,
    last: Instant,
    parts: Vec<(&'static str, f64)>,
}

impl FrameTrace {
    pub fn start() -> Self {
        static ON: OnceLock<bool> = OnceLock::new();
        let now = Instant::now();
        Self {
            on: *ON.get_or_init(|| std::env::var_os("RETAKE_TRACE_UI").is_some()),
            start: now,
            last: now,
            parts: Vec::new(),
        }
    }

    /// The section that ends now.
    pub fn mark(&mut self, section: &'static str) {
        if self.on {
            let now = Instant::now();
            self.parts
                .push((section, (now - self.last).as_secs_f64() * 1e3));
            self.last = now;
        }
    }
}

impl Drop for FrameTrace {
    fn drop(&mut self) {
        let total = self.start.elapsed().as_secs_f64() * 1e3;
        if self.on && total > SLOW_MS {
            let parts: Vec<String> = self
                .parts
                .iter()
                .map(|(s, ms)| format!("{s} {ms:.1}"))
                .collect();
            eprintln!("ui frame {total:.1} ms: {}", parts.join(", "));
        }
    }
}
