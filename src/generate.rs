//! `quadswarm new`: scenario files for any swarm.
//!
//! [`generate`] turns a [`GenerateSpec`] (how many UAVs, which graph, which trajectory, ...) into
//! the commented TOML text of a scenario that [`Scenario::from_toml`] accepts. Every generated
//! choice is explained by a comment next to it. Gains, `delta(t)`, the vehicle and the remedies
//! are copied from `configs/paper5-calm.toml` (the project's shipped settings), so a generated
//! scenario is "paper5-calm's controller on another swarm", untuned.
//!
//! Randomness (the random graph, the masses, the directions of the initial offsets) comes from
//! ChaCha8 seeded with the spec's seed, one stream per use, and is turned into numbers here with
//! integer arithmetic and `sqrt` only, so that a seed gives the same file on every machine and
//! with every version of the `rand` crates. Separate streams mean that changing, say, the mass
//! range leaves the graph of a seed unchanged.

use std::f64::consts::PI;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Scenario;
use crate::config::{
    DisturbanceKind, FormationSection, PathSpec, SafetySection, TrajectorySection, YawSpec,
};
use crate::graph::{CommGraph, GraphError};
use crate::safety::separation;
use crate::scenario::clearance::CLEARANCE_WARNING;
use crate::scenario::{DesiredTrajectory, Formation};

mod render;

/// The template of the settings nobody tunes per swarm: gains, delta, vehicle, remedies.
const TEMPLATE: &str = include_str!("../configs/paper5-calm.toml");
const TEMPLATE_NAME: &str = "configs/paper5-calm.toml";
/// The sections copied verbatim from the template, in this order.
const TEMPLATE_SECTIONS: [&str; 4] = ["gains", "delta", "vehicle.default", "remedies"];

/// More than this and `L + D`'s eigen-decomposition (O(N^3)) and the file stop being quick;
/// the process runtime would also start 2N + 1 processes.
pub const MAX_UAVS: usize = 1000;
/// Default probability of each extra edge of the random graph (beyond its spanning tree).
pub const DEFAULT_EXTRA_EDGE_PROBABILITY: f64 = 0.1;
/// The formation circle is made wide enough that neighbours on it are this far apart (m).
const FORMATION_SPACING: f64 = 1.0;
/// ...and never narrower than paper5's unit circle (m).
const FORMATION_MIN_RADIUS: f64 = 1.0;

/// What is wrong with a [`GenerateSpec`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GenerateError {
    #[error("uavs: a swarm needs at least 1 UAV")]
    NoUavs,
    #[error("uavs: {uavs} is more than the {max} a generated scenario supports")]
    TooManyUavs { uavs: usize, max: usize },
    #[error("graph star: needs at least 2 UAVs (a hub and a leaf), got {uavs}")]
    StarTooSmall { uavs: usize },
    #[error("hub: UAV id {hub} out of range 1..={uavs}")]
    HubOutOfRange { hub: usize, uavs: usize },
    #[error("hub: only the star graph has a hub, not the {graph} graph")]
    HubWithoutStar { graph: GraphKind },
    #[error("extra edges / average degree: only the random graph has them, not the {graph} graph")]
    DensityWithoutRandom { graph: GraphKind },
    #[error("extra-edge probability {p}: must lie in [0, 1]")]
    ExtraEdgeProbability { p: f64 },
    #[error(
        "average degree {degree}: must lie in [{min}, {max}] for {uavs} UAVs (a spanning tree .. the complete graph)"
    )]
    AverageDegree {
        degree: f64,
        min: f64,
        max: f64,
        uavs: usize,
    },
    #[error("leaders: no UAV sees the leader; Lemma 1 needs at least one")]
    NoLeaderLinks,
    #[error("leaders: UAV id {id} out of range 1..={uavs}")]
    LeaderIdOutOfRange { id: usize, uavs: usize },
    #[error("leaders: UAV {id} is listed twice")]
    DuplicateLeader { id: usize },
    #[error("leader count {count}: must lie in 1..={uavs}")]
    LeaderCount { count: usize, uavs: usize },
    #[error("mass range [{min}, {max}] kg: needs finite 0 < min <= max")]
    MassRange { min: f64, max: f64 },
    #[error(
        "mass {mass} kg: the vehicle's rotors lift at most {liftable:.2} kg at full speed, it could not hover"
    )]
    TooHeavy { mass: f64, liftable: f64 },
    #[error("yaw rate {rate} rad/s: must be finite")]
    YawRate { rate: f64 },
    #[error("speed {speed} m/s: must be finite and > 0")]
    Speed { speed: f64 },
    #[error("radius {radius} m: must be finite and > 0")]
    Radius { radius: f64 },
    #[error("speed / radius: the {trajectory} path has no speed or size to set (only {moving} do)")]
    NoSpeed {
        trajectory: TrajectoryKind,
        moving: String,
    },
    #[error(
        "speed {speed} m/s on radius {radius} m: the {trajectory} needs {needed:.3} m/s^2 on \
         one axis, above the controller's accel_limit of {limit} m/s^2 per axis; a radius of \
         at least {min_radius:.2} m (or a lower speed) keeps it within"
    )]
    Infeasible {
        trajectory: TrajectoryKind,
        speed: f64,
        radius: f64,
        needed: f64,
        limit: f64,
        min_radius: f64,
    },
    #[error("offset {offset} m: must be finite and >= 0")]
    Offset { offset: f64 },
    #[error("--delay {ms} ms: must be finite and >= 0")]
    Delay { ms: f64 },
    #[error("--drop {p}: a probability, 0 <= p <= 1")]
    Drop { p: f64 },
    #[error("--switching {min},{max} s: needs 0 < MIN <= MAX")]
    Switching { min: f64, max: f64 },
    #[error(
        "--switching-until {until} s: needs --switching, and a time within the run (0 < T < {duration})"
    )]
    SwitchingUntil { until: f64, duration: f64 },
    #[error("--path-loss {m} m: must be finite and > 0")]
    PathLoss { m: f64 },
    #[error("--burst {good},{bad} s: needs GOOD > 0 and BAD > 0, both finite")]
    Burst { good: f64, bad: f64 },
    #[error("dt {dt} s: must be finite and > 0")]
    Dt { dt: f64 },
    #[error(
        "dt {dt} s: paper5-calm's controller needs dt <= {max} s (its {observer}, gain {gain} \
         1/s, steps by explicit Euler)"
    )]
    DtTooLong {
        dt: f64,
        max: f64,
        observer: &'static str,
        gain: f64,
    },
    #[error("duration {duration} s: must be finite and at least one tick (dt = {dt} s)")]
    Duration { duration: f64, dt: f64 },
    #[error(
        "name `{name}`: use letters, digits, `-`, `_` and `.` only (it names the run's output folder)"
    )]
    Name { name: String },
    #[error("unknown {what} `{value}`: expected one of {choices}")]
    UnknownChoice {
        what: &'static str,
        value: String,
        choices: String,
    },
    /// A bug: the generator built a graph the graph module refuses.
    #[error("internal error: the generated graph is invalid: {0}")]
    Graph(#[from] GraphError),
    /// A bug: the built-in template no longer has what the generator copies from it.
    #[error("internal error: the built-in {TEMPLATE_NAME}: {0}")]
    Template(String),
}

