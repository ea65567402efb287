//! What an agent receives over its links when the scenario has `[links]`: its neighbours' and
//! the leader's messages as the link models ([`LinkModels`]) deliver them, late or never,
//! from the messages the transport brought at their own tick.

use std::collections::VecDeque;

use quadswarm::config::MissingPolicy;
use quadswarm::links::LinkModels;
use quadswarm::messages::{Reference, SharedData};
use serde::{Deserialize, Serialize};

use crate::AgentInputs;

/// The receiving side of agent `me`'s links.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkReceiver {
    models: LinkModels,
    /// 0-based ids: this agent, and its neighbours in the order of its inputs.
    me: usize,
    neighbours: Vec<usize>,
    /// The messages of the last `max_delay + 1` ticks, oldest first: per neighbour, the
    /// leader's, and this vehicle's own positions (for the range at each send).
    sent: Vec<VecDeque<SharedData>>,
    leader_sent: VecDeque<Reference>,
    own: VecDeque<[f64; 3]>,
    /// The freshest message received so far, per neighbour and from the leader.
    freshest: Vec<Option<SharedData>>,
    leader_freshest: Option<Reference>,
    /// The delay-compensation remedy: the tick's length (s), by which times a delivered
    /// message's age (in ticks, at most the longest delay) it is advanced; `None`: off.
    advance_dt: Option<f64>,
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|l| (a[l] - b[l]).powi(2)).sum::<f64>().sqrt()
}

fn keep<T>(q: &mut VecDeque<T>, x: T, len: usize) {
    q.push_back(x);
    while q.len() > len {
        q.pop_front();
    }
}

/// `x + r tau + q tau^2 / 2`, per axis.
fn ahead(x: [f64; 3], r: [f64; 3], q: [f64; 3], tau: f64) -> [f64; 3] {
    std::array::from_fn(|l| x[l] + r[l] * tau + 0.5 * q[l] * tau * tau)
}

/// Neighbour `m`'s message as it would be `tau` seconds after it was sent, by its own rates.
/// Each quantity goes forward by the levels above it: the position by the velocity and the
/// estimate of the leader's acceleration (the formation's, once it tracks), the formation by
/// its rate, the observers' estimates by the next levels of their chains. The top of each
/// chain (the jerk, the yaw's second rate, the disturbance estimate) is held.
pub fn advance_shared(m: &SharedData, tau: f64) -> SharedData {
    let (a, j) = (m.leader_acceleration_estimate, m.leader_jerk_estimate);
    let nu = m.leader_velocity_estimate;
    SharedData {
        position: ahead(m.position, m.velocity, a, tau),
        velocity: ahead(m.velocity, a, [0.0; 3], tau),
        formation: ahead(m.formation, m.formation_dot, [0.0; 3], tau),
        yaw_estimate: m.yaw_estimate
            + m.yaw_rate_estimate * tau
            + 0.5 * m.yaw_acceleration_estimate * tau * tau,
        yaw_rate_estimate: m.yaw_rate_estimate + m.yaw_acceleration_estimate * tau,
        leader_velocity_estimate: ahead(nu, a, j, tau),
        leader_acceleration_estimate: ahead(a, j, [0.0; 3], tau),
        leader_position_estimate: std::array::from_fn(|l| {
            m.leader_position_estimate[l]
                + nu[l] * tau
                + 0.5 * a[l] * tau * tau
                + j[l] * tau * tau * tau / 6.0
        }),
        ..*m
    }
}

/// The leader's reference `r` as it would be `tau` seconds after it was sent: `n`, `n'` by
/// `n''`, and `psi_0` by its rate (the leader sends no higher rates).
pub fn advance_reference(r: &Reference, tau: f64) -> Reference {
    Reference {
        n: ahead(r.n, r.n_dot, r.n_ddot, tau),
        n_dot: ahead(r.n_dot, r.n_ddot, [0.0; 3], tau),
        psi0: r.psi0 + r.psi0_dot * tau,
        ..*r
    }
}

