use serde::{Deserialize, Serialize};

use super::{ConfigError, DeltaSection, Validator};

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
    /// Distributed observer of the leader's velocity `n'`, acceleration `n''` and jerk, for the
    /// followers' feed-forward in (11) and (16); needs no bound on the leader's motion.
    /// Instead of `leader_velocity_estimator`.
    pub leader_motion_observer: Option<LeaderMotionObserver>,
    /// The same observer for the desired yaw `psi_0` and its rate, in place of the sign
    /// estimator (31): the followers' yaw reference is then smooth (the sign term of (31)
    /// makes its rate jump by `eps2` from tick to tick, which drove the yaw torque from one
    /// rotor limit to the other).
    pub yaw_observer: Option<LeaderMotionObserver>,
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
    /// With `[links]`: each neighbour's and the leader's message is advanced by its age (at most
    /// the links' longest delay) along the rates it carries, so that the law sees the sender's
    /// present state rather than a late one. Each estimate is advanced by the levels above it,
    /// never by its own consensus correction, so that no observer gains a loop through the
    /// delay. Does nothing without `[links]`.
    #[serde(default)]
    pub delay_compensation: bool,
    /// A distributed safety layer on the position loop: a pairwise control barrier function
    /// on each sensed vehicle's envelope filters the commanded acceleration `u_i` (16), which
    /// it leaves as the law made it while no envelope is near (docs/control.md, "Safety").
    pub safety_filter: Option<SafetyFilter>,
    /// With `[links]`: the failsafe of a UAV cut off from the leader. Its observers stop
    /// extrapolating the leader's motion and brake it to a hold, and when a path to the leader
    /// returns their corrections are limited in rate and the adaptive laws hold until they have
    /// caught up (docs/control.md, "A radio outage never crashes the swarm"). Does nothing
    /// without `[links]`.
    pub link_failsafe: Option<LinkFailsafe>,
}

/// The failsafe of a UAV whose freshest information of the leader is too old (its age is what
/// every message carries: how long ago it left the leader, along the freshest path).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFailsafe {
    /// Age (s) of the freshest leader information beyond which the UAV counts itself cut off;
    /// above the longest delay a message takes from the leader along the graph.
    pub hold_after: f64,
    /// Time constant (s) with which a cut-off UAV brakes its estimate of the leader's motion
    /// (velocity, acceleration, jerk and the yaw's rates) to rest: it then holds its slot about
    /// where the leader was last predicted.
    pub brake: f64,
    /// The fastest a rejoining UAV's estimate of the leader's position (m/s) or yaw (rad/s) is
    /// corrected; each rate above is limited to this over `brake` once more per level.
    pub rejoin_rate: f64,
    /// The fastest the commanded acceleration `u_i` changes (m/s^3) while the UAV is cut off or
    /// rejoining, and until the law's own command is back within reach: what the attitude loop
    /// is asked to tilt stays smooth through every change of what the UAV hears.
    pub slew: f64,
}

impl LinkFailsafe {
    /// The recommended settings (`configs/paper5-calm.toml`, which `quadswarm new` copies).
    pub const RECOMMENDED: LinkFailsafe = LinkFailsafe {
        hold_after: 2.0,
        brake: 0.5,
        rejoin_rate: 1.0,
        slew: 5.0,
    };

    /// The limit on the correction of the estimate `level` derivatives above the position
    /// (or the yaw): `rejoin_rate / brake^level`.
    pub fn rejoin_limit(&self, level: i32) -> f64 {
        self.rejoin_rate / self.brake.powi(level)
    }

    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.hold_after))?;
        v.positive(field!(self.brake))?;
        v.positive(field!(self.rejoin_rate))?;
        v.positive(field!(self.slew))
    }
}

