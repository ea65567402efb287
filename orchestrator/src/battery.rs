//! `quadswarm battery`: many seeded, generated scenarios run in process, and a table of how
//! they end: the battery, whose targets say whether the controller holds beyond paper5.
//!
//! A controller remedy tuned on paper5 may only fit paper5. The battery judges one on swarms
//! nobody tuned for: [`scenarios`] draws every case's swarm from one seed (graph, size, leader
//! links, initial offset, masses, yaw rate, path, disturbance), each is written by
//! [`quadswarm::generate::generate`] exactly as `quadswarm new` would and run in process with
//! the verdict of `quadswarm run --inproc` ([`run_ticks`], nothing recorded: 200 runs of
//! timeseries and MCAP would be gigabytes). [`markdown`] and [`csv`] turn the results into the
//! tables; both depend only on the spec's count, seed, duration and controller, never on the
//! number of threads or their timing.
//!
//! Graph, disturbance and path are not drawn but cycled (see [`BatteryCase`]), so every class
//! has the same number of cases, and the first 20 cases (a CI sample) hold every graph with
//! both disturbances and every path.

use std::error::Error as StdError;
use std::fmt::Write as _;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use quadswarm::Scenario;
use quadswarm::config::{ConfigError, DeltaSection, DisturbanceKind, Gains, Remedies};
use quadswarm::generate::{
    GenerateError, GenerateSpec, GraphKind, LeaderLinks, TrajectoryKind, generate,
    peak_acceleration,
};
use quadswarm_output::rejoin::RejoinRecord;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub mod links;
pub mod safety;

use crate::inproc::InProcessSwarm;
use crate::monitor::{Outcome, Summary, SwarmMonitor};
use crate::runtime::{Interrupted, run_ticks};

/// UAVs per case.
pub const UAVS: RangeInclusive<usize> = 3..=16;
/// UAVs that see the leader, per case (never more than the swarm has).
pub const LEADER_LINKS: RangeInclusive<usize> = 1..=3;
/// Distance (m) of each start from its formation position: `0..=OFFSET_MAX`.
pub const OFFSET_MAX: f64 = 15.0;
/// Every case's mass range (kg) lies inside this one.
pub const MASS: [f64; 2] = [1.5, 3.5];
/// Yaw rate (rad/s) of the desired heading: `0..=YAW_RATE_MAX`.
pub const YAW_RATE_MAX: f64 = 1.0;
/// The leader's speed (m/s) on a moving path (circle, helix, lemniscate).
pub const SPEED: [f64; 2] = [0.1, 3.0];
/// The largest leader acceleration `|n''|` (m/s^2) a moving path is drawn with.
pub const ACCELERATION_MAX: f64 = 2.0;
/// The moving path's radius (m) is drawn from `[max(RADIUS[0], what ACCELERATION_MAX
/// allows at the drawn speed), RADIUS[1]]`.
pub const RADIUS: [f64; 2] = [1.0, 10.0];
/// The leader-speed bands of the tables (m/s, `[low, high)`; the last includes its top).
pub const SPEED_BUCKETS: [[f64; 2]; 4] = [[0.1, 0.5], [0.5, 1.0], [1.0, 2.0], [2.0, 3.0]];
/// The leader-acceleration bands of the tables (m/s^2, as [`SPEED_BUCKETS`]).
pub const ACCELERATION_BUCKETS: [[f64; 2]; 4] =
    [[0.0, 0.1], [0.1, 0.5], [0.5, 1.0], [1.0, ACCELERATION_MAX]];
/// The battery's target for the window max of a calm case (m).
pub const CALM_TARGET: f64 = 0.05;
/// The battery's target for the window max of a case with the paper's disturbances (m).
pub const DISTURBED_TARGET: f64 = 0.2;
/// The swarm-size buckets of the tables (UAVs, inclusive).
pub const SIZE_BUCKETS: [RangeInclusive<usize>; 3] = [3..=5, 6..=10, 11..=16];
/// The initial-offset buckets of the tables (m, `[low, high)`; the last includes its top).
pub const OFFSET_BUCKETS: [[f64; 2]; 3] = [[0.0, 5.0], [5.0, 10.0], [10.0, OFFSET_MAX]];
/// The disturbances of the battery, in table order.
pub const DISTURBANCES: [DisturbanceKind; 2] = [DisturbanceKind::None, DisturbanceKind::Paper];

/// Drawn values are whole hundredths (cm, 10 g, 0.01 rad/s): short in the CSV and in the
/// `quadswarm new` line that rebuilds a case, and exact whatever the platform.
const STEPS: u32 = 100;

/// How big a battery, from which seed, how long each case, on how many threads.
#[derive(Debug, Clone)]
pub struct BatterySpec {
    pub count: usize,
    pub seed: u64,
    /// Simulated time of each case (s).
    pub duration: f64,
    /// Worker threads; only the wall time depends on it.
    pub jobs: usize,
    /// The controller flown on every case instead of the generator's (`--controller`).
    pub controller: Option<Controller>,
    /// Every case also flies link models ([`links`], `--links`).
    pub links: bool,
    /// Every case starts far off and flies without and with the safety layer ([`safety`],
    /// `--safety`).
    pub safety: bool,
}

/// A controller to fly on every case: the `[gains]`, `[delta]` and `[remedies]` of a scenario
/// file, so that a tuning can be tried on the whole battery without editing the generator.
#[derive(Debug, Clone)]
pub struct Controller {
    /// The file the settings come from (for the table's header).
    pub file: PathBuf,
    pub gains: Gains,
    pub delta: DeltaSection,
    pub remedies: Remedies,
}

