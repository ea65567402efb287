//! The convergence verdict and divergence detection, fed one [`SwarmFrame`] per tick.

use quadswarm::Scenario;
use quadswarm::config::{LinkFailsafe, OnCollision};
use quadswarm::math::{formation_error, norm3};
use quadswarm::safety::separation;
use quadswarm::scenario::{Feasibility, Formation};
use serde::Serialize;

use crate::frame::SwarmFrame;
use crate::rejoin::{RejoinSummary, RejoinTracker};

/// Times (s) at which the per-UAV formation error is reported.
pub const REPORT_TIMES: [f64; 7] = [1.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0];

/// Why a run was stopped early.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    pub uav: u32,
    pub tick: u64,
    pub t: f64,
    pub signal: String,
    pub value: f64,
    pub bound: f64,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.bound.is_finite() {
            write!(
                f,
                "UAV {} diverged at t = {:.3} s (tick {}): {} = {} crossed the bound {}",
                self.uav, self.t, self.tick, self.signal, self.value, self.bound
            )
        } else {
            write!(
                f,
                "UAV {} diverged at t = {:.3} s (tick {}): {} is {}",
                self.uav, self.t, self.tick, self.signal, self.value
            )
        }
    }
}

/// Two envelopes overlapping at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Collision {
    /// The UAVs (1-based, the smaller first).
    pub pair: [u32; 2],
    pub tick: u64,
    pub t: f64,
    /// Their normalised separation (below 1).
    pub separation: f64,
    /// How deep the envelopes overlap (m).
    pub depth: f64,
}

impl std::fmt::Display for Collision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "UAVs {} and {} at t = {:.3} s (tick {}), {:.3} m deep (normalised separation {:.3})",
            self.pair[0], self.pair[1], self.t, self.tick, self.depth, self.separation
        )
    }
}

/// How close the vehicles came over the run (`[safety]`).
#[derive(Debug, Clone, Serialize)]
pub struct SafetySummary {
    /// The least normalised separation of any two envelopes (below 1: they overlapped), its
    /// pair, tick and time, and the centres' distance then (m).
    pub min_separation: f64,
    pub min_separation_pair: [u32; 2],
    pub min_separation_tick: u64,
    pub min_separation_t: f64,
    pub min_separation_distance: f64,
    /// The first tick two envelopes overlapped, and the deepest overlap of the run.
    pub first_collision: Option<Collision>,
    pub deepest_collision: Option<Collision>,
    /// Ticks in which some pair overlapped.
    pub collision_ticks: u64,
    /// What the run did at the first overlap (`report`: flew on; `stop`: ended there).
    pub on_collision: OnCollision,
    /// Pairs held apart short of their slots at the end (with the safety layer): each fails
    /// its check, and the other is within [`DEADLOCK_SEPARATION`] of it.
    pub deadlocks: Vec<[u32; 2]>,
}

/// A failing UAV with another this close (normalised) at the end is held in a deadlock.
pub const DEADLOCK_SEPARATION: f64 = 1.5;

/// The most deadlocked pairs the summary lists (the closest ids first).
pub const DEADLOCKS_LISTED: usize = 32;

