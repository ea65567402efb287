//! The `quadswarm` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use quadswarm::Scenario;
use quadswarm::fault::{Fault, FaultKind};
use quadswarm::wiring::ProcessId;
use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::transport::WaitStrategy;

use crate::exit;
use crate::monitor::Outcome;
use crate::runtime::Interrupted;

pub use crate::stdout::say;

/// The scenarios shipped in `configs/`, built in (`quadswarm list`).
pub const BUNDLED: [(&str, &str); 4] = [
    (
        "configs/paper5.toml",
        include_str!("../../configs/paper5.toml"),
    ),
    (
        "configs/paper5-calm.toml",
        include_str!("../../configs/paper5-calm.toml"),
    ),
    (
        "configs/paper5-printed.toml",
        include_str!("../../configs/paper5-printed.toml"),
    ),
    (
        "configs/line8.toml",
        include_str!("../../configs/line8.toml"),
    ),
];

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
    after_help = crate::exit::HELP
)]
pub struct Cli {
    /// More log output on stderr: -v info, -vv debug, -vvv trace (RUST_LOG overrides).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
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
        /// Change one value before checking: a dotted key and a TOML value, e.g.
        /// `--set duration=10 --set check.settle_time=8` (repeatable).
        #[arg(long, value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Remove the shared memory and files of runs whose orchestrator died (never a live run).
    Clean,
    /// List the bundled scenarios (configs/) with their UAVs, length and description.
    List,
    /// Write the figures of a finished run (PNG and SVG) into <OUT>/plots/.
    Plot {
        /// A run's output folder.
        out: PathBuf,
    },
    /// Write a new scenario file for any swarm: N UAVs, a graph, a trajectory (generated,
    /// commented, accepted by `check`).
    New(NewArgs),
    /// Run many seeded, generated scenarios in process (the battery) and write a table
    /// per class of how they end: converged, not converged, diverged, window max.
    Battery(BatteryArgs),
    /// Measure what a tick costs over processes and where the time goes: ticks/s, the
    /// per-tick histogram, the latency of each hop, each process's CPU and context switches,
    /// against the in-process and the transport floors (`--sweep` over swarm sizes).
    Bench(BenchArgs),
    /// The echo side of the bench's transport floor (started by `bench`).
    #[command(hide = true)]
    BenchPong {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        rounds: u64,
        #[arg(long, default_value = "block")]
        wait: WaitStrategy,
    },
    /// Run one agent process (spawned by `run`; start it by hand to debug it).
    Agent(crate::roles::agent::ProcessArgs),
    /// Run one plant process (spawned by `run`; start it by hand to debug it).
    Plant(crate::roles::plant::ProcessArgs),
    /// Run the leader process (spawned by `run`; start it by hand to debug it).
    Leader(crate::roles::leader::ProcessArgs),
    /// Serve as one host of a run across hosts (`run --deploy`): take the orchestrator's job,
    /// start the roles placed here, bridge their topics to the other hosts over Zenoh,
    /// supervise them and clean up. Needs a build with the `hosts` feature.
    Host(crate::host::HostArgs),
    /// Write the credentials of a deployment: a certificate authority and one certificate per
    /// host (for the address of its endpoint), so that every link is QUIC with mutual TLS 1.3
    /// authentication and only this deployment's orchestrator can hand its hosts a run. Needs
    /// a build with the `hosts` feature.
    Keys(KeysArgs),
    /// Replay one role of a recorded run (`run --replayable`) alone, fed from the recording
    /// with exactly what it read in the run, and compare everything it sends with what it
    /// sent, bit for bit: `identical`, or the first tick and field that differ. No other
    /// process and no shared memory are needed; `--from-tick` starts at a keyframe, `--wrap`
    /// under a debugger, `--set` runs a what-if, open loop.
    Replay(crate::replay::ReplayArgs),
}

#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Then copy <OUT>/<host>/ to each host (e.g. scp -rp), and run
  \
    quadswarm host --listen quic/<address>:<port> --name <host> --keys <its folder>
\
    there, and here
  quadswarm run <scenario> --deploy <FILE> --keys <OUT>/<first host>
\
    <OUT>/ca.key signs certificates: it never leaves this machine."
)]
pub struct KeysArgs {
    /// The deployment file: its hosts' names and endpoints.
    pub deploy: PathBuf,
    /// Where to write them (must not exist, or be empty): `ca.crt`, `ca.key`, and a folder per
    /// host with `ca.crt`, `cert.pem`, `key.pem`.
    #[arg(short, long, value_name = "DIR", default_value = "keys")]
    pub out: PathBuf,
}

