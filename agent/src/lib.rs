//! The agent: the distributed controller of one UAV, as pure logic with no IPC.
//!
//! [`Agent`] combines the position loop ([`FormationController`], (8)-(19)), Remark 1 (22),
//! the distributed yaw estimator (31) and the attitude loop ([`AttitudeController`],
//! (32)-(43)). It sees only what the paper allows: its own vehicle's measured state, its
//! neighbours' shared data and, only if `d_i > 0`, the leader's reference. It never reads the
//! vehicle's parameters; [`AgentConfig::from_scenario`] is the one place that decides what an
//! agent knows of the scenario.

mod adaptive;
mod attitude;
mod estimators;
pub mod failsafe;
pub mod laws;
pub mod links;
mod position;
pub mod remark1;
pub mod safety;

pub use adaptive::AdaptiveEstimate;
pub use attitude::{AttitudeController, AttitudeInputs, AttitudeOutput};
pub use estimators::{
    CommandFilter, DisturbanceObserver, LeaderMotionObserver, LeaderMotionRates,
    LeaderPositionObserver, MotionEstimate, RampDisturbanceObserver, SignConsensusEstimator,
};
pub use position::{FormationController, Observed, PositionInputs, PositionOutput};

use quadswarm::Scenario;
use quadswarm::config::{Gains, Remedies};
use quadswarm::messages::{
    Command, ControllerTelemetry, PlantState, Reference, SharedData, Traffic,
};
use quadswarm::scenario::{DeltaSchedule, Formation};

/// Everything agent `i` knows about the scenario: no vehicle parameter is in here.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AgentConfig {
    /// 0-based index; the paper's id is `index + 1`.
    pub index: usize,
    pub dt: f64,
    pub gravity: f64,
    /// Sorted 0-based neighbour indices.
    pub neighbours: Vec<usize>,
    pub d_i: f64,
    pub gains: Gains,
    pub remedies: Remedies,
    pub delta: DeltaSchedule,
    pub attitude_delta: DeltaSchedule,
    pub formation: Formation,
    /// The link models of `[links]` (`None`: every message arrives at its own tick).
    pub links: Option<quadswarm::links::LinkModels>,
    /// Its own collision envelope radii (m), which the safety layer keeps off the others'.
    pub envelope: [f64; 3],
}

impl AgentConfig {
    pub fn from_scenario(s: &Scenario, index: usize) -> Self {
        let spec = &s.spec;
        let delta = DeltaSchedule::new(&spec.delta);
        Self {
            index,
            dt: spec.dt,
            gravity: spec.gravity,
            neighbours: s.graph.neighbours(index).to_vec(),
            d_i: s.graph.leader_gain(index),
            gains: spec.gains.clone(),
            remedies: spec.remedies.clone(),
            delta,
            attitude_delta: spec
                .remedies
                .attitude_delta
                .as_ref()
                .map_or(delta, DeltaSchedule::new),
            formation: Formation::new(&spec.formation, s.uavs()),
            links: s.link_models(),
            envelope: s.envelopes[index],
        }
    }

    pub fn uav_id(&self) -> u32 {
        self.index as u32 + 1
    }
}

/// The inputs of one controller tick: exactly the information the paper allows.
#[derive(Debug, Clone, Copy)]
pub struct AgentInputs<'a> {
    /// The agent's own vehicle state at this tick.
    pub own: &'a PlantState,
    /// Neighbours' shared data for this tick, in the order of [`AgentConfig::neighbours`].
    pub neighbours: &'a [SharedData],
    /// The leader's reference for this tick: `Some` iff `d_i > 0`.
    pub leader: Option<&'a Reference>,
    /// What the vehicle senses of the others this tick: `Some` iff the safety layer is on.
    pub traffic: Option<&'a Traffic>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    #[error("agent {uav}: input of tick {got} at tick {expected}")]
    WrongTick { uav: u32, expected: u64, got: u64 },
    #[error("agent {uav}: expected shared data of UAVs {expected:?}, got {got:?}")]
    WrongNeighbours {
        uav: u32,
        expected: Vec<u32>,
        got: Vec<u32>,
    },
    #[error("agent {uav}: the leader's reference is required iff d_i > 0 (d_i = {d_i})")]
    LeaderMismatch { uav: u32, d_i: f64 },
    #[error("agent {uav}: got the state of UAV {got}")]
    WrongVehicle { uav: u32, got: u32 },
    #[error("agent {uav}: the traffic it senses is required iff the safety layer is on")]
    TrafficMismatch { uav: u32 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentOutput {
    pub command: Command,
    pub telemetry: ControllerTelemetry,
}

/// The controller of one UAV.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Agent {
    cfg: AgentConfig,
    position: FormationController,
    attitude: AttitudeController,
    yaw: SignConsensusEstimator,
    /// Remedy: the yaw observer, in place of `yaw` (31).
    yaw_observer: Option<LeaderMotionObserver<1>>,
    tick: u64,
    /// With `[links]`: what the links deliver of each tick's messages.
    links: Option<links::LinkReceiver>,
    /// The neighbours' messages the links delivered this tick (kept: no allocation a tick).
    #[serde(skip)]
    delivered: Vec<SharedData>,
    /// With `[links]` and the remedy: the link failsafe.
    failsafe: Option<failsafe::LinkFailsafeState>,
    /// Of `delivered`, those the observers and those (8) take this tick (kept, as above).
    #[serde(skip)]
    observed: Vec<SharedData>,
    #[serde(skip)]
    related: Vec<SharedData>,
}

