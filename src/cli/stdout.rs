//! Standard output for scripts: `outln!`/`out!` instead of `println!`/`print!`, so that a
//! reader that stops early (`retake diff a b --json | head`) ends the program quietly with
//! exit code 0, as Unix tools do, instead of a "failed printing to stdout" panic; any other
//! write error is reported as one line and exit code 1.
//!
//! Also the interrupt handling of long commands: the first Ctrl-C (SIGINT) or SIGTERM
//! cancels the running job through its [`CancelToken`], so it stops at its next check and
//! removes its temporary files (no partial output is left); a second one ends the program
//! at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use retake::engine::job::CancelToken;

/// Writes a line to stdout (like `println!`), see the module doc.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut lock = std::io::stdout().lock();
        if let Err(e) = writeln!(lock, $($arg)*).and_then(|()| lock.flush()) {
            $crate::cli::stdout::failed(e);
        }
    }};
}

/// Writes to stdout (like `print!`), see the module doc.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut lock = std::io::stdout().lock();
        if let Err(e) = write!(lock, $($arg)*).and_then(|()| lock.flush()) {
            $crate::cli::stdout::failed(e);
        }
    }};
}

/// Ends the program after a failed write to stdout.
pub fn failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("retake: error: writing to standard output: {e}");
    std::process::exit(1);
}

/// Set by SIGINT / SIGTERM (after the first, a second one terminates at once).
fn interrupted() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Order matters: the conditional default runs first and sees the flag unset
            // the first time; the second signal finds it set and terminates.
            let _ = signal_hook::flag::register_conditional_default(sig, Arc::clone(&flag));
            let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
        }
        flag
    })
}

/// A cancel token that an interrupt (SIGINT / SIGTERM) cancels.
pub fn interruptible_token() -> CancelToken {
    let token = CancelToken::default();
    let flag = Arc::clone(interrupted());
    let watched = token.clone();
    std::thread::spawn(move || loop {
        if flag.load(Ordering::Relaxed) {
            eprintln!("retake: interrupted; stopping and removing unfinished files");
            watched.cancel();
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    });
    token
}