impl Controller {
    /// The controller sections of the scenario file at `path` (the file is validated whole).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let s = Scenario::load(path)?;
        Ok(Self {
            file: path.to_path_buf(),
            gains: s.spec.gains,
            delta: s.spec.delta,
            remedies: s.spec.remedies,
        })
    }

    fn fly_on(&self, scenario: Scenario, label: &Path) -> Result<Scenario, ConfigError> {
        let mut spec = scenario.spec;
        spec.gains = self.gains.clone();
        spec.delta = self.delta.clone();
        spec.remedies = self.remedies.clone();
        Scenario::from_spec(spec, label)
    }
}

impl Default for BatterySpec {
    fn default() -> Self {
        Self {
            count: 200,
            seed: 0,
            duration: 120.0,
            jobs: default_jobs(),
            controller: None,
            links: false,
            safety: false,
        }
    }
}

impl BatterySpec {
    /// What the generator would refuse for every case, said once, before anything runs.
    pub fn validate(&self) -> Result<(), BatteryError> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(BatteryError::Duration {
                duration: self.duration,
            });
        }
        if self.jobs == 0 {
            return Err(BatteryError::NoJobs);
        }
        Ok(())
    }
}

/// One thread per core the process may use (1 if that is unknown).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

/// What stops a battery.
#[derive(Debug, thiserror::Error)]
pub enum BatteryError {
    #[error("duration {duration} s: must be finite and > 0")]
    Duration { duration: f64 },
    #[error("jobs: at least 1 thread is needed")]
    NoJobs,
    /// A bug: the drawn parameters are outside what the generator accepts.
    #[error("case {case}: cannot generate its scenario")]
    Generate {
        case: String,
        #[source]
        source: GenerateError,
    },
    /// A bug: the generator wrote a scenario that does not load.
    #[error("case {case}: its generated scenario does not load")]
    Load {
        case: String,
        #[source]
        source: ConfigError,
    },
    /// A bug: the runtime refused a tick (an agent's inputs were inconsistent).
    #[error("case {case}: the run failed")]
    Run {
        case: String,
        #[source]
        source: Box<dyn StdError + Send + Sync>,
    },
    #[error("interrupted (Ctrl-C)")]
    Interrupted,
}

/// One generated scenario of the battery.
///
/// Case `i` has graph `i mod 5`, path `(i + i div 5) mod 5` and disturbance `(i div 5) mod 2`
/// (calm first): any 50 consecutive cases hold each of the 50 combinations once, cases
/// `10 k .. 10 k + 9` every graph with each disturbance and every path twice. The rest is
/// drawn from ChaCha8 keyed by the battery's seed, stream `i`, so a case does not change when
/// the battery grows: on a moving path (circle, helix, lemniscate) the leader's speed and the
/// path's radius too, so that its acceleration stays within [`ACCELERATION_MAX`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatteryCase {
    pub index: usize,
    pub graph: GraphKind,
    pub trajectory: TrajectoryKind,
    pub disturbance: DisturbanceKind,
    pub uavs: usize,
    pub leader_links: usize,
    /// Initial distance (m) of every UAV from its formation position.
    pub offset: f64,
    /// The range (kg) each UAV's mass is drawn from.
    pub mass: [f64; 2],
    /// Rate (rad/s) of the desired heading `psi_0`.
    pub yaw_rate: f64,
    /// The leader's speed (m/s) and the path's radius (m) on a moving path (`new --speed
    /// --radius`); `None` on hover and the paper's polynomial.
    pub speed: Option<f64>,
    pub radius: Option<f64>,
    /// The case's own seed: its random graph, masses and offset directions, and its links'
    /// draws (`new --seed`).
    pub seed: u64,
    /// With `battery --links`: what its links do (`new --delay --drop --switching`).
    pub links: Option<links::CaseLinks>,
    /// With `battery --safety`: whether it starts across the formation, and flies the layer.
    pub safety: Option<safety::CaseSafety>,
}

impl BatteryCase {
    /// Case `index` of the battery of `seed`.
    pub fn draw(seed: u64, index: usize) -> Self {
        let mut rng = case_rng(seed, index);
        let uavs = draw_in(&mut rng, &UAVS);
        let leader_links = draw_in(&mut rng, &LEADER_LINKS).min(uavs);
        let offset = draw_hundredths(&mut rng, 0.0, OFFSET_MAX);
        let a = draw_hundredths(&mut rng, MASS[0], MASS[1]);
        let b = draw_hundredths(&mut rng, MASS[0], MASS[1]);
        let mass = [a.min(b), a.max(b)];
        let yaw_rate = draw_hundredths(&mut rng, 0.0, YAW_RATE_MAX);
        let seed = u64::from(rng.next_u32());
        let paths = TrajectoryKind::ALL.len();
        let trajectory = TrajectoryKind::ALL[(index + index / GraphKind::ALL.len()) % paths];
        let (speed, radius) = if trajectory.has_speed() {
            let speed = draw_hundredths(&mut rng, SPEED[0], SPEED[1]);
            let (speed, radius) = (Some(speed), Some(draw_radius(&mut rng, trajectory, speed)));
            (speed, radius)
        } else {
            (None, None)
        };
        Self {
            index,
            graph: GraphKind::ALL[index % GraphKind::ALL.len()],
            trajectory,
            disturbance: DISTURBANCES[(index / GraphKind::ALL.len()) % 2],
            uavs,
            leader_links,
            offset,
            mass,
            yaw_rate,
            speed,
            radius,
            seed,
            links: None,
            safety: None,
        }
    }

    /// Case `index` of the battery of `seed` with the link axis: the same case, and its links.
    pub fn draw_with_links(seed: u64, index: usize) -> Self {
        Self {
            links: Some(links::CaseLinks::draw(seed, index)),
            ..Self::draw(seed, index)
        }
    }

    /// The leader's peak acceleration `|n''|` (m/s^2) on a moving path, else `None`.
    pub fn acceleration(&self) -> Option<f64> {
        Some(peak_acceleration(
            self.trajectory,
            self.speed?,
            self.radius?,
        ))
    }