/// The communication graph's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraphKind {
    /// `1 - 2 - ... - N - 1`.
    Ring,
    /// `1 - 2 - ... - N`.
    Path,
    /// Every UAV linked to the hub only.
    Star,
    /// Every pair linked.
    Complete,
    /// A seeded random spanning tree plus seeded random extra edges: always connected.
    Random,
}

impl GraphKind {
    pub const ALL: [Self; 5] = [
        Self::Ring,
        Self::Path,
        Self::Star,
        Self::Complete,
        Self::Random,
    ];
    pub const NAMES: [&'static str; 5] = ["ring", "path", "star", "complete", "random"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// The desired trajectory `n(t)` of the leader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryKind {
    Hover,
    Circle,
    Helix,
    /// The paper's `n(t) = [0.1 t, 0.001 t^2, 0.1 t]`, `psi_0 = t`.
    Polynomial,
    /// A horizontal figure-eight (the lemniscate of Gerono).
    Lemniscate,
}

impl TrajectoryKind {
    pub const ALL: [Self; 5] = [
        Self::Hover,
        Self::Circle,
        Self::Helix,
        Self::Polynomial,
        Self::Lemniscate,
    ];
    pub const NAMES: [&'static str; 5] = ["hover", "circle", "helix", "polynomial", "lemniscate"];
    /// The paths whose speed and size `--speed` and `--radius` set.
    pub const MOVING: [Self; 3] = [Self::Circle, Self::Helix, Self::Lemniscate];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Whether `--speed` and `--radius` apply to this path.
    pub fn has_speed(self) -> bool {
        Self::MOVING.contains(&self)
    }

    /// The yaw rate (rad/s) a path has unless one is asked for: the paper turns its yaw with
    /// `psi_0 = t`; the other paths keep the heading.
    pub fn default_yaw_rate(self) -> f64 {
        if self == Self::Polynomial { 1.0 } else { 0.0 }
    }
}

/// The names of [`DisturbanceKind`], as the scenario file spells them.
pub const DISTURBANCE_NAMES: [&str; 2] = ["none", "paper"];

pub fn disturbance_name(kind: DisturbanceKind) -> &'static str {
    match kind {
        DisturbanceKind::None => DISTURBANCE_NAMES[0],
        DisturbanceKind::Paper => DISTURBANCE_NAMES[1],
    }
}

/// Parses a disturbance name (`none`, `paper`).
pub fn parse_disturbance(s: &str) -> Result<DisturbanceKind, GenerateError> {
    let all = [DisturbanceKind::None, DisturbanceKind::Paper];
    parse_named("disturbance", s, &all, disturbance_name)
}

fn parse_named<T: Copy>(
    what: &'static str,
    s: &str,
    all: &[T],
    name: fn(T) -> &'static str,
) -> Result<T, GenerateError> {
    all.iter()
        .copied()
        .find(|&k| name(k) == s)
        .ok_or_else(|| GenerateError::UnknownChoice {
            what,
            value: s.to_string(),
            choices: all.iter().map(|&k| name(k)).collect::<Vec<_>>().join(", "),
        })
}

impl FromStr for GraphKind {
    type Err = GenerateError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named("graph", s, &Self::ALL, Self::name)
    }
}

impl FromStr for TrajectoryKind {
    type Err = GenerateError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named("trajectory", s, &Self::ALL, Self::name)
    }
}

impl fmt::Display for GraphKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for TrajectoryKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which UAVs see the leader (`d_i = 1`).
#[derive(Debug, Clone, PartialEq)]
pub enum LeaderLinks {
    /// These 1-based ids.
    Ids(Vec<usize>),
    /// This many, chosen deterministically: the star's hub first, otherwise evenly spread
    /// over the ids (`1 + j N / K`).
    Count(usize),
}

