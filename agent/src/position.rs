//! The distributed adaptive formation controller of the position loop, (8)-(19).

use quadswarm::config::{AlphaDerivative, Gains, Remedies};
use quadswarm::math::smooth_sign;
use quadswarm::messages::{Reference, SharedData, Traffic};
use quadswarm::scenario::FormationPoint;
use serde::{Deserialize, Serialize};

use crate::adaptive::AdaptiveEstimate;
use crate::estimators::{
    DisturbanceObserver, LeaderMotionObserver, LeaderMotionRates, LeaderPositionObserver,
    PositionEstimate, RampDisturbanceObserver, SignConsensusEstimator,
};
use crate::failsafe::{CommandSlew, ObserverMode};
use crate::laws::AlphaArgs;
use crate::safety::{SafetyLayer, SlotMotion};

/// What the position loop of agent `i` sees at one tick.
#[derive(Debug, Clone)]
pub struct PositionInputs<'a> {
    pub h: [f64; 3],
    pub v: [f64; 3],
    /// Own formation point `F_i(t_k)` and its derivatives (a known function of time).
    pub formation: FormationPoint,
    /// Neighbours' shared data, in the order of the graph's sorted neighbour list.
    pub neighbours: &'a [SharedData],
    /// The leader's reference, present iff `d_i > 0`.
    pub leader: Option<&'a Reference>,
    pub delta: f64,
    pub delta_dot: f64,
    /// What the vehicle senses of the others (only with the safety layer).
    pub traffic: Option<&'a Traffic>,
    /// What the leader observers take; without the link failsafe the same as above.
    pub observed: Observed<'a>,
    /// The adaptive laws hold this tick (the link failsafe, while cut off or rejoining).
    pub hold_adaptation: bool,
    /// The slew limit on `u_i` (the link failsafe).
    pub slew: CommandSlew,
}

/// What the leader observers take in one tick, and how (the link failsafe's mode).
#[derive(Debug, Clone, Copy)]
pub struct Observed<'a> {
    pub neighbours: &'a [SharedData],
    pub leader: Option<&'a Reference>,
    pub mode: ObserverMode,
}

/// Per-axis output of the position loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionOutput {
    /// Commanded acceleration `u_i` after any limit.
    pub u: [f64; 3],
    pub chi: [f64; 3],
    pub eta: [f64; 3],
    /// A leader observer's correction was limited (the link failsafe, while rejoining).
    pub observers_limited: bool,
}

/// `FormationController` of agent `i`: virtual control (11), control law (16), adaptive laws
/// (13), (19), plus the remedies that act on the position loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FormationController {
    gains: Gains,
    remedies: Remedies,
    d_i: f64,
    gravity: f64,
    pub mu_h: [AdaptiveEstimate; 3],
    pub mu_v: [AdaptiveEstimate; 3],
    pub theta_hat: [AdaptiveEstimate; 3],
    /// Remedy: distributed estimate of the leader's velocity `n'` (built like (31)).
    pub leader_velocity: Option<[SignConsensusEstimator; 3]>,
    /// Remedy: distributed observer of the leader's `n'`, `n''` and `n'''` (instead of the above).
    pub leader_motion: Option<LeaderMotionObserver>,
    position_observer: Option<DisturbanceObserver>,
    /// Remedy: the ramp observer of `w_h`, whose rate enters `d alpha/dt`.
    position_ramp_observer: Option<RampDisturbanceObserver>,
    velocity_observer: Option<DisturbanceObserver>,
    /// Remedy: distributed estimate of the leader's position `n`, tracked in `chi`.
    leader_position: Option<LeaderPositionObserver>,
    /// `1 / (|N_i| + d_i)` with the normalised-consensus remedy, else 1.
    consensus_scale: f64,
    /// Weight of `h_i - F_i - n_hat_i` in `chi` (the leader-position observer remedy), else 0.
    tracking: f64,
    /// Remedy: the safety layer on `u_i`, after the command limits.
    safety: Option<SafetyLayer>,
    /// The neighbours' leader-position estimates, kept to avoid an allocation per tick. Not in
    /// a snapshot: cleared before every use, so a restored empty one computes the same.
    #[serde(skip)]
    n_hat_buf: Vec<[f64; 3]>,
    /// `(h_j, F_j)` of the axis being computed, kept to avoid an allocation per tick. Not in a
    /// snapshot: cleared before every use, so a restored empty one computes the same.
    #[serde(skip)]
    neighbour_buf: Vec<(f64, f64)>,
    /// The link failsafe's slew limit: the last command, and the limit while it still binds.
    previous_u: Option<[f64; 3]>,
    slewing: Option<f64>,
}