/// Per-UAV figures behind the verdict.
#[derive(Debug, Clone, Default, Serialize)]
pub struct UavSummary {
    pub uav: u32,
    /// `(t, |h_i - F_i - n|)` at [`REPORT_TIMES`] reached by the run.
    pub error_at: Vec<(f64, f64)>,
    pub final_error: f64,
    /// Max error over the check window, and over its first and second halves.
    pub window_max: f64,
    pub window_first_half_max: f64,
    pub window_second_half_max: f64,
    /// The least error over the window's second half (m; infinite before it).
    pub window_second_half_min: f64,
    pub peak_thrust: f64,
    pub peak_torque: [f64; 3],
    pub peak_tilt_deg: f64,
    pub saturated_ticks: u32,
    pub converged: bool,
    /// Ticks in which its envelope overlapped another's.
    pub overlap_ticks: u64,
    /// Within the tolerance, but its second half peaks above the first by more than the growth
    /// allowance while also falling back below the first half's peak: a bounded oscillation
    /// (a limit cycle), not a growing error. It counts as converged, and the verdict says so.
    pub bounded_oscillation: bool,
    /// How long (s) switching cut it off from the leader in the run (`[links]`), and the
    /// longest such stretch, `[from, to]` (s).
    pub cut_off_s: f64,
    pub longest_cut_off_s: Option<[f64; 2]>,
    /// Its rejoins after those stretches, and its error at the window's ticks at which it was
    /// neither cut off nor recovering (`crate::rejoin`).
    pub rejoin: RejoinSummary,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Converged,
    NotConverged,
    Diverged,
    /// Two envelopes overlapped (whatever the formation error did, unless it diverged).
    Collision,
    /// Stopped before the end for another reason (interrupted, a process failed).
    Incomplete,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub outcome: Outcome,
    pub ticks_run: u64,
    pub simulated_time: f64,
    pub tolerance: f64,
    pub window: (f64, f64),
    pub lemma1_min_eigenvalue: f64,
    pub divergence: Option<Divergence>,
    /// Why the leader's path cannot be flown (`quadswarm check` says it too); empty if it can.
    pub infeasible: Vec<String>,
    pub safety: SafetySummary,
    pub uavs: Vec<UavSummary>,
}

/// How a UAV's error moves over the check window, for `require_falling`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trend {
    /// The second half peaks no higher than the first (plus the growth allowance).
    Falling,
    /// The second half peaks higher, but also comes back below the first half's peak: a
    /// bounded oscillation. A growing error stays above where it was.
    Oscillating,
    Growing,
}

impl Trend {
    pub fn of(u: &UavSummary, allowance: f64) -> Self {
        if u.window_second_half_max <= u.window_first_half_max + allowance {
            Self::Falling
        } else if u.window_second_half_min < u.window_first_half_max - allowance {
            Self::Oscillating
        } else {
            Self::Growing
        }
    }
}

/// Watches every tick; decides converged / not converged / diverged.
#[derive(Debug)]
pub struct SwarmMonitor {
    formation: Formation,
    settle: f64,
    window_mid: f64,
    duration: f64,
    tolerance: f64,
    require_falling: bool,
    growth_allowance: f64,
    divergence_error: f64,
    divergence_tilt: f64,
    dt: f64,
    uavs: Vec<UavSummary>,
    last_error: Vec<f64>,
    ticks_run: u64,
    divergence: Option<Divergence>,
    scenario: String,
    lemma1: f64,
    infeasible: Vec<String>,
    safety: SafetySummary,
    envelopes: Vec<[f64; 3]>,
    safety_layer: bool,
    last_positions: Vec<[f64; 3]>,
    /// The stretches of the whole run in which switching cuts a UAV off from the leader.
    cut_offs: Vec<quadswarm::links::CutOff>,
    rejoin: RejoinTracker,
}

impl SwarmMonitor {
    pub fn new(s: &Scenario) -> Self {
        let c = &s.spec.check;
        let duration = s.time(s.ticks);
        let cut_offs = s
            .link_models()
            .map(|m| m.cut_offs(&s.graph, s.ticks))
            .unwrap_or_default();
        // The rate at which a rejoining UAV's estimates catch up: the failsafe's, or its
        // recommended one for a law without it.
        let rejoin_rate = s
            .spec
            .remedies
            .link_failsafe
            .unwrap_or(LinkFailsafe::RECOMMENDED)
            .rejoin_rate;
        let settle_tick = (c.settle_time / s.dt() - 0.5).ceil().max(0.0) as u64;
        Self {
            rejoin: RejoinTracker::new(
                s.uavs(),
                &cut_offs,
                c.tolerance,
                s.dt(),
                rejoin_rate,
                settle_tick,
            ),
            formation: Formation::new(&s.spec.formation, s.uavs()),
            settle: c.settle_time,
            window_mid: 0.5 * (c.settle_time + duration),
            duration,
            tolerance: c.tolerance,
            require_falling: c.require_falling,
            growth_allowance: c.growth_allowance,
            divergence_error: c.divergence_error,
            divergence_tilt: c.divergence_tilt_deg.to_radians(),
            dt: s.dt(),
            uavs: (0..s.uavs())
                .map(|i| UavSummary {
                    uav: i as u32 + 1,
                    window_second_half_min: f64::INFINITY,
                    ..Default::default()
                })
                .collect(),
            last_error: vec![0.0; s.uavs()],
            ticks_run: 0,
            divergence: None,
            scenario: s.spec.name.clone(),
            lemma1: s.graph.lemma1_min_eigenvalue(),
            infeasible: Feasibility::of(s).problems(),
            safety: SafetySummary {
                min_separation: f64::INFINITY,
                min_separation_pair: [0, 0],
                min_separation_tick: 0,
                min_separation_t: 0.0,
                min_separation_distance: f64::INFINITY,
                first_collision: None,
                deepest_collision: None,
                collision_ticks: 0,
                on_collision: s.spec.safety.on_collision,
                deadlocks: Vec::new(),
            },
            envelopes: s.envelopes.clone(),
            safety_layer: s.spec.remedies.safety_filter.is_some(),
            last_positions: vec![[0.0; 3]; s.uavs()],
            cut_offs,
        }
    }

