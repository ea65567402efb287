//! `quadswarm replay`: one role of a recorded run, run alone from its recording, with what it
//! sends compared with what it sent in the run, bit for bit.
//!
//! `quadswarm run --replayable` writes `replay.mcap` beside the other outputs: an
//! [MCAP](https://mcap.dev) file with every message of every tick of the run, whatever the
//! runtime (in process, threads, processes, hosts: the orchestrator receives every topic).
//!
//! | channel | message | written by |
//! |---|---|---|
//! | `reference` | `quadswarm::Reference` | the leader |
//! | `state/<i>` | `quadswarm::PlantState` | plant `i` |
//! | `shared/<i>` | `quadswarm::SharedData` | agent `i`, to its neighbours |
//! | `command/<i>` | `quadswarm::Command` | agent `i`, to plant `i` |
//! | `telemetry/<i>` | `quadswarm::ControllerTelemetry` | agent `i` |
//! | `keyframe/<role>` | the role's whole state (`agent-3`, `plant-2`, `leader`) | the recorder |
//!
//! Channels are the lockstep protocol's service names; message encoding `postcard` (the
//! message's fields in declaration order; every `f64` as its 8 bytes, so a NaN keeps its
//! bits), no schema, the Rust type in the channel's metadata (`type`). Log and publish time
//! are the **tick** (not nanoseconds: this file is for replay; `run.mcap` is the one to view).
//! The send-time stamp of each message (`sent_ns`, wall clock) is recorded as 0. A metadata
//! record `quadswarm.replay` comes first: the layout `version`, the run's `scenario` (the TOML
//! text, so a recording replays without its folder), the NaN `faults` injected, the
//! `keyframe_interval`; `quadswarm.replay.end` comes last: the `last_tick` and the recorder's
//! own replay verdict (`replayed`).
//!
//! **Keyframes**: every second of simulated time (`keyframe_interval` ticks) each role's whole
//! state (its pure logic's value, postcard) before that tick. The orchestrator cannot see
//! inside another process, so it keeps a replica of every role, stepped on the recorded
//! messages exactly as `replay` steps one, and compares what each sends with what the role
//! sent at every tick. Its keyframes are therefore the role's state as long as the role
//! replays identically; a role that does not is named (in the log and in `replayed`), and has
//! no keyframes after the tick it first differed, so that a replay from a later tick is
//! refused rather than wrong.
//!
//! A replay reads only the channels of its role, from the first chunk that holds its
//! keyframe, checks each chunk's CRC before reading its messages, and each message's encoding
//! and tick: a damaged file is named with the channel and tick where it stops making sense.

pub mod compare;
pub mod format;
pub mod read;
pub mod record;
pub mod replica;
pub mod tick;
pub mod whatif;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use quadswarm::Scenario;
use quadswarm::wiring::{ProcessId, Topic};

use compare::Difference;
use format::Sent;
use read::{Item, Recording};
use replica::Replica;
use tick::TickMessages;

pub use record::{ReplayRecorder, ReplaySource};

/// `quadswarm replay RUN ROLE...`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The run's output folder (or its replay.mcap), recorded with `run --replayable`.
    pub run: PathBuf,
    /// The roles to replay: agent:<id>, plant:<id>, leader, or all.
    #[arg(required = true, value_name = "ROLE")]
    pub roles: Vec<String>,
    /// Start at this tick, from the role's keyframe at or before it (one every second of
    /// simulated time): the ticks from the keyframe on are replayed and compared.
    #[arg(long, default_value_t = 0, value_name = "K")]
    pub from_tick: u64,
    /// Stop after this tick (default: the last one recorded).
    #[arg(long, value_name = "K")]
    pub to_tick: Option<u64>,
    /// Run the replay under a tool, e.g. 'rust-gdb --args' or 'valgrind': this command is
    /// started again under it, for one role.
    #[arg(long, value_name = "PREFIX")]
    pub wrap: Option<String>,
    /// What-if, open loop: change one value of the recorded scenario (a dotted key and a TOML
    /// value, e.g. gains.k_h=2; repeatable), replay the role with it against the same
    /// recorded inputs, and plot what it sends against what the run recorded.
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Where the what-if writes its figure and CSV (default: <RUN>/whatif-<role>/).
    #[arg(long, value_name = "DIR", requires = "set")]
    pub out: Option<PathBuf>,
}

