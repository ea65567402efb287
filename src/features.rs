//! The optional parts of a build (cargo features of the `quadswarm-orchestrator` package):
//! `hosts` (runs across machines: Zenoh, QUIC, TLS certificates) and `live` (the live view's
//! WebSocket server). A first `cargo run --release` builds neither, for a build in minutes;
//! a command that needs one says so, and how to build it.

/// The error of a command that needs `feature`, in a build without it.
pub fn not_built(what: &str, feature: &str) -> String {
    format!(
        "{what} needs the `{feature}` feature, which this quadswarm was built without: build \
         it with `cargo build --release --features {feature}` (every feature: `--features \
         full`), or run `cargo run --release --features {feature} -- ...`"
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_message_names_what_needs_it_and_the_flag_that_builds_it() {
        let m = super::not_built("`--live`", "live");
        assert!(m.starts_with("`--live` needs the `live` feature"), "{m}");
        assert!(m.contains("cargo build --release --features live"), "{m}");
    }
}