/// How dense the random graph is beyond its spanning tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RandomDensity {
    /// Each pair not in the tree gets an edge with this probability.
    ExtraEdgeProbability(f64),
    /// Add uniformly chosen extra edges until the average degree `2 E / N` is this (rounded to
    /// a whole number of edges).
    AverageDegree(f64),
}

/// Everything `quadswarm new` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateSpec {
    /// Scenario name (default `<graph><N>-<trajectory>-s<seed>`).
    pub name: Option<String>,
    pub uavs: usize,
    pub graph: GraphKind,
    /// Seeds the random graph, the masses and the offset directions.
    pub seed: u64,
    pub leaders: LeaderLinks,
    /// Random graph only (default [`DEFAULT_EXTRA_EDGE_PROBABILITY`]).
    pub density: Option<RandomDensity>,
    /// Star only: the hub's id (default 1).
    pub hub: Option<usize>,
    pub trajectory: TrajectoryKind,
    pub disturbance: DisturbanceKind,
    /// The desired heading's rate `psi_0' (rad/s)`, constant; `None`: the trajectory's own
    /// ([`TrajectoryKind::default_yaw_rate`]: the paper's polynomial turns, `psi_0 = t`, the
    /// other paths keep their heading).
    pub yaw_rate: Option<f64>,
    /// The leader's peak speed (m/s) on a moving path (circle, helix, lemniscate); `None`:
    /// the path's own rate (0.1 rad/s).
    pub speed: Option<f64>,
    /// The moving path's radius (m; the lemniscate's half-width); `None`: 3 m.
    pub radius: Option<f64>,
    /// `[min, max]` (kg): each UAV's mass drawn uniformly; `None`: every UAV has the template's.
    pub mass: Option<[f64; 2]>,
    /// Distance (m) of each UAV's start from its formation position `n(0) + F_i(0)`.
    pub offset: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// Tick length (s).
    pub dt: f64,
    /// `[links]`: a delay (ms) of every neighbour and leader message, rounded to ticks.
    pub delay_ms: Option<f64>,
    /// `[links]`: the probability that a message is lost.
    pub drop: Option<f64>,
    /// `[links]`: seeded random switching, every edge up and down for `[min, max]` s in turn.
    pub switching: Option<[f64; 2]>,
    /// The time (s) after which the switching stops and every edge stays up.
    pub switching_until: Option<f64>,
    /// `[links]`: path loss, half the messages lost at this distance (m).
    pub path_loss: Option<f64>,
    /// `[links]`: bursts of loss, `[good, bad]`: the mean time (s) between bursts and their
    /// mean length.
    pub burst: Option<[f64; 2]>,
    /// Each UAV starts near the slot across the formation from its own (UAV `i + N/2`'s), so
    /// that the straight paths to the slots cross in the middle.
    pub crossing: bool,
}

impl Default for GenerateSpec {
    fn default() -> Self {
        Self {
            name: None,
            uavs: 5,
            graph: GraphKind::Ring,
            seed: 0,
            leaders: LeaderLinks::Count(1),
            density: None,
            hub: None,
            // line8's helix, not the paper's polynomial: with starts off the formation, the
            // paper's turning yaw (psi_0 = t) diverged under paper5-calm's settings on 4 of the
            // 5 graphs of 5 UAVs when this was written; the helix converged on all 5.
            trajectory: TrajectoryKind::Helix,
            disturbance: DisturbanceKind::None,
            yaw_rate: None,
            speed: None,
            radius: None,
            mass: None,
            offset: 1.0,
            crossing: false,
            duration: 120.0,
            dt: 0.001,
            delay_ms: None,
            drop: None,
            switching: None,
            switching_until: None,
            path_loss: None,
            burst: None,
        }
    }
}

impl GenerateSpec {
    /// Whether any link option was given (the scenario then has `[links]`).
    pub fn has_links(&self) -> bool {
        self.delay_ms.is_some()
            || self.drop.is_some()
            || self.switching.is_some()
            || self.path_loss.is_some()
            || self.burst.is_some()
    }

    /// The `quadswarm new` command line that gives this spec (written into the file's header,
    /// so a generated file says how to make it again).
    pub fn command_line(&self) -> String {
        let mut words = vec![
            "quadswarm new".to_string(),
            format!("--uavs {}", self.uavs),
            format!("--graph {}", self.graph),
            format!("--seed {}", self.seed),
        ];
        if let Some(hub) = self.hub {
            words.push(format!("--hub {hub}"));
        }
        match self.density {
            Some(RandomDensity::ExtraEdgeProbability(p)) => {
                words.push(format!("--extra-edges {p}"))
            }
            Some(RandomDensity::AverageDegree(d)) => words.push(format!("--degree {d}")),
            None => {}
        }
        words.push(match &self.leaders {
            LeaderLinks::Ids(ids) => {
                let ids: Vec<String> = ids.iter().map(usize::to_string).collect();
                format!("--leaders {}", ids.join(","))
            }
            LeaderLinks::Count(k) => format!("--leader-count {k}"),
        });
        words.push(format!("--trajectory {}", self.trajectory));
        words.push(format!(
            "--disturbance {}",
            disturbance_name(self.disturbance)
        ));
        if let Some(rate) = self.yaw_rate {
            words.push(format!("--yaw-rate {rate}"));
        }
        if let Some(speed) = self.speed {
            words.push(format!("--speed {speed}"));
        }
        if let Some(radius) = self.radius {
            words.push(format!("--radius {radius}"));
        }
        if let Some([lo, hi]) = self.mass {
            words.push(format!("--mass {lo},{hi}"));
        }
        words.push(format!("--offset {}", self.offset));
        if self.crossing {
            words.push("--crossing".to_string());
        }
        words.push(format!("--duration {}", self.duration));
        words.push(format!("--dt {}", self.dt));
        if let Some(ms) = self.delay_ms {
            words.push(format!("--delay {ms}"));
        }
        if let Some(p) = self.drop {
            words.push(format!("--drop {p}"));
        }
        if let Some([lo, hi]) = self.switching {
            words.push(format!("--switching {lo},{hi}"));
        }
        if let Some(t) = self.switching_until {
            words.push(format!("--switching-until {t}"));
        }
        if let Some(m) = self.path_loss {
            words.push(format!("--path-loss {m}"));
        }
        if let Some([good, bad]) = self.burst {
            words.push(format!("--burst {good},{bad}"));
        }
        if let Some(name) = &self.name {
            words.push(format!("--name {name}"));
        }
        words.join(" ")
    }
}