impl FormationController {
    pub fn new(
        gains: &Gains,
        remedies: &Remedies,
        d_i: f64,
        neighbours: usize,
        gravity: f64,
    ) -> Self {
        let (lk, pj) = (remedies.leakage, remedies.projection);
        Self {
            leader_position: remedies
                .leader_position_observer
                .map(|o| LeaderPositionObserver::new(o.gain)),
            consensus_scale: if remedies.normalised_consensus {
                1.0 / (neighbours as f64 + d_i)
            } else {
                1.0
            },
            tracking: remedies
                .leader_position_observer
                .map_or(0.0, |o| o.tracking),
            n_hat_buf: Vec::new(),
            safety: None,
            gains: gains.clone(),
            remedies: remedies.clone(),
            d_i,
            gravity,
            mu_h: [AdaptiveEstimate::new(gains.lambda_h, lk.mu_h, pj.mu_h, true); 3],
            mu_v: [AdaptiveEstimate::new(gains.lambda_v, lk.mu_v, pj.mu_v, true); 3],
            theta_hat: [AdaptiveEstimate::new(gains.lambda_theta, lk.theta, pj.theta, false); 3],
            leader_velocity: remedies
                .leader_velocity_estimator
                .map(|e| [SignConsensusEstimator::new(0.0, e.eps1, e.eps2); 3]),
            leader_motion: remedies
                .leader_motion_observer
                .map(|o| LeaderMotionObserver::new(o.gain)),
            position_ramp_observer: remedies
                .disturbance_observer
                .position_ramp
                .map(RampDisturbanceObserver::new),
            position_observer: remedies
                .disturbance_observer
                .position
                .map(DisturbanceObserver::new),
            velocity_observer: remedies
                .disturbance_observer
                .velocity
                .map(DisturbanceObserver::new),
            neighbour_buf: Vec::new(),
            previous_u: None,
            slewing: None,
        }
    }

    /// This agent's estimate of the leader's velocity, shared with its neighbours.
    pub fn leader_velocity_estimate(&self) -> [f64; 3] {
        match (&self.leader_motion, &self.leader_velocity) {
            (Some(o), _) => o.velocity,
            (None, Some(e)) => e.map(|x| x.value),
            (None, None) => [0.0; 3],
        }
    }

    /// This agent's estimates of the leader's acceleration and jerk (zero without the
    /// leader-motion observer), shared with its neighbours.
    pub fn leader_acceleration_estimate(&self) -> ([f64; 3], [f64; 3]) {
        self.leader_motion
            .map_or(([0.0; 3], [0.0; 3]), |o| (o.acceleration, o.jerk))
    }

    /// Remedy: this tick's rates of the leader-motion observer.
    fn observe_leader_motion(
        &mut self,
        inp: &PositionInputs,
        dt: f64,
    ) -> Option<(LeaderMotionRates, bool)> {
        let observer = self.leader_motion.as_mut()?;
        let seen = &inp.observed;
        let leader = seen.leader.map(|r| (r.n_dot, r.n_ddot));
        let neighbours = seen.neighbours.iter().map(|s| {
            (
                s.leader_velocity_estimate,
                s.leader_acceleration_estimate,
                s.leader_jerk_estimate,
            )
        });
        Some(observer.estimate_in(seen.mode.from_level(1), leader, neighbours, dt))
    }

    /// This agent's estimate of `w_h` from the ramp observer (zero without it), shared with its
    /// neighbours for their `d alpha/dt`.
    pub fn position_disturbance_estimate(&self) -> [f64; 3] {
        self.position_ramp_observer.map_or([0.0; 3], |o| o.w_hat())
    }

    /// This agent's estimate of the leader's position, shared with its neighbours; `start` is
    /// the agent's `h_i - F_i`, the estimate before the first tick.
    pub fn leader_position_estimate(&self, start: [f64; 3]) -> [f64; 3] {
        self.leader_position.map_or([0.0; 3], |o| o.value(start))
    }