impl LinkReceiver {
    /// The receiver of agent `me` (0-based) with `neighbours` in input order; `advance_dt` is
    /// the tick's length with the delay-compensation remedy, `None` without it.
    pub fn new(
        models: LinkModels,
        me: usize,
        neighbours: Vec<usize>,
        advance_dt: Option<f64>,
    ) -> Self {
        let n = neighbours.len();
        Self {
            models,
            me,
            neighbours,
            sent: vec![VecDeque::new(); n],
            leader_sent: VecDeque::new(),
            own: VecDeque::new(),
            freshest: vec![None; n],
            leader_freshest: None,
            advance_dt,
        }
    }

    /// How far (s) a message sent at `sent` is advanced at tick `k`: its age, at most the
    /// longest delay (a message held through losses is not extrapolated further); `None` when
    /// it is of this tick or the remedy is off, so that nothing changes then, not even a bit.
    fn advance_by(&self, k: u64, sent: u64) -> Option<f64> {
        let age = k.saturating_sub(sent).min(self.models.max_delay());
        self.advance_dt
            .filter(|_| age > 0)
            .map(|dt| age as f64 * dt)
    }

    /// Per neighbour (0-based id), the tick its newest message received was sent at (`None`:
    /// none yet); and the leader's (`None` also without a leader link).
    pub fn newest_received(&self) -> (Vec<(usize, Option<u64>)>, Option<u64>) {
        let neighbours = self
            .neighbours
            .iter()
            .zip(&self.freshest)
            .map(|(&j, m)| (j, m.map(|m| m.tick)))
            .collect();
        (neighbours, self.leader_freshest.map(|r| r.tick))
    }