/// How one role's replay went.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub role: ProcessId,
    /// The first tick replayed: 0, or the keyframe's.
    pub first: u64,
    /// The last tick replayed and compared (`None`: the recording had none from `first`).
    pub last: Option<u64>,
    /// The first difference from the recording, if any (the replay stops there).
    pub difference: Option<Difference>,
    /// The first value the role sent that is not finite: tick and `topic.field`.
    pub non_finite: Option<(u64, String)>,
    /// The tick inside which a recording cut short ends (not replayed).
    pub cut_inside: Option<u64>,
    /// From the start to the first tick replayed (opening the file, finding the keyframe).
    pub startup: Duration,
    pub total: Duration,
}

/// What a replay does with each tick besides comparing.
pub trait Observer {
    /// Tick `k`: what the replica sent (in its outputs' order), and the tick as recorded.
    fn tick(&mut self, k: u64, outputs: &[Topic], sent: &[Sent], recorded: &TickMessages);
}

impl Observer for () {
    fn tick(&mut self, _: u64, _: &[Topic], _: &[Sent], _: &TickMessages) {}
}

/// Replays role `id` of `recording` with `scenario` (the recorded one, or a what-if), from
/// the keyframe at or before `from` (tick 0 from the start) up to `to`. With `compare` it stops
/// at the first difference; without (a what-if) it runs to the end.
pub fn replay_role(
    recording: &Recording,
    scenario: &Scenario,
    id: ProcessId,
    from: u64,
    to: Option<u64>,
    compare: bool,
    observer: &mut dyn Observer,
) -> Result<Outcome> {
    let started = Instant::now();
    if !id.exists_in(scenario.uavs()) {
        bail!("{id}: the recorded swarm has UAVs 1..={}", scenario.uavs());
    }
    let replica = Replica::new(scenario, id, &recording.faults);
    let start = from / recording.interval * recording.interval;
    let (inputs, outputs) = (replica.inputs(), replica.outputs());
    let mut channels: Vec<String> = channels_of(&inputs, &outputs);
    if start > 0 {
        channels.push(format::keyframe_topic(id));
    }
    let mut run = Stepper {
        recording,
        replica,
        restored: start == 0,
        start,
        to,
        compare,
        inputs,
        outputs,
        sent: Vec::new(),
        started,
        outcome: Outcome {
            role: id,
            first: start,
            last: None,
            difference: None,
            non_finite: None,
            cut_inside: None,
            startup: Duration::ZERO,
            total: Duration::ZERO,
        },
    };
    let mut messages = TickMessages::new(scenario.uavs());
    let mut current: Option<u64> = None;
    let mut go_on = true;
    let read_from = if start > 0 && run.replica.needs_tick_before() {
        start - 1
    } else {
        start
    };
    recording.read::<anyhow::Error>(&channels, read_from, |item| {
        match item {
            Item::Keyframe(_, k, bytes) => {
                if k == run.start && !run.restored {
                    run.replica.restore(bytes)?;
                    run.restored = true;
                }
            }
            Item::Message(m) => {
                let k = m.tick();
                if current != Some(k) {
                    if let Some(c) = current {
                        go_on = run.step(c, &messages, observer)?;
                        if !go_on {
                            return Ok(false);
                        }
                    }
                    messages.reset(k);
                    current = Some(k);
                }
                if !messages.insert(m) {
                    bail!(
                        "{}: tick {k} has a second message on one of {:?}",
                        recording.path.display(),
                        channels_of(&run.inputs, &run.outputs)
                    );
                }
            }
        }
        Ok(true)
    })?;
    if go_on && let Some(c) = current {
        // A file cut short (a full disk) may end inside its last tick: that tick is not
        // replayed, and the outcome says so.
        if recording.end.is_none() && !run.complete(&messages) {
            run.outcome.cut_inside = Some(c);
        } else {
            run.step(c, &messages, observer)?;
        }
    }
    run.outcome.total = started.elapsed();
    Ok(run.outcome)
}

