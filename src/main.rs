//! The `retake` binary: parses arguments and calls the engine. No logic lives here.

use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    cli::install_panic_hook();
    cli::quiet_headless_vulkan();
    cli::run()
}