    /// `case017-ring5-helix-calm` (`...-calm-delay` with links): the scenario's name and how
    /// the errors name the case.
    pub fn name(&self) -> String {
        let links = self
            .links
            .map_or_else(String::new, |l| format!("-{}", l.class.name()));
        let safety = self.safety.map_or_else(String::new, |s| s.suffix());
        format!(
            "case{:03}-{}{}-{}-{}{links}{safety}",
            self.index,
            self.graph,
            self.uavs,
            self.trajectory,
            disturbance_label(self.disturbance)
        )
    }

    /// What `quadswarm new` is asked for this case.
    pub fn generate_spec(&self, duration: f64) -> GenerateSpec {
        let mut spec = GenerateSpec {
            name: Some(self.name()),
            uavs: self.uavs,
            graph: self.graph,
            seed: self.seed,
            leaders: LeaderLinks::Count(self.leader_links),
            trajectory: self.trajectory,
            disturbance: self.disturbance,
            yaw_rate: Some(self.yaw_rate),
            speed: self.speed,
            radius: self.radius,
            mass: Some(self.mass),
            offset: self.offset,
            duration,
            ..GenerateSpec::default()
        };
        if let Some(l) = &self.links {
            l.apply(&mut spec);
        }
        spec.crossing = self.safety.is_some_and(|s| s.crossing);
        spec
    }

    /// The case's scenario, generated and loaded in memory (no file), flying `controller`
    /// instead of the generator's if one is given.
    pub fn scenario(
        &self,
        duration: f64,
        controller: Option<&Controller>,
    ) -> Result<Scenario, BatteryError> {
        let text =
            generate(&self.generate_spec(duration)).map_err(|source| BatteryError::Generate {
                case: self.name(),
                source,
            })?;
        let label = format!("<battery {}>", self.name());
        let label = Path::new(&label);
        let load_error = |source| BatteryError::Load {
            case: self.name(),
            source,
        };
        let scenario = Scenario::from_toml(&text, label).map_err(load_error)?;
        let scenario = match controller {
            Some(c) => c.fly_on(scenario, label).map_err(load_error)?,
            None => scenario,
        };
        let Some(safety) = self.safety else {
            return Ok(scenario);
        };
        let mut spec = scenario.spec;
        safety.apply(&mut spec.remedies.safety_filter);
        Scenario::from_spec(spec, label).map_err(load_error)
    }

    /// The window max this case must stay below.
    pub fn target(&self) -> f64 {
        target(self.disturbance)
    }

    /// Which of [`OFFSET_BUCKETS`] the initial offset falls in.
    fn offset_bucket(&self) -> usize {
        bucket(&OFFSET_BUCKETS, self.offset)
    }

    /// Which of [`SPEED_BUCKETS`] the leader's speed falls in (`None`: not a moving path).
    pub(crate) fn speed_bucket(&self) -> Option<usize> {
        self.speed.map(|v| bucket(&SPEED_BUCKETS, v))
    }

    /// Which of [`ACCELERATION_BUCKETS`] the leader's acceleration falls in.
    fn acceleration_bucket(&self) -> Option<usize> {
        self.acceleration()
            .map(|a| bucket(&ACCELERATION_BUCKETS, a))
    }

    /// Which of [`SIZE_BUCKETS`] the swarm falls in.
    fn size_bucket(&self) -> usize {
        SIZE_BUCKETS
            .iter()
            .position(|b| b.contains(&self.uavs))
            .unwrap_or(SIZE_BUCKETS.len() - 1)
    }
}

/// The bucket `[low, high)` holding `x` (the last holds everything above).
fn bucket(buckets: &[[f64; 2]], x: f64) -> usize {
    buckets
        .iter()
        .position(|[_, hi]| x < *hi)
        .unwrap_or(buckets.len() - 1)
}

/// A radius (m, whole centimetres) for `speed` on `trajectory`: the peak acceleration is drawn
/// uniformly (in thousandths) over what [`RADIUS`] allows at that speed, capped at
/// [`ACCELERATION_MAX`], and the radius is the one that gives it, rounded up to the
/// centimetre (so the acceleration flown is at most the one drawn).
fn draw_radius(rng: &mut ChaCha8Rng, trajectory: TrajectoryKind, speed: f64) -> f64 {
    // peak_acceleration is k v^2 / r: at r = 1 it is k v^2.
    let at_unit_radius = peak_acceleration(trajectory, speed, 1.0);
    let (lo, hi) = (
        at_unit_radius / RADIUS[1],
        (at_unit_radius / RADIUS[0]).min(ACCELERATION_MAX),
    );
    let per = 1000.0;
    let (lo, hi) = ((lo * per).ceil() as u64, (hi * per).floor() as u64);
    let accel = (lo + below(rng, hi.saturating_sub(lo) + 1)) as f64 / per;
    let cm = f64::from(STEPS);
    ((at_unit_radius / accel * cm).ceil() / cm).clamp(RADIUS[0], RADIUS[1])
}

/// The battery's bound on the window max (m) of a case with `disturbance`.
pub fn target(disturbance: DisturbanceKind) -> f64 {
    match disturbance {
        DisturbanceKind::None => CALM_TARGET,
        DisturbanceKind::Paper => DISTURBED_TARGET,
    }
}

/// The battery's cases, in order: a pure function of `spec.count`, `spec.seed` and
/// `spec.links`.
pub fn scenarios(spec: &BatterySpec) -> Vec<BatteryCase> {
    if spec.safety {
        return (0..spec.count)
            .flat_map(|i| [false, true].map(|layer| safety::CaseSafety::draw(spec.seed, i, layer)))
            .collect();
    }
    let draw = if spec.links {
        BatteryCase::draw_with_links
    } else {
        BatteryCase::draw
    };
    (0..spec.count).map(|i| draw(spec.seed, i)).collect()
}

/// `calm` or `paper`: the battery's words for the two disturbances.
pub fn disturbance_label(kind: DisturbanceKind) -> &'static str {
    match kind {
        DisturbanceKind::None => "calm",
        DisturbanceKind::Paper => "paper",
    }
}