/// A replay under way.
struct Stepper<'r> {
    recording: &'r Recording,
    replica: Replica,
    /// The replica holds the state it should start from (its keyframe's, or tick 0's).
    restored: bool,
    start: u64,
    to: Option<u64>,
    compare: bool,
    inputs: Vec<Topic>,
    outputs: Vec<Topic>,
    sent: Vec<Sent>,
    started: Instant,
    outcome: Outcome,
}

impl Stepper<'_> {
    /// Whether `messages` hold every input and output of the role's tick.
    fn complete(&self, messages: &TickMessages) -> bool {
        self.inputs
            .iter()
            .chain(&self.outputs)
            .all(|&t| messages.get(t).is_some())
    }

    /// Replays tick `k` from its recorded `messages`; false once the replay should stop.
    fn step(
        &mut self,
        k: u64,
        messages: &TickMessages,
        observer: &mut dyn Observer,
    ) -> Result<bool> {
        let (path, id) = (self.recording.path.display(), self.replica.id());
        if k < self.start {
            self.replica.prime(k, messages)?;
            return Ok(true);
        }
        if !self.restored {
            let why = self.recording.end.as_ref().map_or(String::new(), |e| {
                format!(" (the recorder's replay: {})", e.replayed)
            });
            bail!(
                "{path}: no keyframe of {id} at tick {}{why}: replay it from an earlier tick",
                self.start
            );
        }
        let expected = self.outcome.last.map_or(self.start, |l| l + 1);
        if k != expected {
            bail!(
                "{path}: no message of tick {expected} on {:?} (the next is of tick {k})",
                channels_of(&self.inputs, &self.outputs)
            );
        }
        if self.outcome.last.is_none() {
            self.outcome.startup = self.started.elapsed();
        }
        for &t in &self.inputs {
            // A plant's command is read after it reports: its last tick may lack it.
            if messages.get(t).is_none() && !matches!(t, Topic::Command(_)) {
                bail!("{path}: channel `{t}` has no message at tick {k}");
            }
        }
        self.replica.tick(k, messages, &mut self.sent)?;
        self.outcome.last = Some(k);
        observer.tick(k, &self.outputs, &self.sent, messages);
        if self.outcome.non_finite.is_none() {
            self.outcome.non_finite = first_non_finite(k, &self.outputs, &self.sent);
        }
        for (&topic, s) in self.outputs.iter().zip(&self.sent) {
            if !self.compare {
                continue;
            }
            let Some(recorded) = messages.get(topic) else {
                bail!("{path}: channel `{topic}` has no message at tick {k}");
            };
            if !recorded.same_bits(s) {
                self.outcome.difference = Some(Difference::between(k, topic, s, &recorded));
                return Ok(false);
            }
        }
        Ok(self.to.is_none_or(|to| k < to))
    }
}

/// The first value sent in tick `k` that is not finite, as `topic.field`, looking in the
/// order the run's monitor does (states, then the controller's telemetry, then commands), so
/// that it names what stopped the run.
fn first_non_finite(k: u64, outputs: &[Topic], sent: &[Sent]) -> Option<(u64, String)> {
    let rank = |t: &Topic| match t {
        Topic::State(_) => 0,
        Topic::Reference => 1,
        Topic::Telemetry(_) => 2,
        Topic::Command(_) => 3,
        _ => 4,
    };
    let mut order: Vec<(&Topic, &Sent)> = outputs.iter().zip(sent).collect();
    order.sort_by_key(|(t, _)| rank(t));
    order
        .into_iter()
        .find_map(|(t, s)| Some((k, format!("{t}.{}", compare::first_non_finite(s)?))))
}

