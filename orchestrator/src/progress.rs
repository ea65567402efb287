//! Progress bars: one style for every long command, shown only on a terminal.

use indicatif::{ProgressState, ProgressStyle};

/// `template` with `{rate}` as a whole number of `unit`s per second ("48444 ticks/s"; indicatif's
/// own `{per_sec}` prints "48,444.3589/s").
pub fn style(template: &str, unit: &'static str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .with_key(
            "rate",
            move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.0} {unit}/s", s.per_sec());
            },
        )
        .progress_chars("=> ")
}

/// Whether to colour what goes to stderr: only on a terminal, and never with `NO_COLOR` set
/// (<https://no-color.org>).
pub fn colour_stderr() -> bool {
    std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}