#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML); the built-in default scenario if omitted.
    pub config: Option<PathBuf>,
    /// Run the whole swarm inside this process instead of one process per role.
    #[arg(long, conflicts_with = "threads")]
    pub inproc: bool,
    /// With --inproc: step the UAVs of each tick on this many cores, the same bits on any
    /// number (default: every core from 24 UAVs up, one below)
    #[arg(long, value_name = "N", requires = "inproc", value_parser = clap::value_parser!(u16).range(1..))]
    pub cores: Option<u16>,
    /// Run every role as a thread of this process, in the same lockstep as the processes but
    /// over the in-process transport instead of shared memory.
    #[arg(long)]
    pub threads: bool,
    /// Run across hosts as this deployment file says (which host runs which roles; README,
    /// "Across hosts"). Each other host runs `quadswarm host --listen <its endpoint>`. Needs a
    /// build with the `hosts` feature.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["inproc", "threads"])]
    pub deploy: Option<PathBuf>,
    /// The orchestrator's credentials for a deployment over quic/ endpoints: the folder
    /// `quadswarm keys` wrote for the first host. Without it only loopback hosts are reached.
    #[arg(long, value_name = "DIR", requires = "deploy")]
    pub keys: Option<PathBuf>,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not show the progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    /// The files to write besides summary.json and scenario.toml, comma-separated: any of
    /// csv (timeseries.csv), mcap (run.mcap), plots (plots/, drawn without the CSV), or none.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        value_name = "LIST",
        default_value = "csv,mcap,plots"
    )]
    pub outputs: Vec<crate::output::Output>,
    /// Also write replay.mcap: every message of every tick and keyframes of every role, for
    /// `quadswarm replay` (about 40x run.mcap's size; README, "Debugging one process").
    #[arg(long)]
    pub replayable: bool,
    /// Watch the run in Foxglove while it flies: a Foxglove WebSocket server on ADDR (this
    /// machine only; default 127.0.0.1:8765) with the channels of run.mcap; paced at 1x real
    /// time unless --realtime says otherwise; the viewer's pause, play and speed reach the run.
    /// Needs a build with the `live` feature.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::live::DEFAULT_ADDR,
          value_parser = crate::live::parse_addr)]
    pub live: Option<std::net::SocketAddr>,
    /// Pace the ticks to wall-clock time: FACTOR simulated seconds per second (default 1).
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1",
          value_parser = parse_factor)]
    pub realtime: Option<f64>,
    /// How the processes wait for messages: auto (poll and yield the CPU as long as this
    /// process's waits usually last, then sleep), block (sleep in the kernel), spin (poll and
    /// yield, never sleep) or spin:<duration> (poll and yield that long, then sleep). The
    /// default is the fastest measured here (BENCHMARKS.md).
    #[arg(long, default_value = DEFAULT_WAIT)]
    pub wait: WaitStrategy,
    /// Stop the run when no tick completed for this long (s), naming the process the swarm
    /// waits for. A tick takes well under a millisecond; 5 s allows for a loaded machine.
    #[arg(long, default_value_t = DEFAULT_WATCHDOG)]
    pub watchdog: f64,
    /// Do not spawn this process (agent:<id>, plant:<id> or leader; repeatable): print its
    /// command line, to start it by hand (e.g. under `rust-gdb --args`), and wait for it.
    #[arg(long, value_name = "ROLE")]
    pub external: Vec<ProcessId>,
    /// Spawn this process under a tool: ROLE=PREFIX, e.g. agent:3='valgrind --tool=callgrind'
    /// (repeatable).
    #[arg(long, value_name = "ROLE=PREFIX", value_parser = parse_wrap)]
    pub wrap: Vec<(ProcessId, Vec<String>)>,
    /// Change one value of the scenario: a dotted key and a TOML value, checked as the file
    /// is, e.g. `--set duration=10 --set check.settle_time=8` (repeatable).
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Inject a fault (tests): KIND:ROLE@TICK, e.g. kill:agent:3@500, stop:plant:2@800,
    /// nan:plant:4@300; KIND is kill, stop, hang, fail or nan (repeatable).
    #[arg(long, hide = true, value_parser = quadswarm::wiring::parse_targeted_fault)]
    pub inject: Vec<(ProcessId, Fault)>,
}

/// `--realtime FACTOR`: finite and above 0.
fn parse_factor(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if f.is_finite() && f > 0.0 => Ok(f),
        Ok(f) => Err(format!(
            "{f}: must be a number above 0 (simulated s per wall-clock s)"
        )),
        Err(e) => Err(format!("{text:?}: {e}")),
    }
}

/// How the processes of a run wait by default: each polls and yields the CPU for as long as
/// its waits usually last, many times over (at least 1 ms, at most 20 ms), then sleeps
/// (`SpinBudget`). On 2 vCPUs it was as fast as never sleeping from 5 to 128 UAVs, and faster
/// than sleeping at once or after a fixed 1 ms at every size (BENCHMARKS.md); a stalled or
/// debugged swarm sleeps.
pub const DEFAULT_WAIT: &str = "auto";

/// Seconds without a completed tick before a run is stopped.
pub const DEFAULT_WATCHDOG: f64 = 5.0;

fn parse_wrap(s: &str) -> Result<(ProcessId, Vec<String>), String> {
    let (role, prefix) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected ROLE=PREFIX, e.g. agent:3='perf record'"))?;
    let words = shlex::split(prefix).ok_or_else(|| format!("`{prefix}`: unbalanced quotes"))?;
    if words.is_empty() {
        return Err(format!("`{s}`: the prefix is empty"));
    }
    Ok((role.parse()?, words))
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            config: None,
            inproc: false,
            cores: None,
            threads: false,
            deploy: None,
            keys: None,
            out: None,
            quiet: false,
            outputs: crate::output::Output::EVERY.to_vec(),
            replayable: false,
            live: None,
            realtime: None,
            wait: DEFAULT_WAIT.parse().unwrap_or_default(),
            watchdog: DEFAULT_WATCHDOG,
            external: Vec::new(),
            wrap: Vec::new(),
            inject: Vec::new(),
            set: Vec::new(),
        }
    }
}

/// The scenario and its text (written into the output folder for the processes).
fn load(config: Option<&PathBuf>, sets: &[String]) -> Result<(Scenario, String)> {
    let (text, name): (String, &Path) = match config {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|source| quadswarm::ConfigError::Io {
                file: p.clone(),
                source,
            })?,
            p,
        ),
        None => (DEFAULT_SCENARIO.to_string(), DEFAULT_SCENARIO_NAME.as_ref()),
    };
    // The text with the overrides is what the run records and its processes read.
    let with_sets = || {
        let s: Vec<String> = sets.iter().map(|s| format!("--set {s}")).collect();
        format!("with {}", s.join(" "))
    };
    let text = quadswarm::config::overrides::apply(&text, name, sets)?;
    let mut scenario = if sets.is_empty() {
        Scenario::from_toml(&text, name)?
    } else {
        Scenario::from_toml(&text, name).with_context(with_sets)?
    };
    if let Some(p) = config {
        scenario.file = p.clone();
    }
    Ok((scenario, text))
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    VERBOSITY.store(cli.verbose, Ordering::Relaxed);
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => report_error(&e),
    }
}