fn case_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(index as u64);
    rng
}

/// Uniform in `0..n` (`n >= 1`), unbiased: draws below the largest multiple of `n` in 2^64.
fn below(rng: &mut ChaCha8Rng, n: u64) -> u64 {
    let limit = u64::MAX - u64::MAX % n;
    loop {
        let x = rng.next_u64();
        if x < limit {
            return x % n;
        }
    }
}

fn draw_in(rng: &mut ChaCha8Rng, range: &RangeInclusive<usize>) -> usize {
    let span = (range.end() - range.start() + 1) as u64;
    range.start() + below(rng, span) as usize
}

/// Uniform over the whole hundredths in `[lo, hi]`.
fn draw_hundredths(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let per = f64::from(STEPS);
    let (lo, hi) = ((lo * per).round() as u64, (hi * per).round() as u64);
    (lo + below(rng, hi - lo + 1)) as f64 / per
}

// ---------------------------------------------------------------------------------------------
// Running

/// How one case ended.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseResult {
    pub case: BatteryCase,
    /// The scenario's own `[check]` verdict, as `quadswarm run` gives it.
    pub outcome: Outcome,
    /// The largest formation error of any UAV over the check window (m); `None` when the case
    /// diverged (the run stopped, so the window says nothing).
    pub window_max: Option<f64>,
    /// The same over the ticks at which each UAV was neither cut off by switching nor within
    /// its time of a rejoin (`quadswarm_output::rejoin`): the window max where nothing was.
    pub judged_window_max: Option<f64>,
    /// Every UAV's rejoins added up: how many, met, missed, not judged; and the judged one that
    /// used the most of its time.
    pub rejoins: [u32; 4],
    pub worst_rejoin: Option<RejoinRecord>,
    /// What crossed which bound, when the case diverged.
    pub divergence: Option<String>,
    pub ticks_run: u64,
    /// Smallest eigenvalue of `L + D`: how slowly the graph spreads the leader's information.
    pub lemma1_min_eigenvalue: f64,
    /// What the case's graph and links are, beside how it flew.
    pub graph: GraphFacts,
    /// The least normalised separation of two envelopes (below 1: they collided).
    pub min_separation: f64,
    /// Two envelopes overlapped at some tick (the case then misses its target).
    pub collided: bool,
    /// Some UAV ended held short of its slot by another (the safety layer's deadlock).
    pub deadlocked: bool,
}

/// What explains a case's flight with links: how far its graph spreads the leader's motion,
/// how fast a uniform delay may be, how long switching cuts a UAV off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphFacts {
    /// The consensus delay bound of the graph, `pi / (2 lambda_max(L))` (s).
    pub consensus_delay_bound: f64,
    /// The most edges between a UAV and one that sees the leader.
    pub max_hops: usize,
    /// The longest time (s) any UAV has no path of up edges to the leader (switching only).
    pub longest_cut_off: Option<f64>,
}

impl GraphFacts {
    pub fn of(scenario: &Scenario) -> Self {
        let graph = &scenario.graph;
        Self {
            consensus_delay_bound: graph.consensus_delay_bound(),
            max_hops: graph.hops_from_leader().into_iter().max().unwrap_or(0),
            longest_cut_off: scenario
                .link_models()
                .and_then(|m| m.longest_cut_off(graph, scenario.ticks))
                .map(|c| scenario.time(c.ticks)),
        }
    }
}

impl CaseResult {
    fn new(case: BatteryCase, summary: &Summary, graph: GraphFacts) -> Self {
        let diverged = summary.outcome == Outcome::Diverged;
        Self {
            case,
            outcome: summary.outcome,
            window_max: (!diverged).then(|| {
                summary
                    .uavs
                    .iter()
                    .map(|u| u.window_max)
                    .fold(0.0, f64::max)
            }),
            judged_window_max: (!diverged).then(|| {
                summary
                    .uavs
                    .iter()
                    .map(|u| u.rejoin.judged_window_max)
                    .fold(0.0, f64::max)
            }),
            rejoins: summary.uavs.iter().fold([0; 4], |acc, u| {
                let r = &u.rejoin;
                [
                    acc[0] + r.rejoins,
                    acc[1] + r.met,
                    acc[2] + r.missed,
                    acc[3] + r.cut_short,
                ]
            }),
            worst_rejoin: summary.uavs.iter().filter_map(|u| u.rejoin.worst).fold(
                None,
                |w: Option<RejoinRecord>, r| {
                    if w.is_none_or(|w| r.share_of_bound() > w.share_of_bound()) {
                        Some(r)
                    } else {
                        w
                    }
                },
            ),
            divergence: summary.divergence.as_ref().map(ToString::to_string),
            ticks_run: summary.ticks_run,
            lemma1_min_eigenvalue: summary.lemma1_min_eigenvalue,
            graph,
            min_separation: summary.safety.min_separation,
            collided: summary.safety.first_collision.is_some(),
            deadlocked: !summary.safety.deadlocks.is_empty(),
        }
    }

    /// The battery's target: no divergence, no collision, the window max below the class's
    /// bound at every tick a UAV had a path to the leader and its time to recover after the
    /// last rejoin, and every judged rejoin back within it. Without switching that is the
    /// window max itself.
    pub fn meets_target(&self) -> bool {
        !self.collided
            && self.rejoins[2] == 0
            && self
                .judged_window_max
                .is_some_and(|w| w < self.case.target())
    }
}