    /// Whether the run should end here: a divergence, or an overlap with
    /// `on_collision = "stop"`.
    pub fn stops(&self) -> bool {
        self.divergence.is_some()
            || (self.safety.on_collision == OnCollision::Stop
                && self.safety.first_collision.is_some())
    }

    /// How close the vehicles have come so far.
    pub fn safety(&self) -> &SafetySummary {
        &self.safety
    }

    /// The closest approach of this frame's envelopes.
    fn observe_separation(&mut self, frame: &SwarmFrame) {
        let c = frame.closest;
        let sf = &mut self.safety;
        if c.separation < sf.min_separation {
            sf.min_separation = c.separation;
            sf.min_separation_pair = c.pair;
            sf.min_separation_tick = frame.tick;
            sf.min_separation_t = frame.t;
            sf.min_separation_distance = c.distance;
        }
        if !c.overlaps() {
            return;
        }
        sf.collision_ticks += 1;
        let now = Collision {
            pair: c.pair,
            tick: frame.tick,
            t: frame.t,
            separation: c.separation,
            depth: c.depth,
        };
        sf.first_collision.get_or_insert(now);
        if sf.deepest_collision.is_none_or(|d| now.depth > d.depth) {
            sf.deepest_collision = Some(now);
        }
        for (u, &o) in self.uavs.iter_mut().zip(frame.overlapping) {
            u.overlap_ticks += u64::from(o);
        }
    }

    /// Pairs held apart short of their slots: a failing UAV with another within
    /// [`DEADLOCK_SEPARATION`] at the end.
    fn deadlocks(&self) -> Vec<[u32; 2]> {
        let p = &self.last_positions;
        let mut out = Vec::new();
        for i in 0..p.len() {
            if self.uavs[i].converged {
                continue;
            }
            for j in 0..p.len() {
                let d = std::array::from_fn(|k| p[i][k] - p[j][k]);
                if j != i
                    && separation(d, self.envelopes[i], self.envelopes[j]) < DEADLOCK_SEPARATION
                {
                    let pair = [i.min(j) as u32 + 1, i.max(j) as u32 + 1];
                    if !out.contains(&pair) {
                        out.push(pair);
                    }
                }
            }
        }
        out.sort_unstable();
        out.truncate(DEADLOCKS_LISTED);
        out
    }

    /// The ticks observed so far.
    pub fn ticks_run(&self) -> u64 {
        self.ticks_run
    }

    /// The formation error vector of UAV `i` in this frame.
    pub fn error(&self, frame: &SwarmFrame, i: usize) -> [f64; 3] {
        let f = self.formation.at(i, frame.t).f;
        formation_error(frame.states[i].position, f, frame.reference.n)
    }

    /// Max formation error over the swarm in this frame (for progress display).
    pub fn max_error(&self, frame: &SwarmFrame) -> f64 {
        (0..frame.states.len())
            .map(|i| norm3(self.error(frame, i)))
            .fold(0.0, f64::max)
    }

    /// Feeds one tick; returns the divergence if this tick crossed a bound.
    /// The divergence that stopped the run, if one did.
    pub fn divergence(&self) -> Option<&Divergence> {
        self.divergence.as_ref()
    }