/// Prints an error as the run's headline; the exit code that goes with it.
fn report_error(e: &anyhow::Error) -> ExitCode {
    if e.downcast_ref::<Interrupted>().is_some() {
        eprintln!("interrupted: the outputs of the ticks run are kept");
        exit::code(exit::INTERRUPTED)
    } else {
        eprintln!("error: {e:#}");
        exit::code(exit::ERROR)
    }
}

/// iceoryx2's own log (its `tracing` target) is quieter than ours: its warnings about the
/// dead nodes of crashed runs it cleans up are not the user's business.
pub const DEFAULT_ROLE_LOG: &str = "info,iceoryx2_bb_loggers=error";
/// The orchestrator's default filter.
pub const DEFAULT_ORCHESTRATOR_LOG: &str = "warn,iceoryx2_bb_loggers=error";

/// Logs of a role process: `tracing` to stderr (the orchestrator sends it to the run's log
/// folder); `RUST_LOG` sets the level (default `info`).
fn init_role_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_ROLE_LOG));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .try_init();
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    // A role process logs with `tracing` (RUST_LOG); it is set up here, once for the three.
    let role = |run: Result<()>| run.map(|()| ExitCode::SUCCESS);
    if matches!(
        cli.command,
        Some(Command::Agent(_) | Command::Plant(_) | Command::Leader(_) | Command::Host(_))
    ) {
        init_role_logging();
    }
    if matches!(
        cli.command,
        Some(
            Command::Agent(_) | Command::Plant(_) | Command::Leader(_) | Command::BenchPong { .. }
        )
    ) {
        crate::processes::die_with_parent()?;
    }
    match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Agent(a) => role(crate::roles::agent::run(a)),
        Command::Plant(a) => role(crate::roles::plant::run(a)),
        Command::Leader(a) => role(crate::roles::leader::run(a)),
        Command::Host(a) => role(crate::host::run(a)),
        Command::Run(args) => run(&args),
        Command::New(args) => new_scenario(&args),
        Command::Battery(args) => battery(&args),
        Command::Bench(args) => bench(&args),
        Command::BenchPong {
            run_id,
            rounds,
            wait,
        } => {
            let ns = RunNamespace::new(run_id)?;
            quadswarm_runtime::iceoryx::pingpong::pong(&ns, rounds, wait)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Plot { out } => {
            for f in crate::plot::plot_run(&out)? {
                say(format_args!("{}", f.display()));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Clean => clean(),
        Command::Keys(args) => crate::hosts::keys(&args),
        Command::Replay(args) => crate::replay::run(&args),
        Command::List => list(),
        Command::Check { config, set } => {
            let (s, _) = load(Some(&config), &set)?;
            let ev = s.graph.lemma1_eigenvalues();
            say(format_args!(
                "{}: scenario `{}`, {} UAVs, {} ticks of {} s",
                config.display(),
                s.spec.name,
                s.uavs(),
                s.ticks,
                s.dt()
            ));
            say(format_args!(
                "eigenvalues of L + D (Lemma 1: all > 0): {ev:.4?}"
            ));
            say(format_args!(
                "{}",
                quadswarm::scenario::Feasibility::of(&s).describe()
            ));
            say(format_args!(
                "{}",
                quadswarm::scenario::clearance::Clearance::of(&s).describe()
            ));
            let links = &s.spec.links;
            if links.is_active() {
                say(format_args!("{}", links.describe(s.dt())));
                let graph = &s.spec.graph;
                let union = links.union_edges(graph);
                let leaders = links.union_leaders(graph);
                let lemma = match quadswarm::CommGraph::new(graph.uavs, &union, &leaders) {
                    Ok(g) => format!(
                        "holds (smallest eigenvalue of L + D {:.4})",
                        g.lemma1_min_eigenvalue()
                    ),
                    Err(e) => format!("does NOT hold: {e}"),
                };
                say(format_args!(
                    "the union of the graphs the links switch between ({} edges): Lemma 1 {lemma}",
                    union.len()
                ));
                let bound = s.graph.consensus_delay_bound();
                let longest = s.dt() * links.max_delay_ticks() as f64;
                say(format_args!(
                    "longest delay {:.0} ms; the consensus delay bound pi / (2 lambda_max(L)) of \
                     the graph {:.0} ms (for first-order consensus; the formation loses about \
                     (hops + 1) x delay x leader speed in accuracy well before it: \
                     docs/control.md)",
                    longest * 1e3,
                    bound * 1e3
                ));
                if let Some(cut) = s
                    .link_models()
                    .and_then(|m| m.longest_cut_off(&s.graph, s.ticks))
                {
                    say(format_args!(
                        "switching cuts UAV {} off from the leader for up to {:.2} s (from t = \
                         {:.2} s): no path of up edges to a UAV that sees it; it flies on its \
                         own estimate of the leader's motion meanwhile",
                        cut.uav + 1,
                        s.time(cut.ticks),
                        s.time(cut.from)
                    ));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn init_orchestrator_logging() {
    // `RUST_LOG` wins; otherwise -v, -vv, -vvv raise quadswarm's level over the default.
    let default = match VERBOSITY.load(Ordering::Relaxed) {
        0 => DEFAULT_ORCHESTRATOR_LOG.to_string(),
        1 => "info,iceoryx2_bb_loggers=error,zenoh=warn".to_string(),
        2 => "debug,iceoryx2_bb_loggers=error,zenoh=warn".to_string(),
        _ => "trace".to_string(),
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(crate::progress::colour_stderr())
        .try_init();
}

/// `-v` given this many times.
static VERBOSITY: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

fn run(args: &RunArgs) -> Result<ExitCode> {
    init_orchestrator_logging();
    if args.inproc && (!args.external.is_empty() || !args.wrap.is_empty()) {
        anyhow::bail!("--external and --wrap need the process runtime: drop --inproc");
    }
    if args.threads && (!args.external.is_empty() || !args.wrap.is_empty()) {
        anyhow::bail!("--external and --wrap need the process runtime: drop --threads");
    }
    let outputs = match crate::output::Outputs::from_list(&args.outputs) {
        Ok(o) => o,
        // A usage error, told and exited with as clap does (exit code 2).
        Err(msg) => <Cli as clap::CommandFactory>::command()
            .error(clap::error::ErrorKind::ArgumentConflict, msg)
            .exit(),
    };
    let (scenario, text) = load(args.config.as_ref(), &args.set)?;
    // Before flying: places that bring the envelopes together are said, not refused (a
    // formation whose slots overlap was refused when the scenario loaded).
    for w in quadswarm::scenario::clearance::Clearance::of(&scenario).warnings() {
        tracing::warn!("{}: {w}", scenario.file.display());
    }
    let outputs = crate::output::Outputs {
        replay: args.replayable.then(|| crate::replay::ReplaySource {
            scenario_text: text.clone(),
            faults: args.inject.clone(),
        }),
        live: args.live,
        realtime: args.realtime,
        ..outputs
    };
    if let Some(addr) = args.live
        && !args.quiet
    {
        say(format_args!(
            "live view on ws://{addr}: in Foxglove, Open connection > Foxglove WebSocket"
        ));
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out_dir(&scenario.spec.name));
    crate::output::create_out_dir(&out)?;
    let config_copy = out.join("scenario.toml");
    std::fs::write(&config_copy, &text)
        .with_context(|| format!("cannot write {}", config_copy.display()))?;
    let show = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
    // Ctrl-C or SIGTERM: stop at the next tick (or wait), stop the children, clean up, keep
    // the outputs so far, exit 130.
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let driven = if args.inproc {
        if let Some((id, f)) = args.inject.iter().find(|(_, f)| f.kind != FaultKind::Nan) {
            anyhow::bail!("--inject {f} for {id}: only nan faults exist in process");
        }
        let cores = args.cores.map_or_else(
            || crate::inproc::default_cores(scenario.uavs()),
            usize::from,
        );
        let swarm = crate::inproc::InProcessSwarm::with_faults(&scenario, &args.inject)?;
        let mut swarm = swarm.in_parallel(cores > 1);
        crate::inproc::on_cores(cores, || {
            crate::runtime::drive_until(&scenario, &mut swarm, &out, &outputs, show, &interrupted)
        })?
    } else if args.threads {
        let watchdog = Duration::from_secs_f64(args.watchdog.max(0.1));
        crate::threads::ThreadSwarm::start(
            &scenario,
            args.wait,
            watchdog,
            &args.inject,
            interrupted.clone(),
        )
        .and_then(|mut swarm| {
            crate::runtime::drive_until(&scenario, &mut swarm, &out, &outputs, show, &interrupted)
        })
    } else {
        let deploy = match &args.deploy {
            Some(file) => Some(crate::hosts::load_deploy(
                file,
                &scenario,
                args.keys.as_deref(),
            )?),
            None => None,
        };
        let opts = crate::processes::ProcessOptions {
            wait: args.wait,
            watchdog: Duration::from_secs_f64(args.watchdog.max(0.1)),
            executable: None,
            external: args.external.clone(),
            wrap: args.wrap.clone(),
            inject: args.inject.clone(),
            latency_dir: None,
            grant_cap: None,
            deploy,
            pin_by_cut: false,
        };
        let config_abs = std::fs::canonicalize(&config_copy).unwrap_or(config_copy);
        crate::processes::ProcessSwarm::start(
            &scenario,
            &config_abs,
            &out,
            opts,
            interrupted.clone(),
        )
        .and_then(|mut swarm| {
            crate::runtime::drive_until(&scenario, &mut swarm, &out, &outputs, show, &interrupted)
        })
    };
    let (result, figures) = match driven {
        Ok(d) => (d.result, d.figures),
        Err(e) => (Err(e), None),
    };
    // Figures help most when a run went wrong: drawn whenever the run recorded a tick, and a
    // plotting failure never changes the verdict.
    let draw = |figures: Option<crate::plot::FigureRecorder>| {
        let Some(figures) = figures else { return };
        match figures.draw(&out) {
            Ok(files) if !files.is_empty() => {
                say(format_args!("figures in {}", out.join("plots").display()));
            }
            Ok(_) => {}
            Err(e) => tracing::info!("no figures: {e:#}"),
        }
    };
    let result = match result {
        Ok(r) => r,
        Err(e) => {
            // The headline first; the figures of the ticks run follow, except after Ctrl-C:
            // whoever pressed it wants the prompt back now.
            let e = e.context(format!("run of {}", scenario.file.display()));
            let code = report_error(&e);
            if e.downcast_ref::<Interrupted>().is_some() {
                if out.join("timeseries.csv").exists() {
                    eprintln!("figures: quadswarm plot {}", out.display());
                }
            } else {
                draw(figures);
            }
            return Ok(code);
        }
    };
    say(format_args!(
        "scenario `{}`: {} ticks in {:.2} s wall ({:.1}x real time); outputs in {}",
        scenario.spec.name,
        result.summary.ticks_run,
        result.wall_seconds,
        result.summary.simulated_time / result.wall_seconds.max(1e-9),
        out.display()
    ));
    say(format_args!(
        "{}",
        crate::report::render(&result.summary).trim_end()
    ));
    draw(figures);
    if !args.inproc && !args.threads {
        say(format_args!(
            "process logs in {}",
            out.join("logs").display()
        ));
    }
    Ok(exit::code(match result.summary.outcome {
        Outcome::Converged => exit::OK,
        Outcome::NotConverged => exit::NOT_CONVERGED,
        Outcome::Diverged => exit::DIVERGED,
        Outcome::Collision => exit::COLLISION,
        Outcome::Incomplete => exit::ERROR,
    }))
}

/// `quadswarm list`: the bundled scenarios, read from the copies built into the binary.
fn list() -> Result<ExitCode> {
    for (file, text) in BUNDLED {
        let s = Scenario::from_toml(text, file.as_ref())?;
        say(format_args!(
            "{file:<28} {:>2} UAVs {:>6.0} s  {}",
            s.uavs(),
            s.spec.duration,
            s.spec.description
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// `quadswarm clean`: removes every run whose owner is gone, and says what it removed.
fn clean() -> Result<ExitCode> {
    let removed = RunNamespace::cleanup_stale().context("cleaning up stale runs")?;
    if removed.is_empty() {
        say(format_args!("no stale runs"));
    }
    for (ns, r) in &removed {
        say(format_args!(
            "removed run {}: {} files in /dev/shm, {} under {}",
            ns.run_id(),
            r.shm_files,
            r.root_files,
            ns.root_path().display()
        ));
    }
    let live = RunNamespace::list_runs()
        .map(|runs| runs.len())
        .unwrap_or(0);
    if live > 0 {
        say(format_args!(
            "{live} run(s) with a live owner left untouched"
        ));
    }
    Ok(ExitCode::SUCCESS)
}

// ---------------------------------------------------------------------------------------------
// `quadswarm new` (the generator itself is `quadswarm::generate`)

#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Example: quadswarm new --uavs 12 --graph random --seed 7 -o configs/x.toml\n\
                        Gains, delta, vehicle and remedies are paper5-calm's. The same flags give \
                        the same file on every machine."
)]
pub struct NewArgs {
    /// Number of UAVs (ids 1..=N).
    #[arg(long, value_name = "N")]
    pub uavs: usize,
    /// Communication graph; random is a seeded spanning tree plus extra edges, so always
    /// connected.
    #[arg(long, default_value = "ring",
          value_parser = choice(&quadswarm::generate::GraphKind::NAMES,
                                str::parse::<quadswarm::generate::GraphKind>))]
    pub graph: quadswarm::generate::GraphKind,
    /// Seed of every random choice (random graph, masses, offset directions).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// UAVs that see the leader, as a comma list of ids (e.g. 1,5) [default: --leader-count 1].
    #[arg(
        long,
        value_name = "IDS",
        value_delimiter = ',',
        conflicts_with = "leader_count"
    )]
    pub leaders: Vec<usize>,
    /// How many UAVs see the leader, chosen for you: the star's hub first, otherwise evenly
    /// spread over the ids [default: 1].
    #[arg(long, value_name = "K")]
    pub leader_count: Option<usize>,
    /// The leader's trajectory n(t): helix is line8's (constant yaw), polynomial the paper's
    /// (its yaw turns, psi_0 = t).
    #[arg(long, default_value = "helix",
          value_parser = choice(&quadswarm::generate::TrajectoryKind::NAMES,
                                str::parse::<quadswarm::generate::TrajectoryKind>))]
    pub trajectory: quadswarm::generate::TrajectoryKind,
    /// Disturbances on every UAV: none (as paper5-calm) or the paper's (as paper5).
    #[arg(long, default_value = "none",
          value_parser = choice(&quadswarm::generate::DISTURBANCE_NAMES,
                                quadswarm::generate::parse_disturbance))]
    pub disturbance: quadswarm::config::DisturbanceKind,
    /// The desired heading's constant rate psi_0' (rad/s) [default: 1 for polynomial, the
    /// paper's psi_0 = t; 0, a constant heading, for the other trajectories].
    #[arg(long, value_name = "RAD_PER_S", allow_negative_numbers = true)]
    pub yaw_rate: Option<f64>,
    /// The leader's horizontal speed (m/s) on circle, helix or lemniscate: r omega on circle
    /// and helix, the peak (at the crossing) on the lemniscate [default: omega = 0.1 rad/s].
    /// Refused where the path would need more than the controller's accel_limit on an axis.
    #[arg(long, value_name = "M_PER_S")]
    pub speed: Option<f64>,
    /// The radius (m) of circle and helix, the half-width of the lemniscate [default: 3].
    #[arg(long, value_name = "METRES")]
    pub radius: Option<f64>,
    /// Mass range (kg), MIN,MAX or MIN..MAX: each UAV's mass is drawn uniformly from it
    /// [default: every UAV has vehicle.default's mass].
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_mass_range)]
    pub mass: Option<[f64; 2]>,
    /// Distance (m) of each UAV's start from its formation position n(0) + F_i(0), in a
    /// seeded random direction.
    #[arg(long, value_name = "METRES", default_value_t = 1.0)]
    pub offset: f64,
    /// Start each UAV from the slot across the formation (UAV i + N/2's) instead of its own,
    /// so that every straight path to the slots crosses the middle: a test of collision
    /// avoidance.
    #[arg(long)]
    pub crossing: bool,
    /// Simulated time (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 120.0)]
    pub duration: f64,
    /// Tick length (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.001)]
    pub dt: f64,
    /// Scenario name [default: <graph><N>-<trajectory>-s<seed>].
    #[arg(long)]
    pub name: Option<String>,
    /// Links: delay every message between neighbours and from the leader by this much (ms,
    /// rounded to ticks).
    #[arg(long, value_name = "MS")]
    pub delay: Option<f64>,
    /// Links: lose each message between neighbours and from the leader with this probability.
    #[arg(long, value_name = "P")]
    pub drop: Option<f64>,
    /// Links: seeded random switching, each edge up and down for MIN..MAX seconds in turn
    /// (a neighbour whose edge is down is left out of the consensus for that tick).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_dwell)]
    pub switching: Option<[f64; 2]>,
    /// Links: the switching stops at this time (s) and every edge stays up to the end, so that
    /// the run shows how the swarm recovers after its last rejoin.
    #[arg(long, value_name = "SECONDS", requires = "switching")]
    pub switching_until: Option<f64>,
    /// Links: lose messages the more the farther apart the two vehicles (or a vehicle and the
    /// leader) are, half of them at this distance (log-distance path loss, exponent 2, 4 dB
    /// shadowing).
    #[arg(long, value_name = "METRES")]
    pub path_loss: Option<f64>,
    /// Links: bursts of loss, a Gilbert-Elliott channel on each direction of every link: a
    /// burst every GOOD s on average, BAD s long on average, every message in it lost.
    #[arg(long, value_name = "GOOD,BAD", value_parser = parse_burst)]
    pub burst: Option<[f64; 2]>,
    /// Star only: the hub's id [default: 1].
    #[arg(long, value_name = "ID")]
    pub hub: Option<usize>,
    /// Random only: probability of an edge between each pair the spanning tree leaves
    /// unlinked [default: 0.1].
    #[arg(long, value_name = "P", conflicts_with = "degree")]
    pub extra_edges: Option<f64>,
    /// Random only: the average degree to reach with extra edges instead (2(N-1)/N is the
    /// tree alone, N-1 the complete graph).
    #[arg(long, value_name = "D")]
    pub degree: Option<f64>,
    /// Output file; `-` or none prints the scenario to stdout.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

