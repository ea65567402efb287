//! The scenario file (`configs/*.toml`): schema, defaults and validation.
//!
//! Parsing rejects unknown keys; [`Scenario::load`] then validates every value and builds the
//! communication graph, so that every later stage works on a scenario known to be well-formed.
//! Errors name the file, the key and the reason.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::graph::{CommGraph, GraphError};

/// A configuration error: which file, which key, and why.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: key `{key}`: {reason}")]
    Invalid {
        file: PathBuf,
        key: String,
        reason: String,
    },
}

/// The raw file, as written by the user.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Tick length (s).
    pub dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    pub graph: GraphSection,
    pub formation: FormationSection,
    pub trajectory: TrajectorySection,
    pub gains: Gains,
    pub delta: DeltaSection,
    #[serde(default)]
    pub disturbance: DisturbanceSection,
    pub vehicle: VehicleSection,
    pub initial: InitialSection,
    #[serde(default)]
    pub remedies: Remedies,
    pub check: CheckSection,
    #[serde(default)]
    pub output: OutputSection,
}

fn default_gravity() -> f64 {
    9.8
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSection {
    /// Number of UAVs; ids are `1..=uavs`.
    pub uavs: usize,
    /// Undirected edges `[i, j]` between UAV ids.
    pub edges: Vec<[usize; 2]>,
    /// UAV ids that receive the leader's reference (`d_i = 1`).
    pub leader: Vec<usize>,
    /// Free text: where the topology comes from.
    #[serde(default)]
    pub note: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// Rotating circle `F_i = radius [cos(phase_i + rate t), sin(phase_i + rate t), 0]`,
    /// `phase_i = 2 pi i / N + phase`. Radius 0 disables it.
    #[serde(default)]
    pub radius: f64,
    #[serde(default)]
    pub phase: f64,
    #[serde(default)]
    pub rate: f64,
    /// Fixed offsets added to the circle, one per UAV (or none).
    #[serde(default)]
    pub offsets: Vec<[f64; 3]>,
}

// No `deny_unknown_fields` here: serde cannot combine it with `flatten`; the flattened
// `PathSpec` rejects unknown keys instead.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrajectorySection {
    #[serde(flatten)]
    pub path: PathSpec,
    pub yaw: YawSpec,
}

/// The desired trajectory `n(t)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathSpec {
    /// Per-axis polynomial coefficients `c0 + c1 t + c2 t^2 + ...`.
    Polynomial {
        x: Vec<f64>,
        y: Vec<f64>,
        z: Vec<f64>,
    },
    Hover {
        position: [f64; 3],
    },
    /// Horizontal circle `center + radius [cos(omega t), sin(omega t), 0]`.
    Circle {
        center: [f64; 3],
        radius: f64,
        omega: f64,
    },
    /// A circle that climbs at `climb_rate` (m/s).
    Helix {
        center: [f64; 3],
        radius: f64,
        omega: f64,
        climb_rate: f64,
    },
}

/// The desired yaw `psi_0(t) = initial + rate t`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawSpec {
    #[serde(default)]
    pub initial: f64,
    #[serde(default)]
    pub rate: f64,
}

/// Every gain of MODEL.md §3, §5, §6.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub k_h: f64,
    pub k_v: f64,
    pub lambda_h: f64,
    pub lambda_v: f64,
    pub lambda_theta: f64,
    pub k_m: f64,
    pub k_n: f64,
    pub lambda_m: f64,
    pub lambda_n: f64,
    pub lambda_phi: f64,
    pub eps1: f64,
    pub eps2: f64,
    /// Which time derivative of `alpha` the position controller (16) uses.
    #[serde(default)]
    pub alpha_derivative: AlphaDerivative,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaDerivative {
    /// The chain rule through `chi`, including the formation terms `F_i, F_j, F_i'`.
    #[default]
    Full,
    /// Exactly the terms the paper lists under (16).
    Paper,
}

/// `delta(t) = max(delta0 exp(-rate t), floor)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeltaSection {
    pub delta0: f64,
    pub rate: f64,
    #[serde(default)]
    pub floor: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// Scale factors of `[w_h, w_v, w_m, w_n]`, for sensitivity studies (default 1).
    #[serde(default = "unit_scale")]
    pub scale: [f64; 4],
}

fn unit_scale() -> [f64; 4] {
    [1.0; 4]
}