    pub fn observe(&mut self, frame: &SwarmFrame) -> Option<&Divergence> {
        let t = frame.t;
        self.ticks_run = frame.tick + 1;
        let r = frame.reference;
        let leader_rate = norm3(r.n_dot).max(r.psi0_dot.abs());
        for i in 0..frame.states.len() {
            let e = norm3(self.error(frame, i));
            self.rejoin.observe(frame.tick, i, e, leader_rate);
            let st = &frame.states[i];
            let cmd = &frame.commands[i];
            let u = &mut self.uavs[i];
            for &rt in &REPORT_TIMES {
                // The last tick is at `duration - dt`: it stands for `t = duration`.
                let last = (t + self.dt - self.duration).abs() < 0.5 * self.dt;
                if (t - rt).abs() < 0.5 * self.dt
                    || (last && (rt - self.duration).abs() < 0.5 * self.dt)
                {
                    u.error_at.push((rt, e));
                }
            }
            if t >= self.settle - 0.5 * self.dt {
                u.window_max = u.window_max.max(e);
                if t < self.window_mid {
                    u.window_first_half_max = u.window_first_half_max.max(e);
                } else {
                    u.window_second_half_max = u.window_second_half_max.max(e);
                    u.window_second_half_min = u.window_second_half_min.min(e);
                }
            }
            u.peak_thrust = u.peak_thrust.max(cmd.thrust.abs());
            for l in 0..3 {
                u.peak_torque[l] = u.peak_torque[l].max(cmd.torque[l].abs());
            }
            let tilt = st.attitude[0].abs().max(st.attitude[1].abs());
            u.peak_tilt_deg = u.peak_tilt_deg.max(tilt.to_degrees());
            u.saturated_ticks = st.saturated_ticks;
            self.last_error[i] = e;
            self.last_positions[i] = st.position;
        }
        self.observe_separation(frame);
        if self.divergence.is_none() {
            self.divergence = self.first_non_finite(frame);
        }
        for i in 0..frame.states.len() {
            if self.divergence.is_some() {
                break;
            }
            let st = &frame.states[i];
            let tilt = st.attitude[0].abs().max(st.attitude[1].abs());
            self.divergence = self.check_bounds(frame, i, self.last_error[i], tilt);
        }
        self.divergence.as_ref()
    }

    /// The first non-finite number of the frame, looking at every UAV's state before any
    /// controller's internals and those before any command: a NaN spreads along the data flow
    /// within the tick (a state to its agent and the neighbours' commands, an estimate to its
    /// command), so the first in this order is where it started.
    fn first_non_finite(&self, frame: &SwarmFrame) -> Option<Divergence> {
        let n = frame.states.len();
        for stage in 0..3 {
            for i in 0..n {
                let st = &frame.states[i];
                let tm = &frame.telemetry[i];
                let cmd = &frame.commands[i];
                let torque = [cmd.thrust, cmd.torque[0], cmd.torque[1], cmd.torque[2]];
                let named: &[(&str, &[f64])] = match stage {
                    0 => &[
                        ("position", &st.position),
                        ("velocity", &st.velocity),
                        ("attitude", &st.attitude),
                        ("body rates", &st.body_rates),
                        ("rotor speeds", &st.rotor_speeds),
                    ],
                    1 => &[
                        ("adaptive estimate mu_h", &tm.mu_h),
                        ("adaptive estimate mu_v", &tm.mu_v),
                        ("adaptive estimate theta_hat", &tm.theta_hat),
                        ("adaptive estimate mu_m", &tm.mu_m),
                        ("adaptive estimate mu_n", &tm.mu_n),
                        ("adaptive estimate Phi_hat", &tm.phi_hat),
                        ("formation error chi", &tm.chi),
                        ("velocity error eta", &tm.eta),
                        ("attitude error eps", &tm.eps),
                        ("body-rate error rho", &tm.rho),
                    ],
                    _ => &[("command", &torque)],
                };
                for (name, xs) in named {
                    if let Some(&x) = xs.iter().find(|x| !x.is_finite()) {
                        return Some(Divergence {
                            uav: st.uav,
                            tick: frame.tick,
                            t: frame.t,
                            signal: (*name).to_string(),
                            value: x,
                            bound: f64::INFINITY,
                        });
                    }
                }
            }
        }
        None
    }