    /// Remedy: this tick's estimate of `n` and its rate (the leader's own `n` where it is seen).
    fn observe_leader_position(
        &mut self,
        inp: &PositionInputs,
    ) -> Option<(PositionEstimate, bool)> {
        let nu = self.leader_velocity_estimate();
        let observer = self.leader_position.as_mut()?;
        let seen = &inp.observed;
        let mut shared = std::mem::take(&mut self.n_hat_buf);
        shared.clear();
        shared.extend(seen.neighbours.iter().map(|s| s.leader_position_estimate));
        let start = std::array::from_fn(|l| inp.h[l] - inp.formation.f[l]);
        let leader = seen.leader.map(|r| (r.n, r.n_dot));
        let estimate = observer.estimate_in(seen.mode, start, leader, &shared, nu);
        self.n_hat_buf = shared;
        Some(estimate)
    }

    /// With the safety layer on the command (`remedies.safety_filter`).
    pub fn with_safety(mut self, layer: Option<SafetyLayer>) -> Self {
        self.safety = layer;
        self
    }

    /// Computes `u_i` for this tick, then advances every state of the loop by one Euler step.
    pub fn step(&mut self, inp: &PositionInputs, dt: f64) -> PositionOutput {
        let motion = self.observe_leader_motion(inp, dt);
        let n_hat = self.observe_leader_position(inp);
        let mut out = PositionOutput {
            observers_limited: motion.is_some_and(|(_, hit)| hit)
                || n_hat.is_some_and(|(_, hit)| hit),
            ..Default::default()
        };
        let motion = motion.map(|(rates, _)| rates);
        let n_hat = n_hat.map(|(estimate, _)| estimate);
        let g = &self.gains;
        let w_h_ramp = self.position_ramp_observer.map(|o| o.estimate(inp.h));
        let w_h = match (&self.position_observer, w_h_ramp) {
            (Some(o), _) => Some(o.estimate(inp.h)),
            (None, Some((w, _))) => Some(w),
            (None, None) => None,
        };
        let w_v = self.velocity_observer.as_ref().map(|o| o.estimate(inp.v));
        let mut derivs = [[0.0; 3]; 4]; // mu_h', mu_v', Theta', nu_hat'
        let mut u_raw = [0.0; 3];
        let mut nb = std::mem::take(&mut self.neighbour_buf);
        for l in 0..3 {
            nb.clear();
            nb.extend(
                inp.neighbours
                    .iter()
                    .map(|s| (s.position[l], s.formation[l])),
            );
            // Remedy: the leader-velocity estimator's derivative; it also feeds a follower's
            // velocity feed-forward.
            let nu_dot = self.leader_velocity.as_ref().map(|est| {
                est[l].derivative(
                    inp.neighbours.iter().map(|s| s.leader_velocity_estimate[l]),
                    inp.leader.map(|r| r.n_dot[l]),
                )
            });
            derivs[3][l] = nu_dot.unwrap_or(0.0);
            // The velocity feed-forward of (11) and its known time derivative.
            let (leader_velocity, leader_velocity_dot) =
                match (inp.leader, &self.leader_velocity, nu_dot) {
                    (Some(r), _, _) => (self.d_i * r.n_dot[l], self.d_i * r.n_ddot[l]),
                    (None, Some(est), Some(d)) => (est[l].value, d),
                    (None, _, _) => match (&self.leader_motion, &motion) {
                        (Some(o), Some(rates)) => (o.velocity[l], rates.velocity[l]),
                        _ => (0.0, 0.0),
                    },
                };
            let args = AlphaArgs {
                h_i: inp.h[l],
                f_i: inp.formation.f[l],
                f_i_dot: inp.formation.f_dot[l],
                neighbours: &nb,
                // A leader link that delivered nothing this tick (`[links]`) adds no term.
                d_i: if inp.leader.is_some() { self.d_i } else { 0.0 },
                n: inp.leader.map_or(0.0, |r| r.n[l]),
                leader_velocity,
                k_h: g.k_h,
                mu_h: self.mu_h[l].value,
                delta: inp.delta,
                consensus_scale: self.consensus_scale,
                tracking: self.tracking,
                n_hat: n_hat.map_or(0.0, |(x, _)| x[l]),
            };
            let chi = args.chi();
            // Remedy: the position observer's estimate of w_h shifts the velocity target, since
            // h' = v + w_h.
            let alpha = args.alpha() - w_h.map_or(0.0, |w| w[l]);
            let eta = inp.v[l] - alpha;
            let p = args.partials();
            let mu_h_dot = if inp.hold_adaptation {
                0.0
            } else {
                self.mu_h[l].derivative(chi * chi / (chi * chi + inp.delta * inp.delta).sqrt())
            };

            // d(alpha)/dt along every known signal (docs/model.md §3.4).
            let n_dot = inp.leader.map_or(0.0, |r| r.n_dot[l]);
            let mut alpha_dot = p.h_i * inp.v[l]
                + inp
                    .neighbours
                    .iter()
                    .map(|s| p.h_j * s.velocity[l])
                    .sum::<f64>()
                + p.delta * inp.delta_dot
                + p.mu_h * mu_h_dot
                + p.n * n_dot
                + p.leader_velocity * leader_velocity_dot;
            if let Some((_, rate)) = n_hat {
                alpha_dot += p.n_hat * rate[l];
            }
            // Remedy: with the ramp observer, h' = v + w_h is known as v + w_h_hat (own and the
            // neighbours' shared estimates), and alpha's -w_h_hat has a known rate too.
            if let Some((w, rate)) = w_h_ramp {
                alpha_dot += p.h_i * w[l]
                    + inp
                        .neighbours
                        .iter()
                        .map(|s| p.h_j * s.position_disturbance_estimate[l])
                        .sum::<f64>()
                    - rate[l];
            }
            if g.alpha_derivative == AlphaDerivative::Full {
                alpha_dot += p.f_i * inp.formation.f_dot[l]
                    + inp
                        .neighbours
                        .iter()
                        .map(|s| p.f_j * s.formation_dot[l])
                        .sum::<f64>()
                    + p.f_i_dot * inp.formation.f_ddot[l];
            }

            // Robust weight varpi (squares, docs/model.md §9.6).
            let varpi = 1.0 + p.h_i * p.h_i + p.h_j * p.h_j * inp.neighbours.len() as f64;
            let ev = eta * varpi;
            let robust = smooth_sign(ev, inp.delta) * varpi;
            // (16).
            u_raw[l] = -g.k_v * eta - self.theta_hat[l].value * inp.v[l] + alpha_dot
                - robust * self.mu_v[l].value
                - chi
                - w_v.map_or(0.0, |w| w[l]);
            derivs[0][l] = mu_h_dot;
            derivs[1][l] =
                self.mu_v[l].derivative(ev * ev / (ev * ev + inp.delta * inp.delta).sqrt());
            let theta_regressor = if self.remedies.normalised_adaptation {
                inp.v[l] * eta / (1.0 + inp.v[l] * inp.v[l])
            } else {
                inp.v[l] * eta
            };
            derivs[2][l] = self.theta_hat[l].derivative(theta_regressor);
            out.chi[l] = chi;
            out.eta[l] = eta;
        }
        self.neighbour_buf = nb;
        if inp.hold_adaptation {
            for d in &mut derivs[..3] {
                *d = [0.0; 3];
            }
        }
        out.u = self.slew(self.limit(u_raw), inp.slew, dt);
        // The observers below see the command the vehicle flies, so that they do not take an
        // avoidance manoeuvre for a disturbance to cancel.
        if let (Some(slot), Some(traffic)) = (self.slot_motion(inp), inp.traffic)
            && let Some(layer) = self.safety.as_mut()
        {
            let law = out.u;
            out.u = layer.filter(out.u, inp.v, slot, traffic);
            // While the layer overrides the law, the errors it leaves are the layer's, not an
            // uncertainty to adapt to: the robust gains and `Thetahat` hold (conditional
            // integration), or they wind up in every avoidance and chatter long after.
            if out.u != law {
                for d in &mut derivs[..3] {
                    *d = [0.0; 3];
                }
            }
        }

        // Explicit Euler on every state of this loop (docs/model.md §9.1).
        if let (Some(o), Some(w)) = (self.position_observer.as_mut(), w_h) {
            o.euler_step(inp.h, inp.v, w, dt);
        }
        if let Some(o) = self.position_ramp_observer.as_mut() {
            o.euler_step(inp.h, inp.v, dt);
        }
        if let (Some(o), Some(rates)) = (self.leader_motion.as_mut(), &motion) {
            o.euler_step(rates, dt);
        }
        if let (Some(o), Some((_, rate))) = (self.leader_position.as_mut(), n_hat) {
            o.euler_step(rate, dt);
        }
        if let (Some(o), Some(w)) = (self.velocity_observer.as_mut(), w_v) {
            let known = std::array::from_fn(|l| out.u[l] + self.theta_hat[l].value * inp.v[l]);
            o.euler_step(inp.v, known, w, dt);
        }
        for l in 0..3 {
            self.mu_h[l].euler_step(derivs[0][l], dt);
            self.mu_v[l].euler_step(derivs[1][l], dt);
            self.theta_hat[l].euler_step(derivs[2][l], dt);
            if let Some(est) = self.leader_velocity.as_mut() {
                est[l].euler_step(derivs[3][l], dt);
            }
        }
        out
    }