impl Default for DisturbanceSection {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::None,
            scale: unit_scale(),
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    #[default]
    None,
    /// `w_h = w_v = 0.25 sin t cos t`, `w_m = w_n = 0.15 cos^2 t + 0.25 sin t` on every axis.
    Paper,
}

/// The vehicle's true parameters (only the plant reads them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass (kg).
    pub mass: f64,
    /// Moments of inertia `J_x, J_y, J_z` (kg m^2).
    pub inertia: [f64; 3],
    /// Arm length `l` (m).
    pub arm_length: f64,
    /// Thrust coefficient `b`.
    pub thrust_coefficient: f64,
    /// Drag-torque coefficient `d`.
    pub drag_coefficient: f64,
    /// Rotor inertia `J_r` (kg m^2).
    pub rotor_inertia: f64,
    /// Translational drag `d_x, d_y, d_z`.
    pub translational_drag: [f64; 3],
    /// Rotational drag `d_phi, d_theta, d_psi`.
    pub rotational_drag: [f64; 3],
    /// Rotor speed limits (rad/s).
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
    /// How the mixer meets the rotor limits (`"clamp"`, the paper's plant, by default).
    #[serde(default)]
    pub mixer: MixerKind,
}

/// The vehicle's control allocation when a command asks more than the rotors can give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixerKind {
    /// Each rotor clamped on its own (MODEL.md §7): yaw can take roll/pitch authority.
    #[default]
    Clamp,
    /// Desaturation by priority, as flight stacks allocate (PX4's control allocation): roll
    /// and pitch first, then collective thrust, yaw last and only with what is left.
    Priority,
}

/// A per-UAV override: any subset of the vehicle parameters.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleOverride {
    pub uav: usize,
    pub mass: Option<f64>,
    pub inertia: Option<[f64; 3]>,
    pub arm_length: Option<f64>,
    pub thrust_coefficient: Option<f64>,
    pub drag_coefficient: Option<f64>,
    pub rotor_inertia: Option<f64>,
    pub translational_drag: Option<[f64; 3]>,
    pub rotational_drag: Option<[f64; 3]>,
    pub rotor_speed_min: Option<f64>,
    pub rotor_speed_max: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    pub default: VehicleParams,
    #[serde(default)]
    pub overrides: Vec<VehicleOverride>,
}

/// Initial states, one entry per UAV; velocities, attitudes and rates default to zero.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    pub positions: Vec<[f64; 3]>,
    #[serde(default)]
    pub velocities: Vec<[f64; 3]>,
    #[serde(default)]
    pub attitudes: Vec<[f64; 3]>,
}

/// Remedies on top of the paper. Every one is off by default (docs/control.md).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Remedies {
    /// Clip each component of the commanded acceleration `u_i` to `[-a, a]` (m/s^2).
    pub accel_limit: Option<f64>,
    /// Keep `u_i3 + g >= min_thrust_accel` so that Remark 1 never inverts the thrust.
    pub min_thrust_accel: Option<f64>,
    /// Limit the tilt of the commanded thrust vector (deg).
    pub tilt_limit_deg: Option<f64>,
    /// A separate `delta(t)` for the attitude loop (defaults to the position loop's).
    pub attitude_delta: Option<DeltaSection>,
    /// sigma-modification (leakage) rates of the adaptive laws.
    #[serde(default)]
    pub leakage: Leakage,
    /// Projection bounds: each estimate is kept in `[-bound, bound]` (`[0, bound]` for `mu`).
    #[serde(default)]
    pub projection: Projection,
    /// Distributed estimate of the leader's velocity `n'` for the followers' feed-forward.
    pub leader_velocity_estimator: Option<EstimatorGains>,
    /// Disturbance observers: bandwidths (rad/s) per channel.
    #[serde(default)]
    pub disturbance_observer: DisturbanceObserver,
    /// Second-order command filter on the desired attitude, giving its rate as feed-forward.
    pub attitude_command_filter: Option<CommandFilter>,
    /// Remark 1 with the vehicle's measured yaw instead of the estimate `psi_i0`, so the
    /// desired thrust direction is realised in the heading the vehicle actually has.
    #[serde(default)]
    pub remark1_measured_yaw: bool,
    /// Divide the formation error `chi_i` (8) by `|N_i| + d_i`, so that the position loop's
    /// gain on the vehicle's own state no longer grows with its number of neighbours.
    #[serde(default)]
    pub normalised_consensus: bool,
    /// Normalised gradient laws for the parameter estimates: `Thetahat' = lambda v eta /
    /// (1 + v^2)` (19) and `Phihat' = lambda rho xi / (1 + |xi|^2)` (43), so that a large
    /// regressor (a fast transient, or the rotor imbalance `O` of saturated rotors) cannot
    /// turn the adaptation into a high-gain loop.
    #[serde(default)]
    pub normalised_adaptation: bool,
    /// A distributed observer of the leader's position `n`, and a term tracking it in `chi_i`.
    pub leader_position_observer: Option<LeaderPositionObserver>,
}

