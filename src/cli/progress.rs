//! Progress of a job printed to stderr: one line per stage and per 10 %, so scripts and
//! terminals both read it.

use retake::engine::job::{JobContext, Progress};
use std::sync::Mutex;

/// A job context that prints `LABEL: STAGE NN%` lines on stderr.
pub fn stderr_context(label: &'static str) -> JobContext {
    let last = Mutex::new((String::new(), -1i32));
    JobContext::new(super::stdout::interruptible_token(), move |p: &Progress| {
        let pct = (p.fraction * 100.0) as i32;
        let Ok(mut last) = last.lock() else { return };
        if last.0 != p.stage || pct / 10 > last.1 / 10 {
            eprintln!("{label}: {} {pct}%", p.stage);
            *last = (p.stage.clone(), pct);
        }
    })
}