/// The commented TOML text of the scenario `spec` describes.
pub fn generate(spec: &GenerateSpec) -> Result<String, GenerateError> {
    let plan = Plan::new(spec)?;
    Ok(render::render(spec, &plan))
}

/// The longest tick the template's leader-position observer allows (explicit Euler of its
/// consensus needs `c dt <= 1`), and its gain.
fn dt_bound(r: &crate::config::Remedies) -> Option<(&'static str, f64, f64)> {
    r.leader_position_observer
        .map(|o| ("leader-position observer", o.gain, 1.0 / o.gain))
}

/// The `c dt` the template's leader-motion and yaw observers keep at its own tick (400 1/s at
/// 1 ms): a longer tick gets the gain `MOTION_OBSERVER_GAIN_DT / dt`, so that explicit Euler
/// keeps the same margin below its bound of 1/2.
pub const MOTION_OBSERVER_GAIN_DT: f64 = 0.4;

/// The leader-motion and yaw observers' gain for `dt`, where the template's is too fast for it.
fn motion_observer_gain(r: &crate::config::Remedies, dt: f64) -> Option<f64> {
    let gain = r.leader_motion_observer.or(r.yaw_observer)?.gain;
    (gain * dt > MOTION_OBSERVER_GAIN_DT).then(|| MOTION_OBSERVER_GAIN_DT / dt)
}

/// Every choice made, before any text is written.
struct Plan {
    name: String,
    edges: Vec<[usize; 2]>,
    leaders: Vec<usize>,
    graph: CommGraph,
    density_note: String,
    formation: FormationSection,
    trajectory: TrajectorySection,
    masses: Option<Vec<f64>>,
    starts: Vec<Start>,
    template: Template,
    /// The leader-motion and yaw observers' gain where `dt` is longer than the template's
    /// gain allows (`None`: the template's).
    observer_gain: Option<f64>,
}

/// One UAV's initial position `n(0) + F_i(0) + offset u_i`.
struct Start {
    /// The slot it starts from (0-based): its own, or the one across with `crossing`.
    slot: usize,
    on_formation: [f64; 3],
    direction: [f64; 3],
    position: [f64; 3],
}

impl Plan {
    fn new(spec: &GenerateSpec) -> Result<Self, GenerateError> {
        validate(spec)?;
        let template = Template::load()?;
        validate_speed(spec, template.scenario.spec.remedies.accel_limit)?;
        let observer_gain = motion_observer_gain(&template.scenario.spec.remedies, spec.dt);
        if let Some((observer, gain, max)) = dt_bound(&template.scenario.spec.remedies)
            && spec.dt > max
        {
            return Err(GenerateError::DtTooLong {
                dt: spec.dt,
                max,
                observer,
                gain,
            });
        }
        let n = spec.uavs;
        let (edges, density_note) = edges(spec);
        let leaders = leaders(spec)?;
        let graph = CommGraph::new(n, &edges, &leaders)?;
        let masses = spec
            .mass
            .map(|range| masses(spec, range, &template))
            .transpose()?;
        // The template's vehicle, as `[safety]` derives its envelope (generated files keep the
        // section's defaults).
        let envelope =
            SafetySection::default().radii_of(1, &template.scenario.spec.vehicle.default);
        let formation = formation(n, envelope);
        let yaw_rate = spec
            .yaw_rate
            .unwrap_or_else(|| spec.trajectory.default_yaw_rate());
        let trajectory = trajectory(spec, yaw_rate)?;
        let starts = starts(spec, &formation, &trajectory, envelope);
        Ok(Self {
            name: spec.name.clone().unwrap_or_else(|| default_name(spec)),
            edges,
            leaders,
            graph,
            density_note,
            formation,
            trajectory,
            masses,
            starts,
            template,
            observer_gain,
        })
    }
}

fn default_name(spec: &GenerateSpec) -> String {
    format!(
        "{}{}-{}-s{}",
        spec.graph, spec.uavs, spec.trajectory, spec.seed
    )
}

// ---------------------------------------------------------------------------------------------
// Validation