fn channels_of(inputs: &[Topic], outputs: &[Topic]) -> Vec<String> {
    inputs.iter().chain(outputs).map(Topic::to_string).collect()
}

/// The roles named on the command line (`all`: every role, in spawn order).
fn roles(specs: &[String], uavs: usize) -> Result<Vec<ProcessId>> {
    let mut out = Vec::new();
    for s in specs {
        if s == "all" {
            out.extend(ProcessId::all(uavs));
            continue;
        }
        let id: ProcessId = s.parse().map_err(|e: String| anyhow::anyhow!(e))?;
        if !id.exists_in(uavs) {
            bail!("{s}: the recorded swarm has UAVs 1..={uavs}");
        }
        out.push(id);
    }
    Ok(out)
}

/// `quadswarm replay`.
pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    if let Some(prefix) = &args.wrap {
        return run_wrapped(args, prefix);
    }
    let recording = Recording::open(&args.run)?;
    if let Some(to) = args.to_tick
        && to < args.from_tick
    {
        bail!("--to-tick {to} is before --from-tick {}", args.from_tick);
    }
    let ids = roles(&args.roles, recording.scenario.uavs())?;
    if !args.set.is_empty() {
        return whatif::run(&recording, &ids, args);
    }
    if args.from_tick > 0 && !recording.indexed() {
        eprintln!(
            "{} has no index (it was cut short): reading it from the start",
            recording.path.display()
        );
    }
    let mut all_identical = true;
    for id in ids {
        let o = replay_role(
            &recording,
            &recording.scenario,
            id,
            args.from_tick,
            args.to_tick,
            true,
            &mut (),
        )?;
        all_identical &= o.difference.is_none();
        println!("{}", describe(&o, &recording));
    }
    Ok(crate::exit::code(if all_identical {
        crate::exit::OK
    } else {
        crate::exit::REPLAY_DIFFERS
    }))
}

/// One line (or two) on how a replay went.
pub fn describe(o: &Outcome, recording: &Recording) -> String {
    let from = if o.first == 0 {
        "from tick 0".to_string()
    } else {
        format!("from its keyframe at tick {}", o.first)
    };
    let timing = format!(
        "{:.2} s, the first tick after {:.3} s",
        o.total.as_secs_f64(),
        o.startup.as_secs_f64()
    );
    let mut s = match (&o.difference, o.last) {
        (Some(d), _) => format!("{}: DIFFERS {from}: {d} ({timing})", o.role),
        (None, Some(last)) => format!(
            "{}: identical {from} to tick {last}: {} ticks, everything it sent bit for bit \
             ({timing})",
            o.role,
            last + 1 - o.first
        ),
        (None, None) => format!("{}: nothing recorded {from}", o.role),
    };
    if let Some((k, field)) = &o.non_finite {
        s.push_str(&format!("\n  first value not finite: {field} at tick {k}"));
    }
    if let Some(k) = o.cut_inside {
        s.push_str(&format!(
            "\n  the recording is cut short inside tick {k} (it has no closing record): replayed \
             up to the tick before"
        ));
    }
    if let Some(end) = &recording.end
        && let Some(last) = end.last_tick
        && o.last == Some(last)
        && last + 1 < recording.scenario.ticks
    {
        let why = if end.stopped.is_empty() {
            String::new()
        } else {
            format!(": {}", end.stopped)
        };
        s.push_str(&format!(
            "\n  the recording ends at tick {last} of {}, where the run stopped{why}",
            recording.scenario.ticks
        ));
    }
    s
}