/// The leader-position observer remedy: followers estimate `n` by consensus on their
/// neighbours' estimates (software only, so it can be much faster than the vehicles), and
/// `chi_i` gains `tracking (h_i - F_i - n_hat_i)`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderPositionObserver {
    /// Consensus rate `c` (1/s) of `n_hat_i' = nu_i + c (mean_j n_hat_j - n_hat_i)`.
    pub gain: f64,
    /// Weight of the absolute term `h_i - F_i - n_hat_i` in `chi_i`.
    pub tracking: f64,
}

/// One optional value per adaptive estimate of (13), (19), (36), (43): the leakage rates
/// ([`Leakage`]) or the projection bounds ([`Projection`]).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerEstimate {
    pub mu_h: Option<f64>,
    pub mu_v: Option<f64>,
    pub theta: Option<f64>,
    pub mu_m: Option<f64>,
    pub mu_n: Option<f64>,
    pub phi: Option<f64>,
}

impl PerEstimate {
    /// Every entry with its key.
    pub fn entries(&self) -> [(&'static str, Option<f64>); 6] {
        [
            ("mu_h", self.mu_h),
            ("mu_v", self.mu_v),
            ("theta", self.theta),
            ("mu_m", self.mu_m),
            ("mu_n", self.mu_n),
            ("phi", self.phi),
        ]
    }
}

/// sigma-modification rates `x' = .. - sigma x` of the adaptive laws.
pub type Leakage = PerEstimate;
/// Projection bounds: each estimate is kept in `[-bound, bound]` (`[0, bound]` for `mu`).
pub type Projection = PerEstimate;

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorGains {
    pub eps1: f64,
    pub eps2: f64,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceObserver {
    /// On `h' = v + w_h` (estimates `w_h`).
    pub position: Option<f64>,
    /// On `h' = v + w_h` with `w_h` modelled as a ramp (an extended state observer): estimates
    /// `w_h` and its rate, which then enters `d alpha/dt`. Instead of `position`.
    pub position_ramp: Option<f64>,
    /// On `v' = u + Theta v + w_v` (estimates everything the command does not explain).
    pub velocity: Option<f64>,
    /// On the Euler kinematics `m' = n + f + w_m` (estimates `w_m`).
    pub attitude: Option<f64>,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandFilter {
    /// Natural frequency (rad/s).
    pub omega: f64,
    /// Damping ratio.
    pub zeta: f64,
}

/// The convergence verdict.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckSection {
    /// Start of the window (s) over which the formation error is checked; it ends at `duration`.
    pub settle_time: f64,
    /// Each UAV's max formation error `|h_i - F_i - n|` over the window must stay below this (m).
    pub tolerance: f64,
    /// Also require the error to be falling: the max over the window's second half must not
    /// exceed the max over its first half.
    #[serde(default)]
    pub require_falling: bool,
    /// With `require_falling`: how much (m) the second half's max may exceed the first half's
    /// before the error counts as growing (a run settled at its numerical floor is flat).
    #[serde(default)]
    pub growth_allowance: f64,
    /// Divergence: stop the run when a formation error exceeds this (m).
    #[serde(default = "default_divergence_error")]
    pub divergence_error: f64,
    /// Divergence: stop the run when roll or pitch exceeds this (deg).
    #[serde(default = "default_divergence_tilt")]
    pub divergence_tilt_deg: f64,
}

fn default_divergence_error() -> f64 {
    50.0
}

fn default_divergence_tilt() -> f64 {
    85.0
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Write every k-th tick to `timeseries.csv`.
    #[serde(default = "default_every")]
    pub every: u64,
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            every: default_every(),
        }
    }
}

