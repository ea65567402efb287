//! The plant process binary (a thin shell over `quadswarm_plant::process`).

use clap::Parser;

/// quadswarm's plant process (started by `quadswarm run`, or by hand from the command line it
/// prints).
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    #[command(flatten)]
    args: quadswarm_plant::process::ProcessArgs,
}

fn main() -> anyhow::Result<()> {
    quadswarm::lockstep::init_logging();
    quadswarm_plant::process::run(Cli::parse().args)
}