impl NewArgs {
    fn spec(&self) -> quadswarm::generate::GenerateSpec {
        use quadswarm::generate::{LeaderLinks, RandomDensity};
        let leaders = if self.leaders.is_empty() {
            LeaderLinks::Count(self.leader_count.unwrap_or(1))
        } else {
            LeaderLinks::Ids(self.leaders.clone())
        };
        let density = match (self.extra_edges, self.degree) {
            (Some(p), _) => Some(RandomDensity::ExtraEdgeProbability(p)),
            (None, Some(d)) => Some(RandomDensity::AverageDegree(d)),
            (None, None) => None,
        };
        quadswarm::generate::GenerateSpec {
            name: self.name.clone(),
            uavs: self.uavs,
            graph: self.graph,
            seed: self.seed,
            leaders,
            density,
            hub: self.hub,
            trajectory: self.trajectory,
            disturbance: self.disturbance,
            yaw_rate: self.yaw_rate,
            speed: self.speed,
            radius: self.radius,
            mass: self.mass,
            offset: self.offset,
            crossing: self.crossing,
            duration: self.duration,
            dt: self.dt,
            delay_ms: self.delay,
            drop: self.drop,
            switching: self.switching,
            switching_until: self.switching_until,
            path_loss: self.path_loss,
            burst: self.burst,
        }
    }
}

