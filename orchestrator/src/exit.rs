//! The exit codes of `quadswarm`, one meaning each: a CI script can tell a typo (clap's usage
//! error, 2) from a run that ran and failed its check (3) or diverged (4).

use std::process::ExitCode;

/// The run converged (or the command did what it was asked).
pub const OK: u8 = 0;
/// An error: bad input (the file, key or process is named), a failed process, a failed host.
pub const ERROR: u8 = 1;
/// A usage error on the command line: clap's own code, kept.
pub const USAGE: u8 = 2;
/// The run ended but its check failed: a formation error above its bound over the window (or,
/// for `battery`, a case outside its target).
pub const NOT_CONVERGED: u8 = 3;
/// A vehicle diverged (its error crossed the divergence bound, or a value became NaN).
pub const DIVERGED: u8 = 4;
/// `quadswarm replay`: a role did not send what the recording holds (the first difference is
/// told).
pub const REPLAY_DIFFERS: u8 = 5;
/// Two vehicles' collision envelopes overlapped (`[safety]`), whatever the formation error did.
pub const COLLISION: u8 = 6;
/// Stopped by Ctrl-C or SIGTERM; the outputs of the ticks run are kept.
pub const INTERRUPTED: u8 = 130;

/// For `--help` and the README.
pub const HELP: &str = "Exit codes: 0 converged (or done), 1 error (bad input, failed process \
                        or host), 2 usage error, 3 not converged, 4 diverged, 5 a replay that \
                        differs from its recording, 6 collision (two vehicles' envelopes \
                        overlapped), 130 interrupted (Ctrl-C).";

pub fn code(c: u8) -> ExitCode {
    ExitCode::from(c)
}