fn validate(spec: &GenerateSpec) -> Result<(), GenerateError> {
    let n = spec.uavs;
    if n == 0 {
        return Err(GenerateError::NoUavs);
    }
    if n > MAX_UAVS {
        return Err(GenerateError::TooManyUavs {
            uavs: n,
            max: MAX_UAVS,
        });
    }
    validate_graph_options(spec)?;
    validate_leaders(spec)?;
    if let Some([min, max]) = spec.mass
        && !(min.is_finite() && max.is_finite() && min > 0.0 && min <= max)
    {
        return Err(GenerateError::MassRange { min, max });
    }
    if let Some(rate) = spec.yaw_rate
        && !rate.is_finite()
    {
        return Err(GenerateError::YawRate { rate });
    }
    if !(spec.offset.is_finite() && spec.offset >= 0.0) {
        return Err(GenerateError::Offset {
            offset: spec.offset,
        });
    }
    if let Some(ms) = spec.delay_ms
        && !(ms.is_finite() && ms >= 0.0)
    {
        return Err(GenerateError::Delay { ms });
    }
    if let Some(p) = spec.drop
        && !(0.0..=1.0).contains(&p)
    {
        return Err(GenerateError::Drop { p });
    }
    if let Some([min, max]) = spec.switching
        && !(min.is_finite() && max.is_finite() && min > 0.0 && min <= max)
    {
        return Err(GenerateError::Switching { min, max });
    }
    if let Some(until) = spec.switching_until
        && !(spec.switching.is_some() && until > 0.0 && until < spec.duration)
    {
        return Err(GenerateError::SwitchingUntil {
            until,
            duration: spec.duration,
        });
    }
    if let Some(m) = spec.path_loss
        && !(m.is_finite() && m > 0.0)
    {
        return Err(GenerateError::PathLoss { m });
    }
    if let Some([good, bad]) = spec.burst
        && !(good.is_finite() && bad.is_finite() && good > 0.0 && bad > 0.0)
    {
        return Err(GenerateError::Burst { good, bad });
    }
    if !(spec.dt.is_finite() && spec.dt > 0.0) {
        return Err(GenerateError::Dt { dt: spec.dt });
    }
    if !(spec.duration.is_finite() && spec.duration >= spec.dt) {
        return Err(GenerateError::Duration {
            duration: spec.duration,
            dt: spec.dt,
        });
    }
    if let Some(name) = &spec.name {
        validate_name(name)?;
    }
    Ok(())
}

fn validate_graph_options(spec: &GenerateSpec) -> Result<(), GenerateError> {
    let n = spec.uavs;
    if spec.graph == GraphKind::Star && n < 2 {
        return Err(GenerateError::StarTooSmall { uavs: n });
    }
    match spec.hub {
        Some(_) if spec.graph != GraphKind::Star => {
            return Err(GenerateError::HubWithoutStar { graph: spec.graph });
        }
        Some(hub) if hub == 0 || hub > n => {
            return Err(GenerateError::HubOutOfRange { hub, uavs: n });
        }
        _ => {}
    }
    match spec.density {
        Some(_) if spec.graph != GraphKind::Random => {
            Err(GenerateError::DensityWithoutRandom { graph: spec.graph })
        }
        Some(RandomDensity::ExtraEdgeProbability(p)) if !(0.0..=1.0).contains(&p) => {
            Err(GenerateError::ExtraEdgeProbability { p })
        }
        Some(RandomDensity::AverageDegree(degree)) => {
            let (min, max) = degree_range(n);
            // A little slack so that typing the bound itself (e.g. 1.8 for 10 UAVs) is accepted.
            if degree.is_finite() && degree >= min - 1e-9 && degree <= max + 1e-9 {
                Ok(())
            } else {
                Err(GenerateError::AverageDegree {
                    degree,
                    min,
                    max,
                    uavs: n,
                })
            }
        }
        _ => Ok(()),
    }
}

/// The average degrees a connected simple graph on `n` vertices can have: a tree's
/// `2 (n - 1) / n` up to the complete graph's `n - 1`.
fn degree_range(n: usize) -> (f64, f64) {
    let n = n as f64;
    (2.0 * (n - 1.0) / n, n - 1.0)
}

fn validate_leaders(spec: &GenerateSpec) -> Result<(), GenerateError> {
    let n = spec.uavs;
    match &spec.leaders {
        LeaderLinks::Count(count) if *count == 0 || *count > n => Err(GenerateError::LeaderCount {
            count: *count,
            uavs: n,
        }),
        LeaderLinks::Count(_) => Ok(()),
        LeaderLinks::Ids(ids) if ids.is_empty() => Err(GenerateError::NoLeaderLinks),
        LeaderLinks::Ids(ids) => {
            for (k, &id) in ids.iter().enumerate() {
                if id == 0 || id > n {
                    return Err(GenerateError::LeaderIdOutOfRange { id, uavs: n });
                }
                if ids[..k].contains(&id) {
                    return Err(GenerateError::DuplicateLeader { id });
                }
            }
            Ok(())
        }
    }
}