/// The safety layer: what each vehicle senses of the others and how hard it keeps them off.
///
/// Sensing: each tick the ground station (the leader's process) sends each vehicle the
/// relative position and velocity of every vehicle within `range` of it, as of the tick before,
/// with the other's envelope (at most [`crate::messages::TRAFFIC_CAPACITY`], nearest first).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyFilter {
    /// Sensing range (m): at least the distance two vehicles closing at the swarm's highest
    /// speed need to stop at `braking` each.
    pub range: f64,
    /// The barrier's rate `gamma` (1/s): each pair's barrier `h` keeps `h' >= -gamma h`.
    pub rate: f64,
    /// The normalised separation the layer keeps (`>= 1`): room for the attitude loop's lag
    /// and the tick-old sensing.
    pub buffer: f64,
    /// The deceleration (m/s^2) each vehicle of a pair is counted on to give: the barrier
    /// lets two vehicles close only as fast as they can still stop at it.
    pub braking: f64,
    /// Sideways push, as a fraction of the braking the barrier adds, to each vehicle's right
    /// of the other: two vehicles meeting head on pass each other instead of stopping.
    pub deflection: f64,
    /// The most speed (m/s) a vehicle flies beyond the swarm's common velocity (the
    /// leader's). Unset: the speed at which two vehicles closing head on can still stop, at
    /// `braking` each, inside `range` ([`SafetyFilter::speed_within`]); a vehicle never flies
    /// faster than it can stop for what it senses.
    #[serde(default)]
    pub speed: Option<f64>,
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

/// The leader-motion and yaw observer remedies (`agent::LeaderMotionObserver`): followers
/// estimate `n'`, `n''` and the jerk `j` (or `psi_0` and its rates) by a linear consensus on
/// their neighbours' estimates, `j_i' = -c mean_j (j_i - j_j)`, `a_i' = j_i - c mean_j (a_i -
/// a_j)`, `nu_i' = a_i - c mean_j (nu_i - nu_j)`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderMotionObserver {
    /// Consensus rate `c` (1/s) of both levels; `c dt <= 1/2`.
    pub gain: f64,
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
            field!(self.mu_h),
            field!(self.mu_v),
            field!(self.theta),
            field!(self.mu_m),
            field!(self.mu_n),
            field!(self.phi),
        ]
        .map(|(key, x)| (key, *x))
    }
}

/// sigma-modification rates `x' = .. - sigma x` of the adaptive laws.
pub type Leakage = PerEstimate;
/// Projection bounds: each estimate is kept in `[-bound, bound]` (`[0, bound]` for `mu`).
pub type Projection = PerEstimate;

/// The gains of the leader-velocity estimate `nuhat_i`, built like (31): it converges when
/// `eps2 > sup |n''|` (docs/control.md).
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

impl Remedies {
    /// Every value a remedy sets is checked, the unset ones are off; `dt` is the tick (s),
    /// which bounds the leader-position observer's rate.
    pub(super) fn validate(&self, v: &Validator, dt: f64) -> Result<(), ConfigError> {
        v.positive_if_set(field!(self.accel_limit))?;
        v.positive_if_set(field!(self.min_thrust_accel))?;
        let tilt = field!(self.tilt_limit_deg);
        v.positive_if_set(tilt)?;
        if tilt.1.is_some_and(|t| t >= 90.0) {
            return Err(v.invalid(tilt.0, "must be below 90"));
        }
        section!(v, optional self.attitude_delta)?;
        section!(v, self.leakage)?;
        section!(v, self.projection)?;
        section!(v, optional self.leader_velocity_estimator)?;
        let motion = field!(self.leader_motion_observer);
        if motion.1.is_some() && self.leader_velocity_estimator.is_some() {
            return Err(v.invalid(
                motion.0,
                "replaces `leader_velocity_estimator`: set one of the two",
            ));
        }
        section!(v, optional self.leader_motion_observer, dt)?;
        section!(v, optional self.yaw_observer, dt)?;
        section!(v, self.disturbance_observer)?;
        section!(v, optional self.attitude_command_filter)?;
        section!(v, optional self.leader_position_observer, dt)?;
        section!(v, optional self.safety_filter)?;
        section!(v, optional self.link_failsafe)
    }
}

impl SafetyFilter {
    /// The recommended settings (`configs/paper5-calm.toml`, which `quadswarm new` copies):
    /// docs/control.md, "Safety", says how they were chosen.
    pub const RECOMMENDED: SafetyFilter = SafetyFilter {
        range: 10.0,
        rate: 2.0,
        buffer: 1.2,
        braking: 1.5,
        deflection: 0.5,
        speed: None,
    };