/// Runs every case of `spec` on `spec.jobs` threads and returns the results in case order.
/// `on_case` is called (from the worker threads) as each case ends, for progress.
///
/// Every scenario is generated before the first run, so a bad spec fails at once. After a
/// failure or `interrupted`, no new case starts.
pub fn run_battery(
    spec: &BatterySpec,
    interrupted: &AtomicBool,
    on_case: &(dyn Fn(&CaseResult) + Sync),
) -> Result<Vec<CaseResult>, BatteryError> {
    spec.validate()?;
    let cases = scenarios(spec)
        .into_iter()
        .map(|c| {
            c.scenario(spec.duration, spec.controller.as_ref())
                .map(|s| (c, s))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let done = Mutex::new(Vec::with_capacity(cases.len()));
    let worker = || {
        while !failed.load(Ordering::Relaxed) {
            let at = next.fetch_add(1, Ordering::Relaxed);
            let Some((case, scenario)) = cases.get(at) else {
                break;
            };
            let result = run_case(case, scenario, interrupted);
            match &result {
                Ok(r) => on_case(r),
                Err(_) => failed.store(true, Ordering::Relaxed),
            }
            done.lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push((at, result));
        }
    };
    std::thread::scope(|s| {
        for _ in 0..spec.jobs.min(cases.len()) {
            s.spawn(worker);
        }
    });
    let mut done = done
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    done.sort_by_key(|(index, _)| *index);
    collect(done)
}

/// The results in order, or the first real error (before an interruption it caused nothing).
fn collect(
    done: Vec<(usize, Result<CaseResult, BatteryError>)>,
) -> Result<Vec<CaseResult>, BatteryError> {
    let mut results = Vec::with_capacity(done.len());
    let mut interrupted = false;
    for (_, r) in done {
        match r {
            Ok(r) => results.push(r),
            Err(BatteryError::Interrupted) => interrupted = true,
            Err(e) => return Err(e),
        }
    }
    if interrupted {
        return Err(BatteryError::Interrupted);
    }
    Ok(results)
}

/// One case in process: `quadswarm run --inproc`'s loop and verdict, nothing recorded.
fn run_case(
    case: &BatteryCase,
    scenario: &Scenario,
    interrupted: &AtomicBool,
) -> Result<CaseResult, BatteryError> {
    let mut swarm = InProcessSwarm::new(scenario);
    let mut monitor = SwarmMonitor::new(scenario);
    let ended = run_ticks(
        scenario,
        &mut swarm,
        &mut monitor,
        false,
        interrupted,
        |_, _| Ok(()),
    )
    .and_then(|ended| ended);
    if let Err(e) = ended {
        return Err(if e.downcast_ref::<Interrupted>().is_some() {
            BatteryError::Interrupted
        } else {
            BatteryError::Run {
                case: case.name(),
                source: e.into(),
            }
        });
    }
    Ok(CaseResult::new(
        case.clone(),
        &monitor.finish(true),
        GraphFacts::of(scenario),
    ))
}

// ---------------------------------------------------------------------------------------------
// Tables

/// The counts and the window-max spread of one row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ClassStats {
    pub cases: usize,
    pub converged: usize,
    pub not_converged: usize,
    pub diverged: usize,
    /// Cases in which two envelopes overlapped (whatever their verdict), and cases that
    /// ended in a deadlock of the safety layer.
    pub collided: usize,
    pub deadlocked: usize,
    pub within_target: usize,
    /// `[min, median, max]` of the window max over the cases that did not diverge.
    pub window_max: Option<[f64; 3]>,
}

impl ClassStats {
    pub fn of<'a>(results: impl IntoIterator<Item = &'a CaseResult>) -> Self {
        let mut s = Self::default();
        let mut maxima = Vec::new();
        for r in results {
            s.cases += 1;
            match r.outcome {
                Outcome::Converged => s.converged += 1,
                Outcome::Diverged => s.diverged += 1,
                // An in-process case only ends early by divergence or an error. A collision
                // counts in its own column, whatever the error did.
                Outcome::NotConverged | Outcome::Incomplete | Outcome::Collision => {
                    s.not_converged += 1
                }
            }
            s.collided += usize::from(r.collided);
            s.deadlocked += usize::from(r.deadlocked);
            s.within_target += usize::from(r.meets_target());
            maxima.extend(r.judged_window_max);
        }
        s.window_max = spread(&mut maxima);
        s
    }
}

/// `[min, median, max]`, the median of an even count the mean of the middle two.
fn spread(xs: &mut [f64]) -> Option<[f64; 3]> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    let median = if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    };
    Some([xs[0], median, xs[n - 1]])
}

/// Whether every case met the battery's targets.
pub fn targets_met(results: &[CaseResult]) -> bool {
    results.iter().all(CaseResult::meets_target)
}

/// The battery's report: what was run, the targets, and the tables by class, disturbance,
/// path, swarm size and initial offset (the last because the offset decides most of what
/// diverges).
pub fn markdown(spec: &BatterySpec, results: &[CaseResult]) -> String {
    let mut md = header(spec, results.len());
    md.push_str(&targets(results));
    if spec.safety {
        md.push_str(&safety::targets(results));
    }
    let mut by_class = by_graph(results, |_| true);
    by_class.push(("all".to_string(), results.iter().collect()));
    md.push_str(&table("By graph and disturbance", "class", &by_class));
    let by_disturbance: Vec<_> = DISTURBANCES
        .iter()
        .map(|&d| {
            let label = disturbance_label(d).to_string();
            (label, pick(results, |c| c.disturbance == d))
        })
        .collect();
    md.push_str(&table("By disturbance", "disturbance", &by_disturbance));
    let by_path: Vec<_> = TrajectoryKind::ALL
        .iter()
        .map(|&t| (t.to_string(), pick(results, |c| c.trajectory == t)))
        .collect();
    md.push_str(&table("By trajectory", "trajectory", &by_path));
    let by_size: Vec<_> = SIZE_BUCKETS
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let label = format!("{}-{}", b.start(), b.end());
            (label, pick(results, |c| c.size_bucket() == k))
        })
        .collect();
    md.push_str(&table("By swarm size", "UAVs", &by_size));
    let by_offset: Vec<_> = OFFSET_BUCKETS
        .iter()
        .enumerate()
        .map(|(k, [lo, hi])| {
            let label = format!("{lo}-{hi} m");
            (label, pick(results, |c| c.offset_bucket() == k))
        })
        .collect();
    md.push_str(&table("By initial offset", "offset", &by_offset));
    md.push_str(&speed_tables(results));
    if spec.links {
        md.push_str(&links::tables(results));
    }
    if spec.safety {
        md.push_str(&safety::tables(results));
    }
    md
}

