//! The leader process binary (a thin shell over `quadswarm_leader::process`).

use clap::Parser;

/// quadswarm's leader process (started by `quadswarm run`, or by hand from the command line it
/// prints).
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    #[command(flatten)]
    args: quadswarm_leader::process::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    quadswarm::lockstep::init_logging();
    quadswarm_leader::process::run(Cli::parse().args)
}
