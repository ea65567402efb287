//! The agent process binary (a thin shell over `quadswarm_agent::process`).

use clap::Parser;

/// quadswarm's agent process (started by `quadswarm run`, or by hand from the command line it
/// prints).
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    #[command(flatten)]
    args: quadswarm_agent::process::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    quadswarm::lockstep::init_logging();
    quadswarm_agent::process::run(Cli::parse().args)
}