    /// The motion of the vehicle's slot `n + F_i` (the leader's as seen, or as estimated, plus
    /// the formation's), which the safety layer leaves to the law; `None` without the layer.
    /// Two vehicles flying their slots are not closing, and a rotating formation moves and turns
    /// its slots apart from the leader. (Less the law's estimates of drag and disturbance, `u`
    /// would be the acceleration flown, `v' = u + Theta v + w_v` (2); but in a transient the
    /// disturbance observer takes the attitude loop's lag for a disturbance of up to 3 m/s^2,
    /// and with it the layer let 7 of 40 swarms collide on the tuning seed against 2.)
    fn slot_motion(&self, inp: &PositionInputs<'_>) -> Option<SlotMotion> {
        self.safety.as_ref()?;
        let leader = match inp.leader {
            Some(r) => SlotMotion {
                velocity: r.n_dot,
                acceleration: r.n_ddot,
            },
            None => match (&self.leader_motion, &self.leader_velocity) {
                (Some(o), _) => SlotMotion {
                    velocity: o.velocity,
                    acceleration: o.acceleration,
                },
                (None, Some(est)) => SlotMotion {
                    velocity: est.each_ref().map(|e| e.value),
                    acceleration: [0.0; 3],
                },
                (None, None) => SlotMotion::default(),
            },
        };
        let f = &inp.formation;
        Some(SlotMotion {
            velocity: std::array::from_fn(|l| leader.velocity[l] + f.f_dot[l]),
            acceleration: std::array::from_fn(|l| leader.acceleration[l] + f.f_ddot[l]),
        })
    }