    /// Tick `k`: takes the messages sent in it (`inp`, every neighbour's and the leader's),
    /// and puts into `out` the neighbours' messages the agent has received, in input order:
    /// with [`MissingPolicy::Hold`] each neighbour's freshest so far, with
    /// [`MissingPolicy::Drop`] only those of which a new one arrived in this tick. Returns the
    /// leader's reference received the same way (`None`: none yet, or none new).
    pub fn deliver(
        &mut self,
        k: u64,
        inp: &AgentInputs,
        out: &mut Vec<SharedData>,
    ) -> Option<Reference> {
        let len = self.models.max_delay() as usize + 1;
        keep(&mut self.own, inp.own.position, len);
        let hold = self.models.missing == MissingPolicy::Hold;
        // With `hold_for`, a message stays taken that long after the latest it could arrive.
        let young = |m: &Option<SharedData>, hold_for: u64| {
            m.filter(|m| m.tick + self.models.max_delay() + hold_for >= k)
        };
        out.clear();
        for (slot, msg) in inp
            .neighbours
            .iter()
            .enumerate()
            .take(self.neighbours.len())
        {
            keep(&mut self.sent[slot], *msg, len);
            let j = self.neighbours[slot];
            // The newest message sent that has arrived by now.
            let newest = self.sent[slot]
                .iter()
                .rev()
                .zip(self.own.iter().rev())
                .find(|(m, own)| {
                    let d = distance(m.position, **own);
                    self.models
                        .arrival(j, self.me, m.tick, d)
                        .is_some_and(|at| at <= k)
                })
                .map(|(m, _)| *m);
            let new = newest.filter(|n| self.freshest[slot].is_none_or(|f| n.tick > f.tick));
            if new.is_some() {
                self.freshest[slot] = new;
            }
            let received = match (hold, self.models.hold_for) {
                (true, _) => self.freshest[slot],
                (false, Some(h)) => young(&self.freshest[slot], h),
                (false, None) => new,
            };
            out.extend(received.map(|m| match self.advance_by(k, m.tick) {
                Some(tau) => advance_shared(&m, tau),
                None => m,
            }));
        }
        let r = inp.leader?;
        keep(&mut self.leader_sent, *r, len);
        let newest = self
            .leader_sent
            .iter()
            .rev()
            .zip(self.own.iter().rev())
            .find(|(m, own)| {
                self.models
                    .leader_arrival(self.me, m.tick, distance(m.n, **own))
                    .is_some_and(|at| at <= k)
            })
            .map(|(m, _)| *m);
        let new = newest.filter(|n| self.leader_freshest.is_none_or(|f| n.tick > f.tick));
        if new.is_some() {
            self.leader_freshest = new;
        }
        let received = match (hold, self.models.hold_for) {
            (true, _) => self.leader_freshest,
            (false, Some(h)) => self
                .leader_freshest
                .filter(|m| m.tick + self.models.max_delay() + h >= k),
            (false, None) => new,
        };
        received.map(|r| match self.advance_by(k, r.tick) {
            Some(tau) => advance_reference(&r, tau),
            None => r,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::config::{Delay, LinksSection};
    use quadswarm::messages::PlantState;

    fn receiver(spec: LinksSection) -> LinkReceiver {
        let models =
            LinkModels::new(&spec, &[[1, 2], [1, 3]], &[1], 0.001, 10_000).expect("active");
        LinkReceiver::new(models, 0, vec![1, 2], None)
    }

    /// Ticks of the messages delivered at each tick `0..ticks`, per neighbour, and of the
    /// leader's.
    fn delivered(rx: &mut LinkReceiver, ticks: u64) -> Vec<(Vec<u64>, Option<u64>)> {
        let mut out = Vec::new();
        (0..ticks)
            .map(|k| {
                let own = PlantState {
                    tick: k,
                    uav: 1,
                    ..Default::default()
                };
                let sent: Vec<SharedData> = [2, 3]
                    .map(|uav| SharedData {
                        tick: k,
                        uav,
                        ..Default::default()
                    })
                    .to_vec();
                let reference = Reference {
                    tick: k,
                    ..Default::default()
                };
                let inp = AgentInputs {
                    own: &own,
                    neighbours: &sent,
                    leader: Some(&reference),
                    traffic: None,
                };
                let leader = rx.deliver(k, &inp, &mut out);
                (out.iter().map(|s| s.tick).collect(), leader.map(|r| r.tick))
            })
            .collect()
    }

    /// The longest delay is the edge of what a receiver keeps (`max_delay + 1` ticks of
    /// messages): each message arrives exactly that late, none earlier, none lost.
    #[test]
    fn a_message_delayed_by_the_longest_delay_arrives_exactly_then() {
        let mut rx = receiver(LinksSection {
            delay: Delay::Fixed(7),
            leader: quadswarm::config::LeaderLinks {
                delay: Delay::Fixed(3),
                ..Default::default()
            },
            ..Default::default()
        });
        for (k, (neighbours, leader)) in delivered(&mut rx, 50).into_iter().enumerate() {
            let k = k as u64;
            let expected: Vec<u64> = if k >= 7 { vec![k - 7; 2] } else { vec![] };
            assert_eq!(neighbours, expected, "tick {k}");
            assert_eq!(leader, k.checked_sub(3), "tick {k}");
        }
    }

    /// Holding: a lost message leaves the freshest received in place; dropping: the
    /// neighbour is left out of the ticks without a new one.
    #[test]
    fn a_lost_message_is_held_or_left_out_as_the_policy_says() {
        let spec = LinksSection {
            drop: 0.4,
            seed: 9,
            ..Default::default()
        };
        let held = delivered(&mut receiver(spec.clone()), 400);
        let dropped = delivered(
            &mut receiver(LinksSection {
                missing: MissingPolicy::Drop,
                ..spec
            }),
            400,
        );
        let mut gaps = 0;
        for (k, ((h, _), (d, _))) in held.iter().zip(&dropped).enumerate() {
            let k = k as u64;
            // What was dropped is what arrived this tick; holding adds older messages.
            assert!(d.iter().all(|&m| m == k), "tick {k}: {d:?}");
            assert!(
                h.len() >= d.len() && h.iter().all(|&m| m <= k),
                "tick {k}: {h:?}"
            );
            gaps += h.iter().filter(|&&m| m < k).count();
        }
        assert!(gaps > 100, "only {gaps} held messages at 40 % loss");
    }

    /// Dropping with `hold_for`: a neighbour silent for up to that long is held, longer is
    /// left out; its message then is exactly the one holding would give.
    #[test]
    fn with_hold_for_a_short_silence_is_held_and_a_long_one_left_out() {
        let spec = LinksSection {
            drop: 0.6,
            seed: 4,
            ..Default::default()
        };
        let held = delivered(&mut receiver(spec.clone()), 2000);
        let hold_for = delivered(
            &mut receiver(LinksSection {
                missing: MissingPolicy::Drop,
                hold_for: Some(0.003),
                ..spec
            }),
            2000,
        );
        let (mut kept_old, mut left_out) = (0, 0);
        for (k, ((h, _), (d, _))) in held.iter().zip(&hold_for).enumerate() {
            let k = k as u64;
            // Each message given is the held one, and none older than 3 ticks.
            assert!(
                d.iter().all(|m| h.contains(m) && k - m <= 3),
                "tick {k}: {d:?}"
            );
            assert!(
                h.iter().all(|&m| k - m > 3 || d.contains(&m)),
                "tick {k}: {h:?} {d:?}"
            );
            kept_old += d.iter().filter(|&&m| m < k).count();
            left_out += h.len() - d.len();
        }
        assert!(
            kept_old > 100 && left_out > 50,
            "{kept_old} held, {left_out} left out"
        );
    }

    /// Advanced by its age, a message of a sender on a polynomial path is the sender's present
    /// state, to rounding: the observers' chains on a cubic (constant jerk), the vehicle on a
    /// parabola (its acceleration the leader's, as once the formation tracks), the yaw on a
    /// parabola; the leader's reference on a parabola.
    #[test]
    fn an_advanced_message_is_the_senders_present_state_on_a_polynomial_path() {
        let (p0, v0, a0, j) = (
            [1.0, -2.0, 0.5],
            [0.3, 0.1, -0.7],
            [0.2, -0.4, 0.05],
            [0.01, 0.03, -0.02],
        );
        // The cubic and its rates at time t.
        let cubic = |t: f64| -> [[f64; 3]; 3] {
            let p = std::array::from_fn(|l| {
                p0[l] + v0[l] * t + a0[l] * t * t / 2.0 + j[l] * t * t * t / 6.0
            });
            let v = std::array::from_fn(|l| v0[l] + a0[l] * t + j[l] * t * t / 2.0);
            let a = std::array::from_fn(|l| a0[l] + j[l] * t);
            [p, v, a]
        };
        // The parabola of the vehicle, the formation's line and the yaw's parabola.
        let parabola = |t: f64| -> [[f64; 3]; 2] {
            [
                std::array::from_fn(|l| p0[l] + v0[l] * t + a0[l] * t * t / 2.0),
                std::array::from_fn(|l| v0[l] + a0[l] * t),
            ]
        };
        let yaw = |t: f64| [0.2 + 0.5 * t + 0.1 * t * t, 0.5 + 0.2 * t, 0.2];
        let message = |t: f64| {
            let [n, nu, _] = cubic(t);
            let [h, v] = parabola(t);
            let [psi, psi_dot, psi_ddot] = yaw(t);
            SharedData {
                tick: 3000,
                uav: 2,
                position: h,
                velocity: v,
                formation: std::array::from_fn(|l| 0.1 * l as f64 + 0.02 * t),
                formation_dot: [0.02; 3],
                yaw_estimate: psi,
                yaw_rate_estimate: psi_dot,
                yaw_acceleration_estimate: psi_ddot,
                leader_position_estimate: n,
                leader_velocity_estimate: nu,
                leader_acceleration_estimate: a0,
                leader_jerk_estimate: j,
                position_disturbance_estimate: [0.3, 0.0, -0.1],
                ..Default::default()
            }
        };
        let (t, tau) = (3.0, 0.047);
        let close = |a: f64, b: f64, what: &str| {
            assert!((a - b).abs() < 1e-12, "{what}: {a} against {b}");
        };
        // The vehicle's acceleration is constant (a0); the chains' is a0 + j t.
        let mut sent = message(t);
        sent.leader_acceleration_estimate = a0;
        let got = advance_shared(&sent, tau);
        let [h, v] = parabola(t + tau);
        let now = message(t + tau);
        for l in 0..3 {
            close(got.position[l], h[l], "position");
            close(got.velocity[l], v[l], "velocity");
            close(got.formation[l], now.formation[l], "formation");
        }
        let [psi, psi_dot, _] = yaw(t + tau);
        close(got.yaw_estimate, psi, "yaw");
        close(got.yaw_rate_estimate, psi_dot, "yaw rate");
        let mut sent = message(t);
        sent.leader_acceleration_estimate = cubic(t)[2];
        let got = advance_shared(&sent, tau);
        let [n, nu, a] = cubic(t + tau);
        for l in 0..3 {
            close(got.leader_position_estimate[l], n[l], "leader position");
            close(got.leader_velocity_estimate[l], nu[l], "leader velocity");
            close(
                got.leader_acceleration_estimate[l],
                a[l],
                "leader acceleration",
            );
        }
        // What no level above moves is held, and the message keeps its own tick.
        assert_eq!(got.leader_jerk_estimate, j);
        assert_eq!(
            got.position_disturbance_estimate,
            sent.position_disturbance_estimate
        );
        assert_eq!((got.tick, got.uav), (3000, 2));

        let [n, n_dot] = parabola(t);
        let r = Reference {
            tick: 3000,
            n,
            n_dot,
            n_ddot: a0,
            psi0: 0.4 + 0.3 * t,
            psi0_dot: 0.3,
            ..Default::default()
        };
        let got = advance_reference(&r, tau);
        let [n, n_dot] = parabola(t + tau);
        for l in 0..3 {
            close(got.n[l], n[l], "n");
            close(got.n_dot[l], n_dot[l], "n'");
        }
        close(got.psi0, 0.4 + 0.3 * (t + tau), "psi_0");
        assert_eq!((got.n_ddot, got.psi0_dot, got.tick), (a0, 0.3, 3000));
    }

    /// With the remedy, a delivered message goes forward by its age, and by the longest delay
    /// at most: one held through losses is not extrapolated further. A message of its own tick
    /// is untouched, bit for bit.
    #[test]
    fn a_delivered_message_is_advanced_by_its_age_up_to_the_longest_delay() {
        let spec = LinksSection {
            delay: Delay::Uniform { min: 0, max: 5 },
            drop: 0.5,
            seed: 3,
            ..Default::default()
        };
        let dt = 0.001;
        let models = LinkModels::new(&spec, &[[1, 2]], &[1], dt, 10_000).expect("active");
        let mut rx = LinkReceiver::new(models.clone(), 0, vec![1], Some(dt));
        let mut plain = LinkReceiver::new(models, 0, vec![1], None);
        let (mut out, mut out_plain) = (Vec::new(), Vec::new());
        let (mut fresh, mut capped, mut between) = (0, 0, 0);
        for k in 0..2000u64 {
            let own = PlantState {
                tick: k,
                uav: 1,
                ..Default::default()
            };
            // A neighbour moving at 1 m/s along x; its position is its send time.
            let sent = [SharedData {
                tick: k,
                uav: 2,
                position: [k as f64 * dt, 0.0, 0.0],
                velocity: [1.0, 0.0, 0.0],
                ..Default::default()
            }];
            let inp = AgentInputs {
                own: &own,
                neighbours: &sent,
                leader: None,
                traffic: None,
            };
            rx.deliver(k, &inp, &mut out);
            plain.deliver(k, &inp, &mut out_plain);
            assert_eq!(out.len(), out_plain.len());
            let (Some(m), Some(p)) = (out.first(), out_plain.first()) else {
                continue;
            };
            assert_eq!(m.tick, p.tick);
            let age = k - m.tick;
            let expected = p.position[0] + age.min(5) as f64 * dt;
            assert!(
                (m.position[0] - expected).abs() < 1e-12,
                "tick {k}, age {age}"
            );
            match age {
                0 => {
                    assert_eq!(m, p, "tick {k}");
                    fresh += 1;
                }
                1..=5 => between += 1,
                _ => capped += 1,
            }
        }
        assert!(
            fresh > 50 && between > 500 && capped > 20,
            "{fresh} {between} {capped}"
        );
    }
}