/// The leader's speed and acceleration: one table of every band with each disturbance, and
/// one table per speed band by graph and disturbance. Hover and the paper's polynomial (0.14
/// m/s) are the "slow paths" row.
fn speed_tables(results: &[CaseResult]) -> String {
    let slow = |c: &BatteryCase| c.speed.is_none();
    let band_label = |[lo, hi]: [f64; 2], unit: &str| format!("{lo}-{hi} {unit}");
    let mut by_speed = Vec::new();
    for d in DISTURBANCES {
        let dl = disturbance_label(d);
        by_speed.push((
            format!("hover, polynomial, {dl}"),
            pick(results, |c| slow(c) && c.disturbance == d),
        ));
        for (k, b) in SPEED_BUCKETS.iter().enumerate() {
            by_speed.push((
                format!("{}, {dl}", band_label(*b, "m/s")),
                pick(results, |c| {
                    c.speed_bucket() == Some(k) && c.disturbance == d
                }),
            ));
        }
    }
    let mut md = table(
        "By leader speed (circle, helix, lemniscate)",
        "speed",
        &by_speed,
    );
    let by_acceleration: Vec<_> = DISTURBANCES
        .iter()
        .flat_map(|&d| {
            ACCELERATION_BUCKETS
                .iter()
                .enumerate()
                .map(move |(k, b)| (k, *b, d))
        })
        .map(|(k, b, d)| {
            (
                format!("{}, {}", band_label(b, "m/s^2"), disturbance_label(d)),
                pick(results, |c| {
                    c.acceleration_bucket() == Some(k) && c.disturbance == d
                }),
            )
        })
        .collect();
    md.push_str(&table(
        "By leader acceleration (circle, helix, lemniscate)",
        "acceleration",
        &by_acceleration,
    ));
    for (k, b) in SPEED_BUCKETS.iter().enumerate() {
        let rows = by_graph(results, |c| c.speed_bucket() == Some(k));
        md.push_str(&table(
            &format!("Leader speed {}", band_label(*b, "m/s")),
            "class",
            &rows,
        ));
    }
    md
}

fn pick(results: &[CaseResult], keep: impl Fn(&BatteryCase) -> bool) -> Vec<&CaseResult> {
    results.iter().filter(|r| keep(&r.case)).collect()
}

/// A table's rows, one per graph and disturbance (`ring, calm`, ...), of the cases `keep`
/// takes.
fn by_graph(
    results: &[CaseResult],
    keep: impl Fn(&BatteryCase) -> bool,
) -> Vec<(String, Vec<&CaseResult>)> {
    GraphKind::ALL
        .iter()
        .flat_map(|&g| DISTURBANCES.iter().map(move |&d| (g, d)))
        .map(|(g, d)| {
            (
                format!("{g}, {}", disturbance_label(d)),
                pick(results, |c| c.graph == g && c.disturbance == d && keep(c)),
            )
        })
        .collect()
}

fn header(spec: &BatterySpec, cases: usize) -> String {
    let (flag, whose) = match &spec.controller {
        Some(c) => (
            format!(" --controller {}", c.file.display()),
            format!("the controller of {}", c.file.display()),
        ),
        None => (
            String::new(),
            "the recommended controller (paper5-calm's, which `quadswarm new` writes), untuned,"
                .to_string(),
        ),
    };
    let links = if spec.links {
        links::header()
    } else {
        String::new()
    };
    let links_flag = match (spec.links, spec.safety) {
        (true, _) => " --links",
        (false, true) => " --safety",
        (false, false) => "",
    };
    let links = if spec.safety {
        links + &safety::header()
    } else {
        links
    };
    format!(
        "# Battery: {cases} generated scenarios, seed {seed}, {duration} s each\n\n\
         `quadswarm battery --count {count} --seed {seed} --duration {duration}{flag}{links_flag}`: {whose} \
         on swarms drawn from the seed: ring, path, star, complete and \
         random graphs; {u0}-{u1} UAVs; {l0}-{l1} leader links; starts 0-{OFFSET_MAX} m off the \
         formation; masses in {m0}-{m1} kg; yaw rates 0-{YAW_RATE_MAX} rad/s; hover, circle, \
         helix, polynomial and lemniscate paths, the moving ones (circle, helix, lemniscate) at \
         leader speeds of {v0}-{v1} m/s on radii of {r0}-{r1} m with accelerations up to \
         {ACCELERATION_MAX} m/s^2; calm and the paper's disturbances. Every case is in \
         battery.csv with the `quadswarm new` command that rebuilds it.\n\n{links}\
         Converged / not converged / diverged: the scenario's own `[check]` verdict, as \
         `quadswarm run` gives it (calm: below 0.05 m and not growing; paper: below 0.2 m). \
         Window max: the largest formation error `|h_i - F_i - n|` of any UAV over the check \
         window, the last 1/12 of the run; its spread is over the cases that did not \
         diverge. Within target: did not diverge and the window max is below {CALM_TARGET} m \
         (calm) or {DISTURBED_TARGET} m (paper).\n\n",
        count = spec.count,
        seed = spec.seed,
        duration = spec.duration,
        u0 = UAVS.start(),
        u1 = UAVS.end(),
        l0 = LEADER_LINKS.start(),
        l1 = LEADER_LINKS.end(),
        m0 = MASS[0],
        m1 = MASS[1],
        v0 = SPEED[0],
        v1 = SPEED[1],
        r0 = RADIUS[0],
        r1 = RADIUS[1],
    )
}