    /// The link failsafe's slew limit on the command: while it acts, and after until the law's
    /// own command is within one tick's step.
    fn slew(&mut self, u: [f64; 3], slew: CommandSlew, dt: f64) -> [f64; 3] {
        let rate = match slew {
            CommandSlew::Off => return u,
            CommandSlew::Track => self.slewing,
            CommandSlew::Limit(rate) => Some(rate),
        };
        let out = match (rate, self.previous_u) {
            (Some(rate), Some(p)) => {
                let step = rate * dt;
                let out: [f64; 3] =
                    std::array::from_fn(|l| p[l] + (u[l] - p[l]).clamp(-step, step));
                let binding = out != u;
                self.slewing = (binding || slew != CommandSlew::Track).then_some(rate);
                out
            }
            _ => {
                self.slewing = None;
                u
            }
        };
        self.previous_u = Some(out);
        out
    }

    /// The command-limit remedies, in the order: per-axis clip, minimum thrust, tilt.
    fn limit(&self, mut u: [f64; 3]) -> [f64; 3] {
        let r = &self.remedies;
        if let Some(a) = r.accel_limit {
            u = u.map(|x| x.clamp(-a, a));
        }
        if let Some(min) = r.min_thrust_accel {
            u[2] = u[2].max(min - self.gravity);
        }
        if let Some(tilt) = r.tilt_limit_deg {
            let vertical = u[2] + self.gravity;
            let max_h = tilt.to_radians().tan() * vertical.max(0.0);
            let h = (u[0] * u[0] + u[1] * u[1]).sqrt();
            if h > max_h {
                let s = max_h / h;
                u[0] *= s;
                u[1] *= s;
            }
        }
        u
    }
}