/// Two numbers `A,B`; `expected` says what they are, for the error. Whether they make sense
/// is the generator's to say.
fn parse_pair(s: &str, expected: &str) -> Result<[f64; 2], String> {
    let bad = || format!("`{s}`: expected {expected}");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    Ok([
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ])
}

/// `MIN,MAX` (s) of `--switching`.
fn parse_dwell(s: &str) -> Result<[f64; 2], String> {
    parse_pair(s, "MIN,MAX in seconds, e.g. 1,10")
}

/// `GOOD,BAD` (s) of `--burst`.
fn parse_burst(s: &str) -> Result<[f64; 2], String> {
    parse_pair(s, "GOOD,BAD in seconds, e.g. 5,0.5")
}

/// A value parser that lists `names` in the help and parses with `parse`.
fn choice<T: Clone + Send + Sync + 'static>(
    names: &'static [&'static str],
    parse: fn(&str) -> Result<T, quadswarm::generate::GenerateError>,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(names).try_map(move |s| parse(&s))
}

/// `MIN,MAX` or `MIN..MAX` (kg); whether the range makes sense is the generator's to say.
fn parse_mass_range(s: &str) -> Result<[f64; 2], String> {
    let bad = || format!("`{s}`: expected MIN,MAX or MIN..MAX in kg, e.g. 2.0,3.0");
    let (lo, hi) = s
        .split_once("..")
        .or_else(|| s.split_once(','))
        .ok_or_else(bad)?;
    let parse = |x: &str| x.trim().parse::<f64>().map_err(|_| bad());
    Ok([parse(lo)?, parse(hi)?])
}

