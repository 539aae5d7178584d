//! Background jobs: long work (annotate, render, later search and training) runs off the
//! caller's thread behind a handle with progress, cancellation and a result.
//!
//! The work itself receives a [`JobContext`]: it checks [`JobContext::check_cancelled`] and
//! reports progress. The same functions run synchronously for the CLI ([`JobContext::new`])
//! and as a job for the GUI ([`spawn`]): on one tokio runtime shared by every job of the
//! process, as blocking work (`spawn_blocking`: jobs are CPU and file work, not async I/O).
//! Must not know about any UI toolkit: the caller passes a plain callback to be told about
//! progress.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver};
use std::sync::{Arc, Mutex, OnceLock};

/// Progress of a job: a fraction in `[0, 1]` and the stage it is in.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub fraction: f32,
    pub stage: String,
}

/// The error a job returns when it noticed a cancellation request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled")]
pub struct Cancelled;

/// Shared cancellation flag.
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

type ProgressSink = Arc<dyn Fn(&Progress) + Send + Sync>;

/// What a running job sees: its cancellation token and where to report progress.
#[derive(Clone)]
pub struct JobContext {
    cancel: CancelToken,
    sink: ProgressSink,
}

impl JobContext {
    /// A context that reports progress to `sink` and is cancelled through `cancel`.
    pub fn new(cancel: CancelToken, sink: impl Fn(&Progress) + Send + Sync + 'static) -> Self {
        Self {
            cancel,
            sink: Arc::new(sink),
        }
    }

    /// A context that reports nowhere and is never cancelled (tests, small tools).
    pub fn silent() -> Self {
        Self::new(CancelToken::default(), |_| {})
    }

    pub fn report(&self, fraction: f32, stage: &str) {
        (self.sink)(&Progress {
            fraction: fraction.clamp(0.0, 1.0),
            stage: stage.to_owned(),
        });
    }

    pub fn check_cancelled(&self) -> Result<(), Cancelled> {
        if self.cancel.is_cancelled() {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }

    pub fn cancel_token(&self) -> &CancelToken {
        &self.cancel
    }

    /// A context for a stage that spans `from..to` of this job's progress: its 0..1 maps
    /// there; same cancellation.
    pub fn sub(&self, from: f32, to: f32) -> JobContext {
        let sink = self.sink.clone();
        JobContext {
            cancel: self.cancel.clone(),
            sink: Arc::new(move |p: &Progress| {
                sink(&Progress {
                    fraction: from + (to - from) * p.fraction.clamp(0.0, 1.0),
                    stage: p.stage.clone(),
                })
            }),
        }
    }
}

/// Handle to a running job. Dropping the handle cancels the job.
pub struct JobHandle<T> {
    cancel: CancelToken,
    progress: Arc<Mutex<Progress>>,
    task: Task,
    result: Receiver<T>,
}

/// Where a job runs: on the runtime, or (no runtime could start) on a thread of its own.
enum Task {
    Runtime(tokio::task::JoinHandle<()>),
    Thread(std::thread::JoinHandle<()>),
}

/// The runtime every job runs on (started with the first job).
fn runtime() -> Option<&'static tokio::runtime::Runtime> {
    static RUNTIME: OnceLock<Option<tokio::runtime::Runtime>> = OnceLock::new();
    RUNTIME
        .get_or_init(|| {
            tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .thread_name("retake-job")
                .build()
                .ok()
        })
        .as_ref()
}

/// Run `work` as a job. `on_progress` is called (from the job's thread) after every
/// progress report, e.g. to ask the UI for a repaint.
pub fn spawn<T: Send + 'static>(
    work: impl FnOnce(&JobContext) -> T + Send + 'static,
    on_progress: impl Fn() + Send + Sync + 'static,
) -> JobHandle<T> {
    let cancel = CancelToken::default();
    let progress = Arc::new(Mutex::new(Progress {
        fraction: 0.0,
        stage: "starting".into(),
    }));
    let shared = Arc::clone(&progress);
    let ctx = JobContext::new(cancel.clone(), move |p| {
        if let Ok(mut slot) = shared.lock() {
            *slot = p.clone();
        }
        on_progress();
    });
    let (tx, result) = channel();
    let run = move || {
        let _ = tx.send(work(&ctx));
    };
    let task = match runtime() {
        Some(rt) => Task::Runtime(rt.spawn_blocking(run)),
        None => Task::Thread(std::thread::spawn(run)),
    };
    JobHandle {
        cancel,
        progress,
        task,
        result,
    }
}

impl<T> JobHandle<T> {
    pub fn progress(&self) -> Progress {
        match self.progress.lock() {
            Ok(p) => p.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    pub fn cancel(&self) {
        self.cancel.cancel();
    }

    pub fn is_finished(&self) -> bool {
        match &self.task {
            Task::Runtime(t) => t.is_finished(),
            Task::Thread(t) => t.is_finished(),
        }
    }

    /// Wait for the job and take its result; `None` if the job panicked.
    pub fn join(self) -> Option<T> {
        self.result.recv().ok()
    }
}

/// The result of the job in `slot` once it has finished (the slot is emptied): `Some(None)`
/// when the job panicked, `None` while it runs or when there is none.
pub fn take_finished<T>(slot: &mut Option<JobHandle<T>>) -> Option<Option<T>> {
    if slot.as_ref().is_some_and(JobHandle::is_finished) {
        slot.take().map(JobHandle::join)
    } else {
        None
    }
}

impl<T> Drop for JobHandle<T> {
    fn drop(&mut self) {
        self.cancel.cancel();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn cancelled_job_stops_and_reports() {
        let handle = spawn(
            |ctx| {
                for i in 0..10_000 {
                    ctx.report(i as f32 / 10_000.0, "counting");
                    if ctx.check_cancelled().is_err() {
                        return Err(Cancelled);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                Ok(())
            },
            || {},
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert_eq!(handle.progress().stage, "counting");
        handle.cancel();
        assert_eq!(handle.join().unwrap(), Err(Cancelled));
    }

    #[test]
    fn finished_job_returns_its_result() {
        let handle = spawn(
            |ctx| {
                ctx.report(1.0, "done");
                42
            },
            || {},
        );
        assert_eq!(handle.join(), Some(42));
    }
}