fn default_every() -> u64 {
    10
}

/// A validated scenario: the file's content plus what is derived from it.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: PathBuf,
    pub spec: ScenarioFile,
    pub graph: CommGraph,
    /// Vehicle parameters per UAV (index `i - 1`), overrides applied.
    pub vehicles: Vec<VehicleParams>,
    pub ticks: u64,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parses and validates scenario text; `file` is only used to name it in errors.
    pub fn from_toml(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let spec: ScenarioFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::from_spec(spec, file)
    }

    pub fn from_spec(spec: ScenarioFile, file: &Path) -> Result<Self, ConfigError> {
        let v = Validator { file };
        v.validate(&spec)?;
        let graph = CommGraph::new(spec.graph.uavs, &spec.graph.edges, &spec.graph.leader)
            .map_err(|e| v.graph_error(e))?;
        let vehicles = (1..=spec.graph.uavs)
            .map(|i| resolve_vehicle(&spec.vehicle, i))
            .collect::<Vec<_>>();
        for (i, p) in vehicles.iter().enumerate() {
            v.vehicle(p, &format!("vehicle (UAV {})", i + 1))?;
        }
        let ticks = (spec.duration / spec.dt).round() as u64;
        Ok(Self {
            file: file.to_path_buf(),
            spec,
            graph,
            vehicles,
            ticks,
        })
    }

    pub fn uavs(&self) -> usize {
        self.graph.len()
    }

    pub fn dt(&self) -> f64 {
        self.spec.dt
    }

    /// Time of tick `k`.
    pub fn time(&self, tick: u64) -> f64 {
        tick as f64 * self.spec.dt
    }
}

fn resolve_vehicle(section: &VehicleSection, uav: usize) -> VehicleParams {
    let mut p = section.default;
    for o in section.overrides.iter().filter(|o| o.uav == uav) {
        macro_rules! apply {
            ($($f:ident),*) => { $( if let Some(x) = o.$f { p.$f = x; } )* };
        }
        apply!(
            mass,
            inertia,
            arm_length,
            thrust_coefficient,
            drag_coefficient,
            rotor_inertia,
            translational_drag,
            rotational_drag,
            rotor_speed_min,
            rotor_speed_max
        );
    }
    p
}

struct Validator<'a> {
    file: &'a Path,
}