impl Agent {
    pub fn new(cfg: AgentConfig) -> Self {
        Self {
            position: FormationController::new(
                &cfg.gains,
                &cfg.remedies,
                cfg.d_i,
                cfg.neighbours.len(),
                cfg.gravity,
            )
            .with_safety(cfg.remedies.safety_filter.map(|f| {
                safety::SafetyLayer::new(f, cfg.envelope, cfg.dt, cfg.remedies.accel_limit)
                    .about_measured_motion(
                        cfg.remedies.link_failsafe.is_some() && cfg.links.is_some(),
                    )
            })),
            attitude: AttitudeController::new(&cfg.gains, &cfg.remedies),
            yaw: SignConsensusEstimator::new(0.0, cfg.gains.eps1, cfg.gains.eps2),
            yaw_observer: cfg
                .remedies
                .yaw_observer
                .map(|o| LeaderMotionObserver::new(o.gain)),
            links: cfg.links.clone().map(|m| {
                let advance = cfg.remedies.delay_compensation.then_some(cfg.dt);
                links::LinkReceiver::new(m, cfg.index, cfg.neighbours.clone(), advance)
            }),
            delivered: Vec::new(),
            failsafe: cfg
                .remedies
                .link_failsafe
                .filter(|_| cfg.links.is_some())
                .map(|f| failsafe::LinkFailsafeState::new(f, cfg.dt)),
            observed: Vec::new(),
            related: Vec::new(),
            cfg,
            tick: 0,
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Fault injection (tests of the runtimes' NaN detection): the adaptive estimate
    /// `theta_hat` of (13) becomes NaN.
    pub fn inject_nan(&mut self) {
        self.position.theta_hat[0].value = f64::NAN;
    }

    /// What this agent shares with its neighbours at the current tick (docs/model.md §9.1).
    /// What the agent's links have delivered so far (`None` without `[links]`).
    pub fn link_receiver(&self) -> Option<&links::LinkReceiver> {
        self.links.as_ref()
    }

    pub fn shared_data(&self, own: &PlantState) -> SharedData {
        let t = self.tick as f64 * self.cfg.dt;
        let fp = self.cfg.formation.at(self.cfg.index, t);
        let (accel, jerk) = self.position.leader_acceleration_estimate();
        let (leader_age, catching_up) = self.failsafe.as_ref().map_or((0, false), |f| f.shared());
        SharedData {
            tick: self.tick,
            uav: self.cfg.uav_id(),
            _pad: 0,
            position: own.position,
            velocity: own.velocity,
            formation: fp.f,
            formation_dot: fp.f_dot,
            yaw_estimate: self.yaw_estimate(),
            yaw_rate_estimate: self.yaw_observer.map_or(0.0, |o| o.acceleration[0]),
            yaw_acceleration_estimate: self.yaw_observer.map_or(0.0, |o| o.jerk[0]),
            leader_velocity_estimate: self.position.leader_velocity_estimate(),
            leader_acceleration_estimate: accel,
            leader_jerk_estimate: jerk,
            leader_position_estimate: self
                .position
                .leader_position_estimate(std::array::from_fn(|l| own.position[l] - fp.f[l])),
            position_disturbance_estimate: self.position.position_disturbance_estimate(),
            leader_age,
            catching_up: u64::from(catching_up),
            sent_ns: 0,
        }
    }

    /// `psi_i0`: the estimate of (31), or the yaw observer's.
    fn yaw_estimate(&self) -> f64 {
        self.yaw_observer.map_or(self.yaw.value, |o| o.velocity[0])
    }

    fn check(&self, inp: &AgentInputs) -> Result<(), AgentError> {
        let uav = self.cfg.uav_id();
        let wrong_tick = |got| AgentError::WrongTick {
            uav,
            expected: self.tick,
            got,
        };
        if inp.own.uav != uav {
            return Err(AgentError::WrongVehicle {
                uav,
                got: inp.own.uav,
            });
        }
        if inp.own.tick != self.tick {
            return Err(wrong_tick(inp.own.tick));
        }
        let expected = self.cfg.neighbours.iter().map(|&j| j as u32 + 1);
        let got = inp.neighbours.iter().map(|s| s.uav);
        if !expected.clone().eq(got.clone()) {
            return Err(AgentError::WrongNeighbours {
                uav,
                expected: expected.collect(),
                got: got.collect(),
            });
        }
        if let Some(s) = inp.neighbours.iter().find(|s| s.tick != self.tick) {
            return Err(wrong_tick(s.tick));
        }
        match inp.leader {
            Some(r) if r.tick != self.tick => return Err(wrong_tick(r.tick)),
            Some(_) if self.cfg.d_i > 0.0 => {}
            None if self.cfg.d_i == 0.0 => {}
            _ => {
                return Err(AgentError::LeaderMismatch {
                    uav,
                    d_i: self.cfg.d_i,
                });
            }
        }
        match inp.traffic {
            Some(t) if t.tick != self.tick => return Err(wrong_tick(t.tick)),
            Some(t) if t.uav != uav => {
                return Err(AgentError::WrongVehicle { uav, got: t.uav });
            }
            Some(_) if self.cfg.remedies.safety_filter.is_some() => {}
            None if self.cfg.remedies.safety_filter.is_none() => {}
            _ => return Err(AgentError::TrafficMismatch { uav }),
        }
        Ok(())
    }

    /// One controller tick: computes `(U_s, U_p, U_q, U_r)` from this tick's inputs, then
    /// advances every controller state by one explicit-Euler step. With `[links]` the law
    /// sees what the links delivered of them (late, or without a neighbour or the leader).
    pub fn step(&mut self, inp: &AgentInputs) -> Result<AgentOutput, AgentError> {
        self.check(inp)?;
        let Some(mut rx) = self.links.take() else {
            return Ok(self.law_as_received(inp));
        };
        let mut delivered = std::mem::take(&mut self.delivered);
        let leader = rx.deliver(self.tick, inp, &mut delivered);
        let out = match self.failsafe.as_mut() {
            None => self.law_as_received(&AgentInputs {
                own: inp.own,
                neighbours: &delivered,
                leader: leader.as_ref(),
                traffic: inp.traffic,
            }),
            Some(fs) => {
                let k = self.tick;
                fs.update(k, leader.as_ref(), &delivered);
                let mut observed = std::mem::take(&mut self.observed);
                let mut related = std::mem::take(&mut self.related);
                fs.observed(k, &delivered, &mut observed);
                fs.heard(leader.is_some() || !observed.is_empty());
                related.clear();
                related.extend(delivered.iter().filter(|m| fs.relates_to(m, k)));
                let (mode, hold, slew) = (fs.observer_mode(), fs.holds_adaptation(), fs.slew());
                let law_leader = leader.as_ref().filter(|_| fs.uses_leader());
                // Caught up means caught up with the settled swarm: agreeing with a neighbour
                // that is itself catching up says nothing.
                let settled_source =
                    leader.is_some() || observed.iter().any(|m| m.catching_up == 0);
                let seen = Observed {
                    neighbours: &observed,
                    leader: leader.as_ref(),
                    mode,
                };
                let law_inputs = AgentInputs {
                    own: inp.own,
                    neighbours: &related,
                    leader: law_leader,
                    traffic: inp.traffic,
                };
                let (out, limited) = self.law(&law_inputs, seen, hold, slew);
                if let Some(fs) = self.failsafe.as_mut()
                    && settled_source
                {
                    fs.corrections_limited(limited);
                }
                self.observed = observed;
                self.related = related;
                out
            }
        };
        self.delivered = delivered;
        self.links = Some(rx);
        Ok(out)
    }

    /// The law of one tick without the link failsafe: the observers take what the law takes.
    fn law_as_received(&mut self, inp: &AgentInputs) -> AgentOutput {
        let observed = Observed {
            neighbours: inp.neighbours,
            leader: inp.leader,
            mode: failsafe::ObserverMode::TRACK,
        };
        self.law(inp, observed, false, failsafe::CommandSlew::Off).0
    }

    /// The law of one tick on what the agent received: `inp` for the law, `observed` for the
    /// leader observers, `hold_adaptation` for the adaptive laws (the link failsafe). Also says
    /// whether an observer's correction was limited.
    fn law(
        &mut self,
        inp: &AgentInputs,
        observed: Observed,
        hold_adaptation: bool,
        slew: failsafe::CommandSlew,
    ) -> (AgentOutput, bool) {
        let cfg = &self.cfg;
        let dt = cfg.dt;
        let t = self.tick as f64 * dt;
        let (delta, delta_dot) = cfg.delta.at(t);
        let (att_delta, att_delta_dot) = cfg.attitude_delta.at(t);
        let formation = cfg.formation.at(cfg.index, t);

        let pos = self.position.step(
            &PositionInputs {
                h: inp.own.position,
                v: inp.own.velocity,
                formation,
                neighbours: inp.neighbours,
                leader: inp.leader,
                delta,
                delta_dot,
                traffic: inp.traffic,
                observed,
                hold_adaptation,
                slew,
            },
            dt,
        );

        // Distributed yaw estimate (31), or the yaw observer; Remark 1 uses this tick's value.
        let psi_i0 = self.yaw_estimate();
        let yaw_rates = self.yaw_observer.as_mut().map(|o| {
            o.estimate_in(
                observed.mode,
                observed.leader.map(|r| ([r.psi0], [r.psi0_dot])),
                observed.neighbours.iter().map(|s| {
                    (
                        [s.yaw_estimate],
                        [s.yaw_rate_estimate],
                        [s.yaw_acceleration_estimate],
                    )
                }),
                dt,
            )
        });
        let yaw_limited = yaw_rates.is_some_and(|(_, hit)| hit);
        let yaw_rates = yaw_rates.map(|(rates, _)| rates);
        let yaw_dot = match yaw_rates {
            Some(_) => 0.0,
            None => self.yaw.derivative(
                inp.neighbours.iter().map(|s| s.yaw_estimate),
                inp.leader.map(|r| r.psi0),
            ),
        };
        let remark1_yaw = if cfg.remedies.remark1_measured_yaw {
            inp.own.attitude[2]
        } else {
            psi_i0
        };
        let (phi0, theta0, thrust) =
            remark1::desired_attitude_and_thrust(pos.u, remark1_yaw, cfg.gravity);

        let att = self.attitude.step(
            &AttitudeInputs {
                m: inp.own.attitude,
                n: inp.own.body_rates,
                rotor_imbalance: inp.own.rotor_imbalance(),
                reference: [phi0, theta0, psi_i0],
                delta: att_delta,
                delta_dot: att_delta_dot,
                hold_adaptation,
            },
            dt,
        );
        match (self.yaw_observer.as_mut(), &yaw_rates) {
            (Some(o), Some(rates)) => o.euler_step(rates, dt),
            _ => self.yaw.euler_step(yaw_dot, dt),
        }

        let uav = cfg.uav_id();
        let command = Command {
            tick: self.tick,
            uav,
            _pad: 0,
            thrust,
            torque: att.torque,
            sent_ns: 0,
        };
        let p = &self.position;
        let a = &self.attitude;
        let mut phi_hat = [0.0; 8];
        for (slot, e) in phi_hat.iter_mut().zip(a.phi_hat_values()) {
            *slot = e;
        }
        let telemetry = ControllerTelemetry {
            tick: self.tick,
            uav,
            _pad: 0,
            chi: pos.chi,
            eta: pos.eta,
            accel_command: pos.u,
            attitude_reference: att.reference,
            eps: att.eps,
            rho: att.rho,
            mu_h: p.mu_h.map(|e| e.value),
            mu_v: p.mu_v.map(|e| e.value),
            theta_hat: p.theta_hat.map(|e| e.value),
            mu_m: a.mu_m.map(|e| e.value),
            mu_n: a.mu_n.map(|e| e.value),
            phi_hat,
            sent_ns: 0,
        };
        self.tick += 1;
        (
            AgentOutput { command, telemetry },
            pos.observers_limited || yaw_limited,
        )
    }
}