/// The battery's three targets, each met or not, and the verdict.
fn targets(results: &[CaseResult]) -> String {
    let diverged = results
        .iter()
        .filter(|r| r.outcome == Outcome::Diverged)
        .count();
    let mut text = String::from("## Targets\n\n");
    let met = |ok: bool| if ok { "met" } else { "**not met**" };
    let _ = writeln!(
        text,
        "- no case diverges: {} ({diverged} of {} diverged)",
        met(diverged == 0),
        results.len()
    );
    let collided = results.iter().filter(|r| r.collided).count();
    let _ = writeln!(
        text,
        "- no two collision envelopes overlap: {} ({collided} of {} collided)",
        met(collided == 0),
        results.len()
    );
    for d in DISTURBANCES {
        let class = pick(results, |c| c.disturbance == d);
        let within = class.iter().filter(|r| r.meets_target()).count();
        let above = class
            .iter()
            .filter(|r| r.window_max.is_some() && !r.meets_target())
            .count();
        let _ = writeln!(
            text,
            "- {}: every window max < {} m: {} ({within} of {} cases within it, {above} at or \
             above it, {} diverged)",
            disturbance_label(d),
            target(d),
            met(within == class.len()),
            class.len(),
            class.len() - within - above,
        );
    }
    let missed = results.iter().filter(|r| !r.meets_target()).count();
    let _ = writeln!(
        text,
        "\n{}\n",
        if missed == 0 {
            "**Every case meets the targets.**".to_string()
        } else {
            format!(
                "**Targets not met: {missed} of {} cases miss them.**",
                results.len()
            )
        }
    );
    text
}

fn table(title: &str, what: &str, rows: &[(String, Vec<&CaseResult>)]) -> String {
    let mut text = format!(
        "## {title}\n\n\
         | {what} | cases | converged | not converged | diverged | collided | deadlocked | \
         within target | window max min (m) | median (m) | max (m) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for (label, results) in rows {
        let s = ClassStats::of(results.iter().copied());
        let [lo, mid, hi] = s
            .window_max
            .map_or(["-".to_string(), "-".to_string(), "-".to_string()], |w| {
                w.map(metres)
            });
        let _ = writeln!(
            text,
            "| {label} | {} | {} | {} | {} | {} | {} | {} | {lo} | {mid} | {hi} |",
            s.cases,
            s.converged,
            s.not_converged,
            s.diverged,
            s.collided,
            s.deadlocked,
            s.within_target
        );
    }
    text.push('\n');
    text
}

/// Four decimals (0.1 mm) below 10 m, fewer above: enough to judge 0.05 m and 0.2 m targets.
pub(crate) fn metres(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.4}")
    } else {
        format!("{x:.2}")
    }
}

/// The columns of [`csv`].
pub const CSV_HEADER: [&str; 44] = [
    "index",
    "name",
    "graph",
    "uavs",
    "leader_links",
    "trajectory",
    "disturbance",
    "offset_m",
    "mass_min_kg",
    "mass_max_kg",
    "yaw_rate_rad_s",
    "speed_m_s",
    "radius_m",
    "acceleration_m_s2",
    "seed",
    "lemma1_min_eigenvalue",
    "outcome",
    "within_target",
    "window_max_m",
    "ticks_run",
    "divergence",
    "link_class",
    "delay_ms",
    "drop",
    "dwell_min_s",
    "dwell_max_s",
    "burst_good_s",
    "burst_bad_s",
    "path_loss_half_range_m",
    "consensus_delay_bound_ms",
    "max_hops",
    "longest_cut_off_s",
    "judged_window_max_m",
    "rejoins",
    "rejoins_met",
    "rejoins_missed",
    "rejoins_not_judged",
    "worst_rejoin_at_s",
    "worst_rejoin_cut_s",
    "worst_rejoin_given_s",
    "worst_rejoin_back_within_s",
    "min_separation",
    "collided",
    "deadlocked",
];

/// Every case, one row each, in case order, with the `quadswarm new` line that rebuilds it.
pub fn csv(spec: &BatterySpec, results: &[CaseResult]) -> String {
    let mut w = ::csv::Writer::from_writer(Vec::new());
    // Writing into a Vec cannot fail; a record of the wrong length would be a bug here.
    let header = CSV_HEADER.iter().copied().chain(["command"]);
    w.write_record(header).expect("header");
    for r in results {
        w.write_record(csv_row(spec, r)).expect("row");
    }
    let bytes = w.into_inner().expect("an in-memory CSV");
    String::from_utf8(bytes).expect("the CSV is UTF-8")
}

fn csv_row(spec: &BatterySpec, r: &CaseResult) -> Vec<String> {
    let c = &r.case;
    vec![
        c.index.to_string(),
        c.name(),
        c.graph.to_string(),
        c.uavs.to_string(),
        c.leader_links.to_string(),
        c.trajectory.to_string(),
        disturbance_label(c.disturbance).to_string(),
        c.offset.to_string(),
        c.mass[0].to_string(),
        c.mass[1].to_string(),
        c.yaw_rate.to_string(),
        c.speed.map_or_else(String::new, |v| v.to_string()),
        c.radius.map_or_else(String::new, |r| r.to_string()),
        c.acceleration()
            .map_or_else(String::new, |a| format!("{a:.4}")),
        c.seed.to_string(),
        format!("{:.6}", r.lemma1_min_eigenvalue),
        outcome_label(r.outcome).to_string(),
        r.meets_target().to_string(),
        // Every digit: remedies are compared on these numbers.
        r.window_max.map_or_else(String::new, |w| w.to_string()),
        r.ticks_run.to_string(),
        r.divergence.clone().unwrap_or_default(),
    ]
    .into_iter()
    .chain(links::csv_cells(c.links.as_ref()))
    .chain([
        format!("{:.1}", r.graph.consensus_delay_bound * 1e3),
        r.graph.max_hops.to_string(),
        r.graph
            .longest_cut_off
            .map_or_else(String::new, |s| s.to_string()),
        r.judged_window_max
            .map_or_else(String::new, |w| w.to_string()),
    ])
    .chain(r.rejoins.map(|n| n.to_string()))
    .chain({
        let w = r.worst_rejoin;
        let cell = |f: fn(&RejoinRecord) -> Option<f64>| {
            w.as_ref()
                .and_then(f)
                .map_or_else(String::new, |x| format!("{x:.3}"))
        };
        [
            cell(|w| Some(w.at_s)),
            cell(|w| Some(w.cut_s)),
            cell(|w| Some(w.bound_s)),
            cell(|w| w.back_within_s),
        ]
    })
    .chain([
        format!("{:.4}", r.min_separation),
        r.collided.to_string(),
        r.deadlocked.to_string(),
        c.generate_spec(spec.duration).command_line(),
    ])
    .collect()
}

