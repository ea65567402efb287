//! The `quadswarm` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use quadswarm::Scenario;

use crate::monitor::Outcome;

/// The built-in default scenario (`configs/paper5.toml`), so that a bare `quadswarm` works from
/// any directory.
pub const DEFAULT_SCENARIO: &str = include_str!("../../configs/paper5.toml");
pub const DEFAULT_SCENARIO_NAME: &str = "configs/paper5.toml (built in)";

#[derive(Debug, Parser)]
#[command(
    name = "quadswarm",
    version,
    about = "Fly a simulated quadrotor swarm in formation and check that it converges",
    long_about = "Fly a simulated quadrotor swarm in formation (distributed adaptive backstepping, \
                  see docs/control.md) and check that the formation errors converge.\n\n\
                  With no command, runs the built-in default scenario (configs/paper5.toml).",
    after_help = "Exit codes: 0 converged, 1 error (bad input, failed process), \
                  2 not converged, 3 diverged."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario and print the per-UAV errors and the verdict.
    Run(RunArgs),
    /// Validate a scenario file and print its graph (Lemma 1) without running it.
    Check {
        /// Scenario file (TOML).
        config: PathBuf,
    },
}

#[derive(Debug, Clone, clap::Args, Default)]
pub struct RunArgs {
    /// Scenario file (TOML); the built-in default scenario if omitted.
    pub config: Option<PathBuf>,
    /// Run the whole swarm inside this process instead of one process per role.
    #[arg(long)]
    pub inproc: bool,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not show the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn load(config: Option<&PathBuf>) -> Result<Scenario> {
    Ok(match config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_NAME.as_ref())?,
    })
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(args) => run(&args),
        Command::Check { config } => {
            let s = load(Some(&config))?;
            let ev = s.graph.lemma1_eigenvalues();
            println!(
                "{}: scenario `{}`, {} UAVs, {} ticks of {} s",
                config.display(),
                s.spec.name,
                s.uavs(),
                s.ticks,
                s.dt()
            );
            println!("eigenvalues of L + D (Lemma 1: all > 0): {ev:.4?}");
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn run(args: &RunArgs) -> Result<ExitCode> {
    let scenario = load(args.config.as_ref())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out_dir(&scenario.spec.name));
    if !args.inproc {
        tracing::warn!("the multi-process runtime is not built yet; running in process");
    }
    let mut swarm = crate::inproc::InProcessSwarm::new(&scenario);
    let show = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let result = crate::runtime::drive(&scenario, &mut swarm, &out, show)
        .with_context(|| format!("run of {}", scenario.file.display()))?;
    println!(
        "scenario `{}`: {} ticks in {:.2} s wall ({:.1}x real time); outputs in {}",
        scenario.spec.name,
        result.summary.ticks_run,
        result.wall_seconds,
        result.summary.simulated_time / result.wall_seconds.max(1e-9),
        out.display()
    );
    print!("{}", crate::report::render(&result.summary));
    Ok(ExitCode::from(match result.summary.outcome {
        Outcome::Converged => 0,
        Outcome::NotConverged => 2,
        Outcome::Diverged => 3,
        Outcome::Incomplete => 1,
    }))
}