fn validate_name(name: &str) -> Result<(), GenerateError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && !name.starts_with('.');
    if ok {
        Ok(())
    } else {
        Err(GenerateError::Name {
            name: name.to_string(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Seeded randomness, portable: only integer arithmetic and sqrt on ChaCha8's output.

/// One independent stream per use, so that one option never shifts another's draws.
#[derive(Clone, Copy)]
enum Stream {
    Graph = 0,
    Masses = 1,
    Offsets = 2,
}

fn rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(stream as u64);
    rng
}

/// Uniform in `[0, 1)`: the top 53 bits of one draw.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Uniform in `0..n` (`n >= 1`), unbiased: draws from the largest multiple of `n` below 2^64.
fn below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    let n = n as u64;
    let limit = u64::MAX - u64::MAX % n;
    loop {
        let x = rng.next_u64();
        if x < limit {
            return (x % n) as usize;
        }
    }
}

/// A uniformly distributed unit vector: a point uniform in the cube, kept if inside the unit
/// ball (and not at its centre), normalised.
fn direction(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let p = [0, 1, 2].map(|_| 2.0 * unit(rng) - 1.0);
        let r2 = p.iter().map(|x| x * x).sum::<f64>();
        if r2 > 1e-6 && r2 <= 1.0 {
            let r = r2.sqrt();
            return p.map(|x| x / r);
        }
    }
}

fn shuffle<T>(rng: &mut ChaCha8Rng, items: &mut [T]) {
    for k in (1..items.len()).rev() {
        items.swap(k, below(rng, k + 1));
    }
}

// ---------------------------------------------------------------------------------------------
// Graph

/// The edges (1-based, `a < b`, sorted) and, for the random graph, what made it so dense.
fn edges(spec: &GenerateSpec) -> (Vec<[usize; 2]>, String) {
    let n = spec.uavs;
    let mut edges = match spec.graph {
        GraphKind::Path => (1..n).map(|i| [i, i + 1]).collect(),
        // Two UAVs: the ring's closing edge would repeat [1, 2].
        GraphKind::Ring if n >= 3 => (1..=n).map(|i| [i, i % n + 1]).collect(),
        GraphKind::Ring => (1..n).map(|i| [i, i + 1]).collect(),
        GraphKind::Star => {
            let hub = spec.hub.unwrap_or(1);
            (1..=n).filter(|&j| j != hub).map(|j| [hub, j]).collect()
        }
        GraphKind::Complete => all_pairs(n),
        GraphKind::Random => return random_edges(spec),
    };
    normalise(&mut edges);
    (edges, String::new())
}

fn all_pairs(n: usize) -> Vec<[usize; 2]> {
    (1..=n)
        .flat_map(|a| (a + 1..=n).map(move |b| [a, b]))
        .collect()
}

/// Each edge as `[low, high]`, in lexicographic order: the file reads the same for equal graphs.
fn normalise(edges: &mut [[usize; 2]]) {
    for e in edges.iter_mut() {
        e.sort_unstable();
    }
    edges.sort_unstable();
}

/// A random spanning tree (connected, so every UAV reaches whichever UAV sees the leader), plus
/// random extra edges.
fn random_edges(spec: &GenerateSpec) -> (Vec<[usize; 2]>, String) {
    let n = spec.uavs;
    let mut rng = rng(spec.seed, Stream::Graph);
    let mut edges = random_tree(&mut rng, n);
    let mut tree = edges.clone();
    normalise(&mut tree);
    let mut others: Vec<[usize; 2]> = all_pairs(n)
        .into_iter()
        .filter(|e| tree.binary_search(e).is_err())
        .collect();
    let density = spec.density.unwrap_or(RandomDensity::ExtraEdgeProbability(
        DEFAULT_EXTRA_EDGE_PROBABILITY,
    ));
    let note = match density {
        RandomDensity::ExtraEdgeProbability(p) => {
            edges.extend(others.into_iter().filter(|_| unit(&mut rng) < p));
            format!("each other pair with probability {p}")
        }
        RandomDensity::AverageDegree(d) => {
            let target = (d * n as f64 / 2.0).round() as usize;
            let extra = target.saturating_sub(n - 1).min(others.len());
            shuffle(&mut rng, &mut others);
            edges.extend_from_slice(&others[..extra]);
            format!("{extra} other pairs chosen uniformly for an average degree of {d}")
        }
    };
    normalise(&mut edges);
    (edges, note)
}

/// A random recursive tree over a random order of the UAVs: each UAV in turn links to a
/// uniformly chosen earlier one.
fn random_tree(rng: &mut ChaCha8Rng, n: usize) -> Vec<[usize; 2]> {
    let mut order: Vec<usize> = (1..=n).collect();
    shuffle(rng, &mut order);
    (1..n).map(|k| [order[k], order[below(rng, k)]]).collect()
}

/// The leader-linked ids, ascending.
fn leaders(spec: &GenerateSpec) -> Result<Vec<usize>, GenerateError> {
    let n = spec.uavs;
    let mut ids = match &spec.leaders {
        LeaderLinks::Ids(ids) => ids.clone(),
        // The hub reaches every UAV in one hop: it sees the leader first.
        LeaderLinks::Count(k) if spec.graph == GraphKind::Star => {
            let hub = spec.hub.unwrap_or(1);
            let leaves: Vec<usize> = (1..=n).filter(|&j| j != hub).collect();
            std::iter::once(hub).chain(spread(&leaves, k - 1)).collect()
        }
        LeaderLinks::Count(k) => spread(&(1..=n).collect::<Vec<_>>(), *k),
    };
    ids.sort_unstable();
    if ids.is_empty() {
        return Err(GenerateError::NoLeaderLinks);
    }
    Ok(ids)
}

/// `k` of `items` (`k <= len`), evenly spread, starting with the first.
fn spread(items: &[usize], k: usize) -> Vec<usize> {
    (0..k).map(|j| items[j * items.len() / k]).collect()
}

// ---------------------------------------------------------------------------------------------
// Formation, trajectory, vehicles, initial states

/// A static circle around the leader, wide enough that neighbours on it are
/// `FORMATION_SPACING` apart (chord `2 r sin(pi / N)`), in centimetres rounded up, and never
/// closer than [`CLEARANCE_WARNING`] of the distance at which two `envelope`s touch.
fn formation(n: usize, envelope: [f64; 3]) -> FormationSection {
    let spacing = FORMATION_SPACING.max(CLEARANCE_WARNING * 2.0 * envelope[0].max(envelope[1]));
    let radius = if n == 1 {
        0.0
    } else {
        let r = spacing / (2.0 * (PI / n as f64).sin());
        (r.max(FORMATION_MIN_RADIUS) * 100.0).ceil() / 100.0
    };
    FormationSection {
        radius,
        phase: 0.0,
        rate: 0.0,
        offsets: Vec::new(),
    }
}

/// The radius (m) of a moving path unless `--radius` sets one.
pub const DEFAULT_RADIUS: f64 = 3.0;
/// The rate (rad/s) of a moving path unless `--speed` sets one.
pub const DEFAULT_OMEGA: f64 = 0.1;
/// The helix's climb (m/s).
pub const HELIX_CLIMB: f64 = 0.1;

/// The path `spec` asks for, its heading turning at `yaw_rate` (rad/s) from 0. On a moving
/// path, `--speed` is the speed of its horizontal motion, `r omega` on the circle and the
/// helix (which also climbs), `sqrt(2) r omega` on the lemniscate (its peak, at the crossing).
fn trajectory(spec: &GenerateSpec, yaw_rate: f64) -> Result<TrajectorySection, GenerateError> {
    let kind = spec.trajectory;
    let r = spec.radius.unwrap_or(DEFAULT_RADIUS);
    let omega = match spec.speed {
        None => DEFAULT_OMEGA,
        Some(v) if kind == TrajectoryKind::Lemniscate => v / (2f64.sqrt() * r),
        Some(v) => v / r,
    };
    let path = match kind {
        TrajectoryKind::Hover => PathSpec::Hover {
            position: [0.0, 0.0, 2.0],
        },
        TrajectoryKind::Circle => PathSpec::Circle {
            center: [0.0, 0.0, 2.0],
            radius: r,
            omega,
        },
        TrajectoryKind::Helix => PathSpec::Helix {
            center: [0.0, 0.0, 0.0],
            radius: r,
            omega,
            climb_rate: HELIX_CLIMB,
        },
        TrajectoryKind::Lemniscate => PathSpec::Lemniscate {
            center: [0.0, 0.0, 2.0],
            radius: r,
            omega,
        },
        TrajectoryKind::Polynomial => PathSpec::Polynomial {
            x: vec![0.0, 0.1],
            y: vec![0.0, 0.0, 0.001],
            z: vec![0.0, 0.1],
        },
    };
    Ok(TrajectorySection {
        path,
        yaw: YawSpec {
            initial: 0.0,
            rate: yaw_rate,
        },
    })
}

/// The largest `|n_l''|` on one axis of a moving path at `speed` on `radius`: `v^2 / r` on
/// the circle and the helix, and on the lemniscate too (`2 r omega^2` across it, with
/// `v = sqrt(2) r omega`).
pub fn peak_axis_acceleration(speed: f64, radius: f64) -> f64 {
    speed * speed / radius
}

/// The largest `|n''|` of a moving path at `speed` on `radius`: `v^2 / r` on the circle and
/// the helix, `17/16 v^2 / r` on the lemniscate.
pub fn peak_acceleration(kind: TrajectoryKind, speed: f64, radius: f64) -> f64 {
    let factor = if kind == TrajectoryKind::Lemniscate {
        17.0 / 16.0
    } else {
        1.0
    };
    factor * speed * speed / radius
}

/// `--speed` and `--radius`: positive, on a moving path only, and within the template's
/// acceleration limit on every axis (`r omega^2`, twice that across a lemniscate).
fn validate_speed(spec: &GenerateSpec, accel_limit: Option<f64>) -> Result<(), GenerateError> {
    if spec.speed.is_none() && spec.radius.is_none() {
        return Ok(());
    }
    let kind = spec.trajectory;
    if !kind.has_speed() {
        return Err(GenerateError::NoSpeed {
            trajectory: kind,
            moving: TrajectoryKind::MOVING.map(TrajectoryKind::name).join(", "),
        });
    }
    if let Some(speed) = spec.speed
        && !(speed.is_finite() && speed > 0.0)
    {
        return Err(GenerateError::Speed { speed });
    }
    let radius = spec.radius.unwrap_or(DEFAULT_RADIUS);
    if !(radius.is_finite() && radius > 0.0) {
        return Err(GenerateError::Radius { radius });
    }
    let speed = spec.speed.unwrap_or(match kind {
        TrajectoryKind::Lemniscate => 2f64.sqrt() * radius * DEFAULT_OMEGA,
        _ => radius * DEFAULT_OMEGA,
    });
    let needed = peak_axis_acceleration(speed, radius);
    if let Some(limit) = accel_limit
        && needed > limit
    {
        return Err(GenerateError::Infeasible {
            trajectory: kind,
            speed,
            radius,
            needed,
            limit,
            min_radius: radius * needed / limit,
        });
    }
    Ok(())
}

/// Per UAV, a mass uniform in `[min, max]`, rounded to grams and kept inside the range.
fn masses(
    spec: &GenerateSpec,
    [min, max]: [f64; 2],
    template: &Template,
) -> Result<Vec<f64>, GenerateError> {
    let liftable = template.liftable_mass();
    if max >= liftable {
        return Err(GenerateError::TooHeavy {
            mass: max,
            liftable,
        });
    }
    let mut rng = rng(spec.seed, Stream::Masses);
    Ok((0..spec.uavs)
        .map(|_| round_to(min + (max - min) * unit(&mut rng), 1e3).clamp(min, max))
        .collect())
}

/// `h_i(0) = n(0) + F_j(0) + offset u_i`, `u_i` a seeded random unit vector, `j = i` (or the
/// slot across the formation with `crossing`); micrometres. A direction that would start two
/// UAVs' collision envelopes (`envelope`, the template vehicle's) within
/// [`CLEARANCE_WARNING`] of touching is drawn again, so no generated swarm starts in a
/// collision.
fn starts(
    spec: &GenerateSpec,
    formation: &FormationSection,
    trajectory: &TrajectorySection,
    envelope: [f64; 3],
) -> Vec<Start> {
    // The simulator's own n(t) and F_i(t), so the start is exactly where the formation is.
    let n0 = DesiredTrajectory::new(trajectory).reference(0, 0.0).n;
    let n = spec.uavs;
    let shape = Formation::new(formation, n);
    let mut rng = rng(spec.seed, Stream::Offsets);
    let mut out: Vec<Start> = Vec::with_capacity(n);
    for i in 0..n {
        let slot = if spec.crossing { (i + n / 2) % n } else { i };
        let f0 = shape.at(slot, 0.0).f;
        let on_formation = [0, 1, 2].map(|l| n0[l] + f0[l]);
        // The first draw that clears every earlier start by the warning distance, else
        // (a small offset between close slots may leave no room) the clearest of 256.
        let mut best: Option<(f64, Start)> = None;
        for _ in 0..256 {
            let direction = direction(&mut rng);
            let position =
                [0, 1, 2].map(|l| round_to(on_formation[l] + spec.offset * direction[l], 1e6));
            let clearance = out
                .iter()
                .map(|o| {
                    let d = std::array::from_fn(|l| position[l] - o.position[l]);
                    separation(d, envelope, envelope)
                })
                .fold(f64::INFINITY, f64::min);
            if best.as_ref().is_none_or(|(c, _)| clearance > *c) {
                let start = Start {
                    slot,
                    on_formation,
                    direction,
                    position,
                };
                best = Some((clearance, start));
            }
            if clearance >= CLEARANCE_WARNING {
                break;
            }
        }
        let Some((_, start)) = best else {
            unreachable!("at least one draw")
        };
        out.push(start);
    }
    out
}

/// `x` rounded to `1 / per_unit` (dividing by an exact power of ten gives the decimal's
/// nearest double, so the file shows short numbers).
fn round_to(x: f64, per_unit: f64) -> f64 {
    let y = (x * per_unit).round() / per_unit;
    if y == 0.0 { 0.0 } else { y } // no "-0.0" in the file
}

// ---------------------------------------------------------------------------------------------
// The template: paper5-calm's settings

struct Template {
    /// The copied sections' text, in `TEMPLATE_SECTIONS` order.
    sections: Vec<String>,
    scenario: Scenario,
}

impl Template {
    fn load() -> Result<Self, GenerateError> {
        let scenario = Scenario::from_toml(TEMPLATE, Path::new(TEMPLATE_NAME))
            .map_err(|e| GenerateError::Template(e.to_string()))?;
        let sections = TEMPLATE_SECTIONS
            .iter()
            .map(|s| {
                section_text(TEMPLATE, s)
                    .ok_or_else(|| GenerateError::Template(format!("no [{s}] section")))
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { sections, scenario })
    }

    /// The heaviest vehicle that four rotors at full speed hold up: `4 b w_max^2 / g`.
    fn liftable_mass(&self) -> f64 {
        let v = &self.scenario.spec.vehicle.default;
        4.0 * v.thrust_coefficient * v.rotor_speed_max.powi(2) / self.scenario.spec.gravity
    }

    fn section(&self, header: &str) -> &str {
        let k = TEMPLATE_SECTIONS.iter().position(|s| *s == header);
        k.map_or("", |k| self.sections[k].as_str())
    }
}

/// The lines of section `[header]` in `file`, with the comment lines right above its header,
/// without the blank and comment lines that end it (those introduce the next section).
fn section_text(file: &str, header: &str) -> Option<String> {
    let lines: Vec<&str> = file.lines().collect();
    let is_comment = |l: &str| l.trim_start().starts_with('#');
    let at = lines
        .iter()
        .position(|l| l.trim() == format!("[{header}]"))?;
    let mut start = at;
    while start > 0 && is_comment(lines[start - 1]) {
        start -= 1;
    }
    let mut end = at + 1;
    while end < lines.len() && !lines[end].trim_start().starts_with('[') {
        end += 1;
    }
    while end > at + 1 && (lines[end - 1].trim().is_empty() || is_comment(lines[end - 1])) {
        end -= 1;
    }
    Some(lines[start..end].join("\n"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn template_sections_are_found_whole() {
        let gains = section_text(TEMPLATE, "gains").expect("[gains]");
        assert!(gains.starts_with("[gains]\nk_h = 1.0"));
        assert!(gains.ends_with("alpha_derivative = \"full\""));
        let delta = section_text(TEMPLATE, "delta").expect("[delta]");
        assert!(
            delta.starts_with("# delta(t) = 0.1 exp(-t)\n[delta]"),
            "{delta}"
        );
        assert!(section_text(TEMPLATE, "nope").is_none());
    }

    #[test]
    fn below_is_in_range_and_unit_in_zero_one() {
        let mut r = rng(3, Stream::Graph);
        for n in 1..50 {
            assert!(below(&mut r, n) < n);
            let u = unit(&mut r);
            assert!((0.0..1.0).contains(&u));
        }
    }

    #[test]
    fn directions_are_unit_vectors() {
        let mut r = rng(5, Stream::Offsets);
        for _ in 0..100 {
            let d = direction(&mut r);
            let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((len - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn spread_starts_with_the_first_and_is_distinct() {
        assert_eq!(
            spread(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12], 3),
            [1, 5, 9]
        );
        assert_eq!(spread(&[1, 2, 3], 3), [1, 2, 3]);
        assert_eq!(spread(&[4], 1), [4]);
    }
}