fn new_scenario(args: &NewArgs) -> Result<ExitCode> {
    let text =
        quadswarm::generate::generate(&args.spec()).context("cannot generate the scenario")?;
    let file = args.output.as_deref().filter(|p| p.as_os_str() != "-");
    let label = file.map_or_else(|| PathBuf::from("<stdout>"), PathBuf::from);
    // Load it exactly as `check` will before writing, so a refused file is never handed out.
    let scenario = Scenario::from_toml(&text, &label)
        .context("the generated scenario does not load (a bug in `quadswarm new`)")?;
    match file {
        Some(path) => write_new_file(path, &text, args.force)?,
        None => print!("{text}"),
    }
    let g = &scenario.graph;
    eprintln!(
        "{}: {} UAVs, {} edges, leader links {:?}, smallest eigenvalue of L + D {:.4}, \
         max {} hops from the leader",
        label.display(),
        scenario.uavs(),
        scenario.spec.graph.edges.len(),
        scenario.spec.graph.leader,
        g.lemma1_min_eigenvalue(),
        g.max_hops_from_leader()
    );
    Ok(ExitCode::SUCCESS)
}

/// Writes `text` to `path`; an existing file only with `force`.
fn write_new_file(path: &std::path::Path, text: &str, force: bool) -> Result<()> {
    use std::io::Write as _;
    let mut options = std::fs::OpenOptions::new();
    if force {
        options.write(true).create(true).truncate(true);
    } else {
        // create_new: no window between an existence check and the write.
        options.write(true).create_new(true);
    }
    let mut f = options.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            anyhow::anyhow!("{} exists: pass --force to overwrite it", path.display())
        } else {
            anyhow::Error::new(e).context(format!("cannot create {}", path.display()))
        }
    })?;
    f.write_all(text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// `quadswarm battery` (the cases, runs and tables are `crate::battery`)

#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Each case is a `quadswarm new` scenario (the recommended controller, \
                        paper5-calm's, untuned; or --controller's) drawn from the seed and run in process; nothing per run is \
                        written, only battery.md (the tables, also printed) and battery.csv \
                        (every case, with the `quadswarm new` line that rebuilds it). The \
                        tables do not depend on --jobs.\n\n\
                        Exit codes: 0 every case meets the targets (no case diverges, every \
                        calm window max < 0.05 m, every disturbed one < 0.2 m), 3 some case \
                        misses them, 1 error, 2 usage error, 130 interrupted (Ctrl-C; nothing is written)."
)]
pub struct BatteryArgs {
    /// Number of cases (graph, path and disturbance cycle through every combination every
    /// 50 cases, and with --links graph, disturbance and link class every 60; the rest is
    /// drawn).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
    pub count: u64,
    /// Seed of every drawn value: the same seed gives the same cases and tables everywhere.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulated time of each case (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 120.0)]
    pub duration: f64,
    /// Cases run at once, one thread each [default: the cores available].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub jobs: Option<u64>,
    /// Folder for battery.md and battery.csv [default: a new runs/battery-<unix time>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Fly this scenario file's [gains], [delta] and [remedies] on every case instead of the
    /// generator's (paper5-calm's), to try a tuning on the whole battery.
    #[arg(long, value_name = "FILE")]
    pub controller: Option<PathBuf>,
    /// The link axis: every case also flies a `[links]` section (in turn a delay of 0-50 ms,
    /// drops of 0-30 %, bursts of loss, path loss, random switching with dwell times of 1-10 s
    /// until 30 s before the end, or delay, drops and switching at once), and the tables add a
    /// row per link class and model size.
    #[arg(long)]
    pub links: bool,
    /// The safety axis: every case starts 0-30 m off its slot (every other ten from the slot
    /// across the formation, so that the paths cross) and flies twice, without and with the
    /// safety layer; the tables set collisions, deadlocks and errors side by side.
    #[arg(long, conflicts_with = "links")]
    pub safety: bool,
    /// Do not show the progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

impl BatteryArgs {
    fn spec(&self) -> Result<crate::battery::BatterySpec> {
        let count = usize::try_from(self.count).context("--count: too many cases")?;
        let jobs = match self.jobs {
            Some(j) => usize::try_from(j).context("--jobs: too many threads")?,
            None => crate::battery::default_jobs(),
        };
        let controller = match &self.controller {
            Some(path) => Some(
                crate::battery::Controller::load(path)
                    .with_context(|| format!("--controller {}", path.display()))?,
            ),
            None => None,
        };
        Ok(crate::battery::BatterySpec {
            count,
            seed: self.seed,
            duration: self.duration,
            jobs,
            controller,
            links: self.links,
            safety: self.safety,
        })
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Scenario file (TOML); the built-in default scenario if omitted.
    pub config: Option<PathBuf>,
    /// Ticks to run (at most the scenario's).
    #[arg(long, default_value_t = 10_000)]
    pub ticks: u64,
    /// How the processes wait for messages: auto, block, spin, or spin:<duration> (see `run`).
    #[arg(long, default_value = DEFAULT_WAIT)]
    pub wait: WaitStrategy,
    /// Run every process on these CPUs, e.g. 0 or 0-1 (default: wherever the scheduler puts
    /// them).
    #[arg(long, value_name = "CPUS")]
    pub pin: Option<crate::bench::CpuList>,
    /// Pin each UAV's agent and plant to one CPU by a cut of the graph, neighbours together
    /// (the UAVs in order of their hops from the leader, in equal runs per CPU); the leader
    /// with the first run, the orchestrator unpinned.
    #[arg(long, conflicts_with = "pin")]
    pub pin_by_cut: bool,
    /// Print the report as one JSON object (ticks per second under `ticks_per_s`).
    #[arg(long)]
    pub json: bool,
    /// Bench generated ring and random swarms of these sizes instead, e.g. 5,10,20,40,64.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',')]
    pub sweep: Vec<usize>,
    /// With --sweep: bench every swarm with each of these wait strategies in turn, e.g.
    /// auto,block,spin (default: the one of --wait).
    #[arg(
        long,
        value_name = "W,W,...",
        value_delimiter = ',',
        requires = "sweep"
    )]
    pub waits: Vec<WaitStrategy>,
    /// Round trips of the transport floor per wait strategy (0: skip it).
    #[arg(long, default_value_t = 20_000)]
    pub rounds: u64,
    /// Do not measure the hop latencies (each costs a clock read per message).
    #[arg(long)]
    pub no_hops: bool,
    /// Output folder (logs, bench.json, the sweep's table and figure) [default: runs/bench-<unix time>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Do not show progress.
    #[arg(short, long)]
    pub quiet: bool,
    /// Run the swarm across the hosts of this deployment (as `run --deploy`); each other
    /// host runs `quadswarm host`.
    #[arg(long, value_name = "FILE", conflicts_with = "sweep")]
    pub deploy: Option<PathBuf>,
    /// The orchestrator's credentials for `--deploy` (as `run --keys`).
    #[arg(long, value_name = "DIR", requires = "deploy")]
    pub keys: Option<PathBuf>,
}