impl Validator<'_> {
    fn err(&self, key: &str, reason: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    fn graph_error(&self, e: GraphError) -> ConfigError {
        let key = match &e {
            GraphError::NoUavs => "graph.uavs",
            GraphError::LeaderIdOutOfRange { .. } | GraphError::DuplicateLeader { .. } => {
                "graph.leader"
            }
            GraphError::NoLeaderLink | GraphError::Unreachable { .. } => "graph",
            _ => "graph.edges",
        };
        self.err(key, e.to_string())
    }

    fn finite(&self, key: &str, x: f64) -> Result<(), ConfigError> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(self.err(key, format!("must be a finite number, got {x}")))
        }
    }

    fn positive(&self, key: &str, x: f64) -> Result<(), ConfigError> {
        self.finite(key, x)?;
        if x > 0.0 {
            Ok(())
        } else {
            Err(self.err(key, format!("must be > 0, got {x}")))
        }
    }

    fn non_negative(&self, key: &str, x: f64) -> Result<(), ConfigError> {
        self.finite(key, x)?;
        if x >= 0.0 {
            Ok(())
        } else {
            Err(self.err(key, format!("must be >= 0, got {x}")))
        }
    }

    fn all_finite(&self, key: &str, xs: &[f64]) -> Result<(), ConfigError> {
        xs.iter().try_for_each(|&x| self.finite(key, x))
    }

    fn validate(&self, s: &ScenarioFile) -> Result<(), ConfigError> {
        self.positive("dt", s.dt)?;
        self.positive("duration", s.duration)?;
        if s.duration < s.dt {
            return Err(self.err("duration", "must be at least one tick (dt)"));
        }
        self.positive("gravity", s.gravity)?;
        let n = s.graph.uavs;
        if n == 0 {
            return Err(self.err("graph.uavs", "must be at least 1"));
        }

        let f = &s.formation;
        self.non_negative("formation.radius", f.radius)?;
        self.finite("formation.phase", f.phase)?;
        self.finite("formation.rate", f.rate)?;
        if !f.offsets.is_empty() && f.offsets.len() != n {
            return Err(self.err(
                "formation.offsets",
                format!("needs one entry per UAV ({n}), got {}", f.offsets.len()),
            ));
        }
        self.all_finite("formation.offsets", f.offsets.as_flattened())?;

        self.all_finite("disturbance.scale", &s.disturbance.scale)?;
        self.trajectory(&s.trajectory)?;
        self.gains(&s.gains)?;
        self.delta("delta", &s.delta)?;
        self.vehicle(&s.vehicle.default, "vehicle.default")?;
        for (k, o) in s.vehicle.overrides.iter().enumerate() {
            if o.uav == 0 || o.uav > n {
                return Err(self.err(
                    &format!("vehicle.overrides[{k}].uav"),
                    format!("UAV id {} out of range 1..={n}", o.uav),
                ));
            }
        }
        self.initial(&s.initial, n)?;
        self.remedies(&s.remedies, s.dt)?;
        self.check(&s.check, s.duration)?;
        if s.output.every == 0 {
            return Err(self.err("output.every", "must be at least 1"));
        }
        Ok(())
    }

    fn trajectory(&self, t: &TrajectorySection) -> Result<(), ConfigError> {
        match &t.path {
            PathSpec::Polynomial { x, y, z } => {
                for (axis, c) in [("x", x), ("y", y), ("z", z)] {
                    self.all_finite(&format!("trajectory.{axis}"), c)?;
                }
            }
            PathSpec::Hover { position } => self.all_finite("trajectory.position", position)?,
            PathSpec::Circle {
                center,
                radius,
                omega,
            } => {
                self.all_finite("trajectory.center", center)?;
                self.non_negative("trajectory.radius", *radius)?;
                self.finite("trajectory.omega", *omega)?;
            }
            PathSpec::Helix {
                center,
                radius,
                omega,
                climb_rate,
            } => {
                self.all_finite("trajectory.center", center)?;
                self.non_negative("trajectory.radius", *radius)?;
                self.finite("trajectory.omega", *omega)?;
                self.finite("trajectory.climb_rate", *climb_rate)?;
            }
        }
        self.finite("trajectory.yaw.initial", t.yaw.initial)?;
        self.finite("trajectory.yaw.rate", t.yaw.rate)
    }

    fn gains(&self, g: &Gains) -> Result<(), ConfigError> {
        for (k, x) in [
            ("k_h", g.k_h),
            ("k_v", g.k_v),
            ("k_m", g.k_m),
            ("k_n", g.k_n),
            ("eps1", g.eps1),
        ] {
            self.positive(&format!("gains.{k}"), x)?;
        }
        // Adaptation rates and the sign gain may be zero (adaptation off), never negative.
        for (k, x) in [
            ("lambda_h", g.lambda_h),
            ("lambda_v", g.lambda_v),
            ("lambda_theta", g.lambda_theta),
            ("lambda_m", g.lambda_m),
            ("lambda_n", g.lambda_n),
            ("lambda_phi", g.lambda_phi),
            ("eps2", g.eps2),
        ] {
            self.non_negative(&format!("gains.{k}"), x)?;
        }
        Ok(())
    }

    fn delta(&self, key: &str, d: &DeltaSection) -> Result<(), ConfigError> {
        self.positive(&format!("{key}.delta0"), d.delta0)?;
        self.non_negative(&format!("{key}.rate"), d.rate)?;
        self.non_negative(&format!("{key}.floor"), d.floor)
    }

    fn vehicle(&self, p: &VehicleParams, key: &str) -> Result<(), ConfigError> {
        self.positive(&format!("{key}.mass"), p.mass)?;
        for x in p.inertia {
            self.positive(&format!("{key}.inertia"), x)?;
        }
        self.positive(&format!("{key}.arm_length"), p.arm_length)?;
        self.positive(&format!("{key}.thrust_coefficient"), p.thrust_coefficient)?;
        self.positive(&format!("{key}.drag_coefficient"), p.drag_coefficient)?;
        self.non_negative(&format!("{key}.rotor_inertia"), p.rotor_inertia)?;
        for x in p.translational_drag {
            self.non_negative(&format!("{key}.translational_drag"), x)?;
        }
        for x in p.rotational_drag {
            self.non_negative(&format!("{key}.rotational_drag"), x)?;
        }
        self.non_negative(&format!("{key}.rotor_speed_min"), p.rotor_speed_min)?;
        self.positive(&format!("{key}.rotor_speed_max"), p.rotor_speed_max)?;
        if p.rotor_speed_min >= p.rotor_speed_max {
            return Err(self.err(
                &format!("{key}.rotor_speed_max"),
                "must be greater than rotor_speed_min",
            ));
        }
        Ok(())
    }

    fn initial(&self, init: &InitialSection, n: usize) -> Result<(), ConfigError> {
        for (key, list, required) in [
            ("initial.positions", &init.positions, true),
            ("initial.velocities", &init.velocities, false),
            ("initial.attitudes", &init.attitudes, false),
        ] {
            if (required || !list.is_empty()) && list.len() != n {
                return Err(self.err(
                    key,
                    format!("needs one entry per UAV ({n}), got {}", list.len()),
                ));
            }
            self.all_finite(key, list.as_flattened())?;
        }
        for a in &init.attitudes {
            if a[0].abs() >= std::f64::consts::FRAC_PI_2
                || a[1].abs() >= std::f64::consts::FRAC_PI_2
            {
                return Err(self.err(
                    "initial.attitudes",
                    "roll and pitch must lie in (-pi/2, pi/2)",
                ));
            }
        }
        Ok(())
    }

    fn remedies(&self, r: &Remedies, dt: f64) -> Result<(), ConfigError> {
        let opt = |key: &str, x: Option<f64>| x.map_or(Ok(()), |x| self.positive(key, x));
        opt("remedies.accel_limit", r.accel_limit)?;
        opt("remedies.min_thrust_accel", r.min_thrust_accel)?;
        if let Some(t) = r.tilt_limit_deg {
            self.positive("remedies.tilt_limit_deg", t)?;
            if t >= 90.0 {
                return Err(self.err("remedies.tilt_limit_deg", "must be below 90"));
            }
        }
        if let Some(d) = &r.attitude_delta {
            self.delta("remedies.attitude_delta", d)?;
        }
        for (section, values) in [("leakage", r.leakage), ("projection", r.projection)] {
            for (k, x) in values.entries() {
                opt(&format!("remedies.{section}.{k}"), x)?;
            }
        }
        if let Some(e) = r.leader_velocity_estimator {
            self.positive("remedies.leader_velocity_estimator.eps1", e.eps1)?;
            self.non_negative("remedies.leader_velocity_estimator.eps2", e.eps2)?;
        }
        let o = r.disturbance_observer;
        opt("remedies.disturbance_observer.position", o.position)?;
        opt(
            "remedies.disturbance_observer.position_ramp",
            o.position_ramp,
        )?;
        if o.position.is_some() && o.position_ramp.is_some() {
            return Err(self.err(
                "remedies.disturbance_observer.position_ramp",
                "replaces `position`: set one of the two",
            ));
        }
        opt("remedies.disturbance_observer.velocity", o.velocity)?;
        opt("remedies.disturbance_observer.attitude", o.attitude)?;
        if let Some(c) = r.attitude_command_filter {
            self.positive("remedies.attitude_command_filter.omega", c.omega)?;
            self.positive("remedies.attitude_command_filter.zeta", c.zeta)?;
        }
        if let Some(o) = r.leader_position_observer {
            self.positive("remedies.leader_position_observer.gain", o.gain)?;
            self.non_negative("remedies.leader_position_observer.tracking", o.tracking)?;
            // Explicit Euler of the consensus is a convex combination only for c dt <= 1.
            if o.gain * dt > 1.0 {
                return Err(self.err(
                    "remedies.leader_position_observer.gain",
                    format!("must be at most 1 / dt = {} (explicit Euler)", 1.0 / dt),
                ));
            }
        }
        Ok(())
    }

    fn check(&self, c: &CheckSection, duration: f64) -> Result<(), ConfigError> {
        self.non_negative("check.settle_time", c.settle_time)?;
        if c.settle_time >= duration {
            return Err(self.err(
                "check.settle_time",
                format!("must be before the end of the run ({duration} s)"),
            ));
        }
        self.positive("check.tolerance", c.tolerance)?;
        self.non_negative("check.growth_allowance", c.growth_allowance)?;
        self.positive("check.divergence_error", c.divergence_error)?;
        self.positive("check.divergence_tilt_deg", c.divergence_tilt_deg)
    }
}
