//! The one way every part of the orchestrator (the CLI, the process runtime, the host) tells
//! the user something on stdout: a line at a time, and nothing once stdout is closed, so that
//! the supervisors report without depending on the CLI.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set once stdout is closed (a pipe into `head`): later output is dropped quietly.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Prints a line to stdout. A closed stdout is not an error of the run: the run goes on and
/// writes its files, and nothing more is printed.
pub fn say(args: std::fmt::Arguments) {
    use std::io::Write;
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if writeln!(out, "{args}").and_then(|()| out.flush()).is_err() {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
    }
}