/// `replay --wrap PREFIX`: this command again, for one role, under the tool.
fn run_wrapped(args: &ReplayArgs, prefix: &str) -> Result<ExitCode> {
    let words =
        shlex::split(prefix).with_context(|| format!("--wrap `{prefix}`: unbalanced quotes"))?;
    let Some((tool, tool_args)) = words.split_first() else {
        bail!("--wrap: the prefix is empty");
    };
    if args.roles.len() != 1 || args.roles[0] == "all" {
        bail!("--wrap runs one role under the tool: name one (e.g. agent:3)");
    }
    let exe = std::env::current_exe().context("cannot find this executable")?;
    let mut cmd = std::process::Command::new(tool);
    cmd.args(tool_args).arg(exe).arg("replay").arg(&args.run);
    cmd.args(&args.roles);
    cmd.arg("--from-tick").arg(args.from_tick.to_string());
    if let Some(to) = args.to_tick {
        cmd.arg("--to-tick").arg(to.to_string());
    }
    for s in &args.set {
        cmd.arg("--set").arg(s);
    }
    if let Some(out) = &args.out {
        cmd.arg("--out").arg(out);
    }
    let status = cmd
        .status()
        .with_context(|| format!("--wrap: cannot start `{tool}`"))?;
    Ok(crate::exit::code(
        status.code().map_or(crate::exit::ERROR, |c| {
            u8::try_from(c).unwrap_or(crate::exit::ERROR)
        }),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inproc::InProcessSwarm;
    use crate::runtime::{FrameBuffers, SwarmRuntime};

    fn scenario(sets: &[&str]) -> (Scenario, String) {
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5.toml");
        let text = std::fs::read_to_string(&file).expect("paper5");
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let text = quadswarm::config::overrides::apply(&text, &file, &sets).expect("--set");
        (Scenario::from_toml(&text, &file).expect("a scenario"), text)
    }

    /// A role fed the recorded inputs but with other settings sends something else: the
    /// replay names the first tick, topic and field, with both values.
    #[test]
    fn a_role_that_sends_something_else_is_caught_at_its_first_difference() {
        let (s, text) = scenario(&["duration=1.5", "check.settle_time=1"]);
        let dir = std::env::temp_dir().join(format!("qs-replay-diff-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("mkdir");
        let source = ReplaySource {
            scenario_text: text,
            faults: Vec::new(),
        };
        let mut recorder = ReplayRecorder::create(&dir, &s, &source).expect("replay.mcap");
        let mut swarm = InProcessSwarm::new(&s);
        let mut buf = FrameBuffers::default();
        for tick in 0..s.ticks {
            swarm.tick(tick, &mut buf).expect("a tick");
            recorder
                .record(&buf.frame(tick, s.time(tick)))
                .expect("recorded");
        }
        let (kept, failed) = recorder.close(Some(s.ticks - 1), None);
        assert!(failed.is_none(), "{kept}");
        let recording = Recording::open(&dir).expect("opened");
        let end = recording.end.clone().expect("the closing metadata");
        assert_eq!(
            (end.last_tick, end.replayed.as_str()),
            (Some(1499), "identical")
        );
        let agent = ProcessId::Agent(3);
        let same = replay_role(
            &recording,
            &recording.scenario,
            agent,
            0,
            None,
            true,
            &mut (),
        )
        .expect("replayed");
        assert_eq!((same.difference, same.last), (None, Some(1499)));
        // From the keyframe of tick 1000, the same.
        let late = replay_role(
            &recording,
            &recording.scenario,
            agent,
            1200,
            None,
            true,
            &mut (),
        )
        .expect("replayed");
        assert_eq!(
            (late.first, late.difference, late.last),
            (1000, None, Some(1499))
        );
        let (other, _) = scenario(&["duration=1.5", "check.settle_time=1", "gains.k_h=2"]);
        let changed =
            replay_role(&recording, &other, agent, 0, None, true, &mut ()).expect("replayed");
        let d = changed.difference.expect("a difference");
        // Its shared data does not depend on k_h; what the step computes does, from tick 0.
        assert_eq!(d.tick, 0, "{d}");
        assert!(
            matches!(d.topic, Topic::Command(3) | Topic::Telemetry(3)),
            "{d}"
        );
        assert!(!d.field.is_empty() && d.replayed != d.recorded, "{d}");
        assert_eq!(changed.last, Some(0), "the replay stops at the difference");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