    /// The speed bound for a vehicle whose envelope's largest radius is `reach` (m): `speed`,
    /// or by default `sqrt(braking (range - 2 buffer reach))`. Two vehicles at it, closing head
    /// on at twice it, stop at `braking` each within `(2 v)^2 / (4 braking) = v^2 / braking`,
    /// which is then the sensing range less the buffer two such envelopes keep.
    pub fn speed_within(&self, reach: f64) -> f64 {
        self.speed.unwrap_or_else(|| {
            (self.braking * (self.range - 2.0 * self.buffer * reach))
                .max(0.0)
                .sqrt()
        })
    }

    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.range))?;
        v.positive(field!(self.rate))?;
        let buffer = field!(self.buffer);
        v.finite(buffer)?;
        if self.buffer < 1.0 {
            return Err(v.invalid(
                buffer.0,
                format!(
                    "must be at least 1 (envelopes touching), got {}",
                    self.buffer
                ),
            ));
        }
        v.positive(field!(self.braking))?;
        v.non_negative(field!(self.deflection))?;
        v.positive_if_set(field!(self.speed))
    }
}

impl PerEstimate {
    /// A rate or a bound, where set, is `> 0` (unset is off).
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        self.entries()
            .iter()
            .try_for_each(|(key, x)| v.positive_if_set((key, x)))
    }
}

impl EstimatorGains {
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.eps1))?;
        v.non_negative(field!(self.eps2))
    }
}

impl DisturbanceObserver {
    /// Each bandwidth, where set, is `> 0`; `position_ramp` replaces `position`.
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        let (position, ramp) = (field!(self.position), field!(self.position_ramp));
        v.positive_if_set(position)?;
        v.positive_if_set(ramp)?;
        if position.1.is_some() && ramp.1.is_some() {
            return Err(v.invalid(
                ramp.0,
                format!("replaces `{}`: set one of the two", position.0),
            ));
        }
        v.positive_if_set(field!(self.velocity))?;
        v.positive_if_set(field!(self.attitude))
    }
}

impl CommandFilter {
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.omega))?;
        v.positive(field!(self.zeta))
    }
}

/// The largest `c dt` the leader-motion and yaw observers accept.
pub const MOTION_OBSERVER_MAX_GAIN_DT: f64 = 0.5;

impl LeaderMotionObserver {
    fn validate(&self, v: &Validator, dt: f64) -> Result<(), ConfigError> {
        let gain = field!(self.gain);
        v.positive(gain)?;
        // Explicit Euler of a consensus on the mean with two chained levels: `c dt <= 1/2`
        // keeps every eigenvalue of the step in [0, 1] on any graph (bipartite ones too).
        if self.gain * dt > MOTION_OBSERVER_MAX_GAIN_DT {
            return Err(v.invalid(
                gain.0,
                format!(
                    "must be at most 1 / (2 dt) = {} (explicit Euler)",
                    MOTION_OBSERVER_MAX_GAIN_DT / dt
                ),
            ));
        }
        Ok(())
    }
}

impl LeaderPositionObserver {
    fn validate(&self, v: &Validator, dt: f64) -> Result<(), ConfigError> {
        let gain = field!(self.gain);
        v.positive(gain)?;
        v.non_negative(field!(self.tracking))?;
        // Explicit Euler of the consensus is a convex combination only for c dt <= 1.
        if self.gain * dt > 1.0 {
            return Err(v.invalid(
                gain.0,
                format!("must be at most 1 / dt = {} (explicit Euler)", 1.0 / dt),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::SafetyFilter;

    #[test]
    fn two_vehicles_head_on_at_the_default_speed_stop_within_the_sensing_range() {
        let f = SafetyFilter::RECOMMENDED;
        let reach = 0.97;
        let v = f.speed_within(reach);
        // Each closes at v and brakes at `braking` from the moment it senses the other.
        let (dt, mut gap, mut closing) = (1e-5, f.range, 2.0 * v);
        while closing > 0.0 {
            gap -= closing * dt;
            closing -= 2.0 * f.braking * dt;
        }
        let kept = 2.0 * f.buffer * reach;
        assert!(
            (gap - kept).abs() < 1e-3,
            "stopped {gap} m apart, for {kept}"
        );
        // Set, the speed is the user's.
        let set = SafetyFilter {
            speed: Some(1.25),
            ..f
        };
        assert_eq!(set.speed_within(reach), 1.25);
    }
}