fn outcome_label(o: Outcome) -> &'static str {
    match o {
        Outcome::Converged => "converged",
        Outcome::NotConverged => "not converged",
        Outcome::Diverged => "diverged",
        Outcome::Collision => "collision",
        Outcome::Incomplete => "incomplete",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_min_median_max() {
        assert_eq!(spread(&mut []), None);
        assert_eq!(spread(&mut [3.0]), Some([3.0, 3.0, 3.0]));
        assert_eq!(spread(&mut [4.0, 1.0, 2.0]), Some([1.0, 2.0, 4.0]));
        assert_eq!(spread(&mut [4.0, 1.0, 2.0, 3.0]), Some([1.0, 2.5, 4.0]));
    }

    #[test]
    fn fifty_consecutive_cases_hold_every_combination_once() {
        for start in [0, 50, 13] {
            let mut seen = std::collections::BTreeSet::new();
            for i in start..start + 50 {
                let c = BatteryCase::draw(1, i);
                seen.insert((
                    c.graph as usize,
                    c.trajectory as usize,
                    c.disturbance as usize,
                ));
            }
            assert_eq!(seen.len(), 50, "from case {start}");
        }
    }

    #[test]
    fn ten_consecutive_cases_are_a_fair_sample() {
        let cases: Vec<BatteryCase> = (0..10).map(|i| BatteryCase::draw(0, i)).collect();
        for g in GraphKind::ALL {
            for d in DISTURBANCES {
                let n = cases
                    .iter()
                    .filter(|c| c.graph == g && c.disturbance == d)
                    .count();
                assert_eq!(n, 1, "{g} {d:?}");
            }
        }
        for t in TrajectoryKind::ALL {
            assert_eq!(cases.iter().filter(|c| c.trajectory == t).count(), 2);
        }
    }

    #[test]
    fn moving_paths_are_drawn_within_the_speed_and_acceleration_ranges() {
        let cases: Vec<BatteryCase> = (0..500).map(|i| BatteryCase::draw(3, i)).collect();
        let moving: Vec<&BatteryCase> = cases.iter().filter(|c| c.speed.is_some()).collect();
        assert_eq!(moving.len(), 300);
        let mut peak = [f64::INFINITY, 0.0_f64];
        for c in &moving {
            let (v, r, a) = (
                c.speed.unwrap(),
                c.radius.unwrap(),
                c.acceleration().unwrap(),
            );
            assert!((SPEED[0]..=SPEED[1]).contains(&v), "{c:?}");
            assert!((RADIUS[0]..=RADIUS[1]).contains(&r), "{c:?}");
            assert!(a <= ACCELERATION_MAX + 1e-12, "{c:?}");
            peak = [peak[0].min(a), peak[1].max(a)];
        }
        assert!(peak[0] < 0.01 && peak[1] > 1.8, "accelerations {peak:?}");
        for k in 0..SPEED_BUCKETS.len() {
            assert!(
                moving.iter().any(|c| c.speed_bucket() == Some(k)),
                "band {k}"
            );
        }
        assert!(
            cases
                .iter()
                .filter(|c| c.speed.is_none())
                .all(|c| c.radius.is_none())
        );
    }

    #[test]
    fn a_diverged_case_has_no_window_max_and_misses_the_target() {
        let case = BatteryCase::draw(0, 0);
        let r = CaseResult {
            case,
            outcome: Outcome::Diverged,
            window_max: None,
            judged_window_max: None,
            rejoins: [0; 4],
            worst_rejoin: None,
            divergence: Some("UAV 1 diverged".into()),
            ticks_run: 10,
            lemma1_min_eigenvalue: 0.1,
            graph: GraphFacts {
                consensus_delay_bound: 0.4,
                max_hops: 1,
                longest_cut_off: None,
            },
            min_separation: 2.0,
            collided: false,
            deadlocked: false,
        };
        assert!(!r.meets_target());
        let s = ClassStats::of([&r]);
        assert_eq!((s.cases, s.diverged, s.window_max), (1, 1, None));
        let ok = CaseResult {
            window_max: Some(0.01),
            judged_window_max: Some(0.01),
            outcome: Outcome::Converged,
            ..r.clone()
        };
        assert!(ok.meets_target());
        // Cut off by switching through the window and off by metres, but back within the time
        // given at every judged rejoin: a pass. One rejoin missed: not.
        let rejoined = CaseResult {
            window_max: Some(3.0),
            rejoins: [2, 2, 0, 0],
            ..ok.clone()
        };
        assert!(rejoined.meets_target());
        let missed = CaseResult {
            rejoins: [2, 1, 1, 0],
            ..rejoined.clone()
        };
        assert!(!missed.meets_target());
        // Within its error bound, but two envelopes touched: not a pass.
        let touched = CaseResult {
            min_separation: 0.7,
            collided: true,
            ..ok.clone()
        };
        assert!(!touched.meets_target());
        assert_eq!(ClassStats::of([&touched]).collided, 1);
        let md = markdown(&BatterySpec::default(), &[r, ok]);
        assert!(md.contains("1 of 2 diverged"), "{md}");
    }
}
