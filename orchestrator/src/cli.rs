//! The `quadswarm` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use quadswarm::Scenario;
use quadswarm::transport::WaitStrategy;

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
    /// Write the figures of a finished run (PNG and SVG) into <OUT>/plots/.
    Plot {
        /// A run's output folder.
        out: PathBuf,
    },
    /// Run one agent process (spawned by `run`; start it by hand to debug it).
    Agent(quadswarm_agent::process::ProcessArgs),
    /// Run one plant process (spawned by `run`; start it by hand to debug it).
    Plant(quadswarm_plant::process::ProcessArgs),
    /// Run the leader process (spawned by `run`; start it by hand to debug it).
    Leader(quadswarm_leader::process::ProcessArgs),
}

#[derive(Debug, Clone, clap::Args)]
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
    /// How the processes wait for messages: block, spin, or spin:<duration> (e.g. spin:20us).
    #[arg(long, default_value = "block")]
    pub wait: WaitStrategy,
    /// Stop the run when no process made progress for this long (s).
    #[arg(long, default_value_t = 30.0)]
    pub watchdog: f64,
    /// Do not spawn this process (agent:<id>, plant:<id> or leader; repeatable): print its
    /// command line, to start it by hand (e.g. under `rust-gdb --args`), and wait for it.
    #[arg(long, value_name = "ROLE", value_parser = crate::processes::process_name)]
    pub external: Vec<String>,
    /// Spawn this process under a tool: ROLE=PREFIX, e.g. agent:3='valgrind --tool=callgrind'
    /// (repeatable).
    #[arg(long, value_name = "ROLE=PREFIX", value_parser = parse_wrap)]
    pub wrap: Vec<(String, Vec<String>)>,
}

fn parse_wrap(s: &str) -> Result<(String, Vec<String>), String> {
    let (role, prefix) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected ROLE=PREFIX, e.g. agent:3='perf record'"))?;
    let words = shlex::split(prefix).ok_or_else(|| format!("`{prefix}`: unbalanced quotes"))?;
    if words.is_empty() {
        return Err(format!("`{s}`: the prefix is empty"));
    }
    Ok((crate::processes::process_name(role)?, words))
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            config: None,
            inproc: false,
            out: None,
            quiet: false,
            wait: WaitStrategy::Block,
            watchdog: 30.0,
            external: Vec::new(),
            wrap: Vec::new(),
        }
    }
}

/// The scenario and its text (written into the output folder for the processes).
fn load(config: Option<&PathBuf>) -> Result<(Scenario, String)> {
    Ok(match config {
        Some(p) => {
            let s = Scenario::load(p)?;
            let text = std::fs::read_to_string(p)?;
            (s, text)
        }
        None => (
            Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_NAME.as_ref())?,
            DEFAULT_SCENARIO.to_string(),
        ),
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
    let role = |r: Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Agent(a) => {
            quadswarm::lockstep::init_logging();
            role(quadswarm_agent::process::run(a))
        }
        Command::Plant(a) => {
            quadswarm::lockstep::init_logging();
            role(quadswarm_plant::process::run(a))
        }
        Command::Leader(a) => {
            quadswarm::lockstep::init_logging();
            role(quadswarm_leader::process::run(a))
        }
        Command::Run(args) => run(&args),
        Command::Plot { out } => {
            for f in crate::plot::plot_run(&out)? {
                println!("{}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { config } => {
            let (s, _) = load(Some(&config))?;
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
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
    if args.inproc && (!args.external.is_empty() || !args.wrap.is_empty()) {
        anyhow::bail!("--external and --wrap need the process runtime: drop --inproc");
    }
    let (scenario, text) = load(args.config.as_ref())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out_dir(&scenario.spec.name));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let config_copy = out.join("scenario.toml");
    std::fs::write(&config_copy, &text)
        .with_context(|| format!("cannot write {}", config_copy.display()))?;
    let show = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let result = if args.inproc {
        let mut swarm = crate::inproc::InProcessSwarm::new(&scenario);
        crate::runtime::drive(&scenario, &mut swarm, &out, show)
    } else {
        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        // Ctrl-C: stop at the next wait, stop the children, clean up, report.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
        let opts = crate::processes::ProcessOptions {
            wait: args.wait,
            watchdog: Duration::from_secs_f64(args.watchdog.max(0.1)),
            executable: None,
            external: args.external.clone(),
            wrap: args.wrap.clone(),
        };
        let config_abs = std::fs::canonicalize(&config_copy).unwrap_or(config_copy);
        crate::processes::ProcessSwarm::start(&scenario, &config_abs, &out, opts, interrupted)
            .and_then(|mut swarm| crate::runtime::drive(&scenario, &mut swarm, &out, show))
    }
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
    // Figures help most when a run went wrong: a plotting failure never changes the verdict.
    match crate::plot::plot_run(&out) {
        Ok(files) if !files.is_empty() => {
            println!("figures in {}", out.join("plots").display());
        }
        Ok(_) => {}
        Err(e) => eprintln!("warning: no figures: {e:#}"),
    }
    if !args.inproc {
        println!("process logs in {}", out.join("logs").display());
    }
    Ok(ExitCode::from(match result.summary.outcome {
        Outcome::Converged => 0,
        Outcome::NotConverged => 2,
        Outcome::Diverged => 3,
        Outcome::Incomplete => 1,
    }))
}