fn bench(args: &BenchArgs) -> Result<ExitCode> {
    init_orchestrator_logging();
    if let Some(cpus) = &args.pin {
        crate::bench::pin_to(&cpus.0)?;
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(crate::bench::default_out_dir);
    crate::output::create_out_dir(&out)?;
    let show = !args.quiet && !args.json && std::io::IsTerminal::is_terminal(&std::io::stderr());
    // Ctrl-C: the swarm stops at once and its shared memory is removed (exit 130).
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let opts = crate::bench::BenchOptions {
        ticks: args.ticks,
        wait: args.wait,
        pingpong_rounds: args.rounds,
        hops: !args.no_hops,
        interrupted,
        deploy: None,
        pin_by_cut: args.pin_by_cut,
    };
    if !args.sweep.is_empty() {
        if let Some(n) = args.sweep.iter().find(|&&n| n < 3) {
            anyhow::bail!("--sweep {n}: a generated swarm has at least 3 UAVs");
        }
        let opts = crate::bench::BenchOptions {
            pingpong_rounds: 0,
            hops: false,
            ..opts
        };
        let waits = if args.waits.is_empty() {
            vec![args.wait]
        } else {
            args.waits.clone()
        };
        let rows = crate::bench::sweep::sweep(&args.sweep, &waits, &out, &opts, |r| {
            if show {
                eprintln!(
                    "{} {} --wait {}: {:.0} ticks/s, {:.1} us per UAV-tick, started in {:.1} s",
                    r.graph, r.uavs, r.wait, r.ticks_per_s, r.us_per_uav_tick, r.startup_s
                );
            }
        })?;
        if args.json {
            say(format_args!("{}", serde_json::to_string_pretty(&rows)?));
        } else {
            say(format_args!("{}", crate::bench::sweep::table(&rows)));
            say(format_args!("table, JSON and figure in {}", out.display()));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (scenario, text) = load(args.config.as_ref(), &[])?;
    let config = out.join("scenario.toml");
    std::fs::write(&config, &text).with_context(|| format!("cannot write {}", config.display()))?;
    let config = std::fs::canonicalize(&config).unwrap_or(config);
    let opts = crate::bench::BenchOptions {
        deploy: match &args.deploy {
            Some(file) => Some(crate::hosts::load_deploy(
                file,
                &scenario,
                args.keys.as_deref(),
            )?),
            None => None,
        },
        ..opts
    };
    let report = crate::bench::bench(&scenario, &config, &out, &opts, show)
        .with_context(|| format!("bench of {}", scenario.file.display()))?;
    let json = serde_json::to_string_pretty(&report)?;
    let file = out.join("bench.json");
    std::fs::write(&file, &json).with_context(|| format!("cannot write {}", file.display()))?;
    if args.json {
        say(format_args!("{json}"));
    } else {
        say(format_args!("{report}"));
        say(format_args!("report in {}", file.display()));
    }
    Ok(ExitCode::SUCCESS)
}

fn battery(args: &BatteryArgs) -> Result<ExitCode> {
    use crate::battery;
    let spec = args.spec()?;
    spec.validate().context("battery")?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out_dir("battery"));
    // The folder first: a battery that cannot write its table should not run for minutes.
    crate::output::create_out_dir(&out)?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let show = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let progress = battery_progress(spec.count as u64, show);
    let missed = std::sync::atomic::AtomicUsize::new(0);
    let on_case = |r: &battery::CaseResult| {
        if !r.meets_target() {
            missed.fetch_add(1, Ordering::Relaxed);
        }
        progress.inc(1);
        progress.set_message(format!("{} off target", missed.load(Ordering::Relaxed)));
    };
    let start = std::time::Instant::now();
    let results = battery::run_battery(&spec, &interrupted, &on_case);
    progress.finish_and_clear();
    let results = match results {
        Err(battery::BatteryError::Interrupted) => {
            eprintln!("interrupted: no table written");
            return Ok(exit::code(exit::INTERRUPTED));
        }
        r => r.context("battery")?,
    };
    let wall = start.elapsed().as_secs_f64();
    let threads = spec.jobs.min(results.len());
    let md = battery::markdown(&spec, &results);
    for (name, text) in [
        ("battery.md", md.clone()),
        ("battery.csv", battery::csv(&spec, &results)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    say(format_args!("{}", md.trim_end()));
    say(format_args!(
        "\n{} cases in {wall:.1} s wall on {threads} thread{}; battery.md and battery.csv in {}",
        results.len(),
        if threads == 1 { "" } else { "s" },
        out.display()
    ));
    Ok(if battery::targets_met(&results) {
        ExitCode::SUCCESS
    } else {
        exit::code(exit::NOT_CONVERGED)
    })
}

/// A bar over the cases (hidden off a terminal), like `run`'s over the ticks.
fn battery_progress(cases: u64, show: bool) -> indicatif::ProgressBar {
    let bar = if show {
        indicatif::ProgressBar::new(cases)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(crate::progress::style(
        "{spinner} [{bar:30}] case {pos}/{len}  {msg}  {rate}  elapsed {elapsed}  eta {eta}",
        "cases",
    ));
    bar
}

#[cfg(test)]
mod cli_tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_has_no_clashing_flags() {
        Cli::command().debug_assert();
    }

    #[test]
    fn a_run_writes_every_output_by_default_however_it_is_built() {
        let Some(Command::Run(parsed)) = Cli::parse_from(["quadswarm", "run"]).command else {
            panic!("`quadswarm run` is a run");
        };
        assert_eq!(parsed.outputs, RunArgs::default().outputs);
        assert_eq!(
            crate::output::Outputs::from_list(&parsed.outputs),
            Ok(crate::output::Outputs::ALL)
        );
    }

    #[test]
    fn every_scenario_in_configs_is_listed() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        let mut files: Vec<String> = std::fs::read_dir(&dir)
            .expect("configs/")
            .filter_map(|e| e.ok())
            .map(|e| format!("configs/{}", e.file_name().to_string_lossy()))
            .filter(|f| f.ends_with(".toml"))
            .collect();
        files.sort();
        let mut listed: Vec<String> = BUNDLED.iter().map(|(f, _)| f.to_string()).collect();
        listed.sort();
        assert_eq!(files, listed);
        for (file, text) in BUNDLED {
            Scenario::from_toml(text, file.as_ref()).expect("a bundled scenario is valid");
        }
    }
}