    fn check_bounds(&self, frame: &SwarmFrame, i: usize, e: f64, tilt: f64) -> Option<Divergence> {
        let st = &frame.states[i];
        let diverged = |signal: &str, value: f64, bound: f64| {
            Some(Divergence {
                uav: st.uav,
                tick: frame.tick,
                t: frame.t,
                signal: signal.to_string(),
                value,
                bound,
            })
        };
        if e > self.divergence_error {
            return diverged("formation error |h - F - n| (m)", e, self.divergence_error);
        }
        if tilt > self.divergence_tilt {
            return diverged(
                "tilt max(|roll|, |pitch|) (deg)",
                tilt.to_degrees(),
                self.divergence_tilt.to_degrees(),
            );
        }
        None
    }

    /// The verdict. `completed` is false when the run stopped before its last tick for a
    /// reason other than divergence.
    pub fn finish(mut self, completed: bool) -> Summary {
        let whole_run = completed && self.divergence.is_none();
        for (u, &e) in self.uavs.iter_mut().zip(&self.last_error) {
            u.final_error = e;
            let within = whole_run && u.window_max < self.tolerance;
            let trend = if self.require_falling {
                Trend::of(u, self.growth_allowance)
            } else {
                Trend::Falling
            };
            u.bounded_oscillation = within && trend == Trend::Oscillating;
            u.converged = within && trend != Trend::Growing;
        }
        if self.safety_layer {
            self.safety.deadlocks = self.deadlocks();
        }
        for (u, r) in self
            .uavs
            .iter_mut()
            .zip(std::mem::take(&mut self.rejoin).finish(self.ticks_run))
        {
            u.rejoin = r;
        }
        // The stretches as far as the run got.
        let dt = self.dt;
        for c in &self.cut_offs {
            let ticks = c.ticks.min(self.ticks_run.saturating_sub(c.from));
            if ticks == 0 {
                continue;
            }
            let u = &mut self.uavs[c.uav];
            let s = ticks as f64 * dt;
            u.cut_off_s += s;
            if u.longest_cut_off_s.is_none_or(|[a, b]| s > b - a) {
                let from = c.from as f64 * dt;
                u.longest_cut_off_s = Some([from, from + s]);
            }
        }
        let outcome = if self.divergence.is_some() {
            Outcome::Diverged
        } else if self.safety.first_collision.is_some() {
            Outcome::Collision
        } else if !completed {
            Outcome::Incomplete
        } else if self.uavs.iter().all(|u| u.converged) {
            Outcome::Converged
        } else {
            Outcome::NotConverged
        };
        Summary {
            scenario: self.scenario,
            outcome,
            ticks_run: self.ticks_run,
            simulated_time: self.ticks_run as f64 * self.dt,
            tolerance: self.tolerance,
            window: (self.settle, self.duration),
            lemma1_min_eigenvalue: self.lemma1,
            divergence: self.divergence,
            infeasible: self.infeasible,
            safety: self.safety,
            uavs: self.uavs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn halves(first_max: f64, second_min: f64, second_max: f64) -> UavSummary {
        UavSummary {
            window_first_half_max: first_max,
            window_second_half_min: second_min,
            window_second_half_max: second_max,
            ..Default::default()
        }
    }

    #[test]
    fn a_limit_cycle_is_told_from_a_growing_error() {
        let allowance = 0.0005;
        // Settling, or flat at its floor.
        assert_eq!(
            Trend::of(&halves(0.004, 0.001, 0.003), allowance),
            Trend::Falling
        );
        assert_eq!(
            Trend::of(&halves(0.004, 0.001, 0.0044), allowance),
            Trend::Falling
        );
        // A limit cycle between 1 and 6 mm whose highest peak fell in the second half.
        assert_eq!(
            Trend::of(&halves(0.005, 0.001, 0.006), allowance),
            Trend::Oscillating
        );
        // A ramp: the second half starts where the first ended and stays above it.
        assert_eq!(
            Trend::of(&halves(0.005, 0.005, 0.01), allowance),
            Trend::Growing
        );
        // A slow oscillation on a rising trend never comes back down to where it was.
        assert_eq!(
            Trend::of(&halves(0.005, 0.0047, 0.009), allowance),
            Trend::Growing
        );
    }
}
