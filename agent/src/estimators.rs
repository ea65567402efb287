//! Distributed estimators and disturbance observers of the agent.

use quadswarm::math::sgn;
use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

use crate::failsafe::ObserverMode;

/// The distributed estimator of (31): `x_i' = -eps1 s_i - eps2 sgn(s_i)` with
/// `s_i = sum_j a_ij (x_i - x_j) + d_i (x_i - x_0)`. Used for the desired yaw `psi_0` (31) and,
/// as a remedy, for each axis of the leader's velocity `n'`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SignConsensusEstimator {
    pub value: f64,
    eps1: f64,
    eps2: f64,
}

impl SignConsensusEstimator {
    pub fn new(initial: f64, eps1: f64, eps2: f64) -> Self {
        Self {
            value: initial,
            eps1,
            eps2,
        }
    }

    /// `x_i'` from the neighbours' estimates and, if this agent sees the leader, `x_0`.
    pub fn derivative(&self, neighbours: impl Iterator<Item = f64>, leader: Option<f64>) -> f64 {
        let mut s: f64 = neighbours.map(|xj| self.value - xj).sum();
        if let Some(x0) = leader {
            s += self.value - x0;
        }
        -self.eps1 * s - self.eps2 * sgn(s)
    }

    pub fn euler_step(&mut self, derivative: f64, dt: f64) {
        self.value += dt * derivative;
    }
}

/// A first-order disturbance observer for `y' = known + w` with `y` measured (Chen et al.,
/// IEEE TIE 2000): `w_hat = z + L y`, `z' = -L (known + w_hat)`, hence `w_hat' = L (w - w_hat)`,
/// a first-order lag of the true disturbance without differentiating `y`. Uses no vehicle
/// parameter. `z` starts so that `w_hat = 0` at the first measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DisturbanceObserver {
    bandwidth: f64,
    z: Option<[f64; 3]>,
}

impl DisturbanceObserver {
    pub fn new(bandwidth: f64) -> Self {
        Self { bandwidth, z: None }
    }

    /// The estimate `w_hat` for the measurement `y`.
    pub fn estimate(&self, y: [f64; 3]) -> [f64; 3] {
        self.z.map_or([0.0; 3], |z| {
            std::array::from_fn(|l| z[l] + self.bandwidth * y[l])
        })
    }

    /// One Euler step of `z` with this tick's measurement, known part of `y'` and estimate.
    pub fn euler_step(&mut self, y: [f64; 3], known: [f64; 3], w_hat: [f64; 3], dt: f64) {
        let l = self.bandwidth;
        let z = self.z.get_or_insert_with(|| y.map(|yk| -l * yk));
        for k in 0..3 {
            z[k] -= dt * l * (known[k] + w_hat[k]);
        }
    }
}

/// A second-order command filter `x_c'' = omega^2 (x - x_c) - 2 zeta omega x_c'` (Farrell et
/// al., IEEE TAC 2009): gives a smooth reference and its rate for backstepping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandFilter {
    omega: f64,
    zeta: f64,
    pub value: [f64; 3],
    pub rate: [f64; 3],
    initialised: bool,
}

impl CommandFilter {
    pub fn new(omega: f64, zeta: f64) -> Self {
        Self {
            omega,
            zeta,
            value: [0.0; 3],
            rate: [0.0; 3],
            initialised: false,
        }
    }

    /// Starts at the first command with zero rate.
    pub fn start(&mut self, x: [f64; 3]) {
        if !self.initialised {
            self.value = x;
            self.initialised = true;
        }
    }

    /// `x_c''` for the raw command `x`.
    pub fn acceleration(&self, x: [f64; 3]) -> [f64; 3] {
        let w = self.omega;
        std::array::from_fn(|l| w * w * (x[l] - self.value[l]) - 2.0 * self.zeta * w * self.rate[l])
    }

    pub fn euler_step(&mut self, acceleration: [f64; 3], dt: f64) {
        for ((x, v), a) in self.value.iter_mut().zip(&mut self.rate).zip(acceleration) {
            *x += dt * *v;
            *v += dt * a;
        }
    }
}

/// Remedy: a distributed observer of the leader's position `n`, a consensus on the
/// neighbours' estimates pinned to `n` where an agent sees the leader (the distributed
/// observer of Hong, Hu and Gao, Automatica 2006; Su and Huang, IEEE TAC 2012). A follower's
/// estimate follows `n_hat_i' = nu_i + c (mean_j n_hat_j - n_hat_i)`, with `nu_i` its estimate
/// of `n'`. It is software only, so `c` can be far faster than the vehicles; its slowest mode
/// is `c` times the smallest eigenvalue of the graph's normalised grounded Laplacian.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeaderPositionObserver {
    gain: f64,
    /// `None` until the first tick, which starts it at the agent's own `h_i - F_i`.
    value: Option<[f64; 3]>,
}

impl LeaderPositionObserver {
    pub fn new(gain: f64) -> Self {
        Self { gain, value: None }
    }

    /// The current estimate; before the first tick, `start` (the agent's `h_i - F_i`).
    pub fn value(&self, start: [f64; 3]) -> [f64; 3] {
        self.value.unwrap_or(start)
    }

    /// This tick's estimate and its rate. With the leader's reference the estimate is `n`
    /// itself; otherwise the consensus above over the neighbours' shared estimates.
    pub fn estimate(
        &mut self,
        start: [f64; 3],
        leader: Option<([f64; 3], [f64; 3])>,
        neighbours: &[[f64; 3]],
        leader_velocity: [f64; 3],
    ) -> ([f64; 3], [f64; 3]) {
        self.estimate_in(
            ObserverMode::TRACK,
            start,
            leader,
            neighbours,
            leader_velocity,
        )
        .0
    }

    /// [`Self::estimate`] in a mode of the link failsafe: while rejoining the correction is
    /// limited (the flag says it was), and the leader's `n` is approached, not pinned.
    pub fn estimate_in(
        &mut self,
        mode: ObserverMode,
        start: [f64; 3],
        leader: Option<([f64; 3], [f64; 3])>,
        neighbours: &[[f64; 3]],
        leader_velocity: [f64; 3],
    ) -> (PositionEstimate, bool) {
        let rejoining = mode.approaches();
        if let (Some((n, n_dot)), false) = (leader, rejoining) {
            self.value = Some(n);
            return ((n, n_dot), false);
        }
        let x = *self.value.get_or_insert(start);
        if !rejoining {
            let rate = std::array::from_fn(|l| {
                if neighbours.is_empty() {
                    return leader_velocity[l];
                }
                let mean = neighbours.iter().map(|nj| nj[l]).sum::<f64>() / neighbours.len() as f64;
                leader_velocity[l] + self.gain * (mean - x[l])
            });
            return ((x, rate), false);
        }
        let mut limited = false;
        let rate = std::array::from_fn(|l| {
            let (target, feed_forward) = match leader {
                Some((n, n_dot)) => (n[l], n_dot[l]),
                None if neighbours.is_empty() => return leader_velocity[l],
                None => (
                    neighbours.iter().map(|nj| nj[l]).sum::<f64>() / neighbours.len() as f64,
                    leader_velocity[l],
                ),
            };
            let (c, hit) = mode.limit(0, self.gain * (target - x[l]));
            limited |= hit;
            feed_forward + c
        });
        ((x, rate), limited)
    }

    pub fn euler_step(&mut self, rate: [f64; 3], dt: f64) {
        if let Some(x) = self.value.as_mut() {
            for (xl, r) in x.iter_mut().zip(rate) {
                *xl += dt * r;
            }
        }
    }
}

/// A leader-position estimate and its rate.
pub type PositionEstimate = ([f64; 3], [f64; 3]);

/// Remedy: an extended state observer (Han, IEEE TIE 2009; Gao's bandwidth parametrisation,
/// ACC 2003) for `y' = known + w` that models `w` as a ramp, so that it estimates `w` *and*
/// its rate `w'`: states `(y_hat, w_hat, w1_hat)` with
/// `y_hat' = known + w_hat + 3 omega e`, `w_hat' = w1_hat + 3 omega^2 e`, `w1_hat' = omega^3 e`,
/// `e = y - y_hat` (all three poles at `-omega`). The rate `w_hat' = w1_hat + 3 omega^2 e` is
/// what `d alpha/dt` needs once `alpha` (11) contains `-w_hat`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RampDisturbanceObserver {
    bandwidth: f64,
    /// `(y_hat, w_hat, w1_hat)` per axis; `None` until the first measurement.
    state: Option<[[f64; 3]; 3]>,
}

impl RampDisturbanceObserver {
    pub fn new(bandwidth: f64) -> Self {
        Self {
            bandwidth,
            state: None,
        }
    }

    /// `w_hat` (zero before the first step).
    pub fn w_hat(&self) -> [f64; 3] {
        self.state.map_or([0.0; 3], |s| s.map(|axis| axis[1]))
    }

    /// `(w_hat, w_hat')` for the measurement `y` (zero before the first step).
    pub fn estimate(&self, y: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let w = self.bandwidth;
        match self.state {
            None => ([0.0; 3], [0.0; 3]),
            Some(s) => (
                s.map(|axis| axis[1]),
                std::array::from_fn(|l| s[l][2] + 3.0 * w * w * (y[l] - s[l][0])),
            ),
        }
    }

    /// One Euler step with this tick's measurement and known part of `y'`.
    pub fn euler_step(&mut self, y: [f64; 3], known: [f64; 3], dt: f64) {
        let w = self.bandwidth;
        let s = self.state.get_or_insert_with(|| y.map(|yl| [yl, 0.0, 0.0]));
        for l in 0..3 {
            let [y_hat, w_hat, w1] = s[l];
            let e = y[l] - y_hat;
            s[l] = [
                y_hat + dt * (known[l] + w_hat + 3.0 * w * e),
                w_hat + dt * (w1 + 3.0 * w * w * e),
                w1 + dt * w * w * w * e,
            ];
        }
    }
}

/// Remedy: a distributed observer of the leader's velocity `n'`, acceleration `n''` and jerk
/// `n'''` that needs no bound on the leader's motion. The agents that see the leader are
/// pinned to its `n'`, `n''` and, as the backward difference of the `n''` they receive, `n'''`;
/// a follower runs, per axis, a linear consensus on its neighbours' shared estimates, each level
/// fed forward by the one above it (the distributed observer of Hong, Hu and Gao, Automatica
/// 2006, two orders higher than the leader-position observer's):
///
/// - `j_i' = -c mean_j (j_i - j_j)`: the jerk;
/// - `a_i' = j_i - c mean_j (a_i - a_j)`: the acceleration;
/// - `nu_i' = a_i - c mean_j (nu_i - nu_j)`: the velocity, whose rate is the acceleration
///   estimate, so that the velocity feed-forward of (11) and its rate in `d alpha/dt` (16) are
///   both smooth.
///
/// Linear, it has no sign term to chatter: the sign estimator of `n'` converges only for
/// `eps2 > sup |n''|`, and its rate, which (16) feeds forward, jumps by `eps2` from tick to
/// tick. This one follows any smooth leader. What it leaves is a lag of the leader's snap
/// `n''''` over `c` times the slowest mode of the graph's normalised grounded Laplacian, in the
/// jerk, which reaches the acceleration divided by that again: on a deep graph the third level
/// is what keeps the lag small. `c` is as fast as explicit Euler allows (`c dt <= 1/2`: every
/// eigenvalue of a level's iteration matrix is then in `[0, 1]`, on bipartite graphs too).
///
/// The same chain on `N = 1` axis observes the desired yaw `psi_0` and its rates (`velocity`
/// is then `psi_i0`, `acceleration` its rate): the yaw-observer remedy, in place of the sign
/// estimator (31).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeaderMotionObserver<const N: usize = 3> {
    gain: f64,
    /// `nu_i`, the estimate of `n'`.
    #[serde(with = "BigArray")]
    pub velocity: [f64; N],
    /// `a_i`, the estimate of `n''`.
    #[serde(with = "BigArray")]
    pub acceleration: [f64; N],
    /// `j_i`, the estimate of `n'''`.
    #[serde(with = "BigArray")]
    pub jerk: [f64; N],
    /// A leader-linked agent's `n''` of the tick before, for its backward difference.
    #[serde(with = "optional_array")]
    previous: Option<[f64; N]>,
}

/// serde for an `Option<[f64; N]>` of any `N` (serde itself covers only fixed lengths, and
/// [`BigArray`] only a bare array), in the form of an `Option` of a fixed-length array.
mod optional_array {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use serde_big_array::BigArray;

    #[derive(Serialize, Deserialize)]
    #[serde(transparent)]
    struct Array<const N: usize>(#[serde(with = "BigArray")] [f64; N]);

    pub fn serialize<S: Serializer, const N: usize>(
        x: &Option<[f64; N]>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        x.map(Array).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[f64; N]>, D::Error> {
        Ok(Option::<Array<N>>::deserialize(d)?.map(|a| a.0))
    }
}

/// One agent's shared estimates `(nu_i, a_i, j_i)`.
pub type MotionEstimate<const N: usize> = ([f64; N], [f64; N], [f64; N]);

/// The rates of one [`LeaderMotionObserver`] step: `nu_i'`, `a_i'` and `j_i'` per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeaderMotionRates<const N: usize = 3> {
    pub velocity: [f64; N],
    pub acceleration: [f64; N],
    pub jerk: [f64; N],
}

impl<const N: usize> LeaderMotionObserver<N> {
    pub fn new(gain: f64) -> Self {
        Self {
            gain,
            velocity: [0.0; N],
            acceleration: [0.0; N],
            jerk: [0.0; N],
            previous: None,
        }
    }

    /// What this agent shares with its neighbours.
    pub fn shared(&self) -> MotionEstimate<N> {
        (self.velocity, self.acceleration, self.jerk)
    }

    /// This tick's rates. With the leader's `(n', n'')` the estimates are pinned to them (and
    /// advance by Euler along `n''` and `n'''`, so that what is shared next tick is predicted);
    /// otherwise the consensus above over the neighbours' `(nu_j, a_j, j_j)`. `dt` is the tick,
    /// for the pinned agent's backward difference.
    pub fn estimate(
        &mut self,
        leader: Option<([f64; N], [f64; N])>,
        neighbours: impl Iterator<Item = MotionEstimate<N>> + Clone,
        dt: f64,
    ) -> LeaderMotionRates<N> {
        self.estimate_in(ObserverMode::TRACK, leader, neighbours, dt)
            .0
    }

    /// [`Self::estimate`] in a mode of the link failsafe: braking every level to rest while cut
    /// off (`nu' = a - r nu`, `a' = j - r a`, `j' = -r j` besides the consensus, a triple pole
    /// at `-r`, so the predicted motion stops within a few `1/r`), or, while rejoining, each
    /// correction limited, the leader's values then one more neighbour instead of a pin. The
    /// flag says a correction was limited.
    pub fn estimate_in(
        &mut self,
        mode: ObserverMode,
        leader: Option<([f64; N], [f64; N])>,
        neighbours: impl Iterator<Item = MotionEstimate<N>> + Clone,
        dt: f64,
    ) -> (LeaderMotionRates<N>, bool) {
        let rejoining = mode.approaches();
        let pinned = leader.map(|(n_dot, n_ddot)| {
            let jerk = self.previous.map_or([0.0; N], |p| {
                std::array::from_fn(|l| (n_ddot[l] - p[l]) / dt)
            });
            self.previous = Some(n_ddot);
            (n_dot, n_ddot, jerk)
        });
        if let (Some((n_dot, n_ddot, jerk)), false) = (pinned, rejoining) {
            self.velocity = n_dot;
            self.acceleration = n_ddot;
            self.jerk = jerk;
            let rates = LeaderMotionRates {
                velocity: n_ddot,
                acceleration: jerk,
                jerk: [0.0; N],
            };
            return (rates, false);
        }
        let mut count = neighbours.clone().count();
        let (mut s_v, mut s_a, mut s_j) = ([0.0; N], [0.0; N], [0.0; N]);
        for (nu_j, a_j, j_j) in neighbours.chain(pinned) {
            for l in 0..N {
                s_v[l] += self.velocity[l] - nu_j[l];
                s_a[l] += self.acceleration[l] - a_j[l];
                s_j[l] += self.jerk[l] - j_j[l];
            }
        }
        count += usize::from(pinned.is_some());
        // A follower always has a neighbour (Lemma 1); without one it holds its estimates.
        let cm = if count == 0 {
            0.0
        } else {
            self.gain / count as f64
        };
        if mode == ObserverMode::TRACK {
            let rates = LeaderMotionRates {
                velocity: std::array::from_fn(|l| self.acceleration[l] - cm * s_v[l]),
                acceleration: std::array::from_fn(|l| self.jerk[l] - cm * s_a[l]),
                jerk: std::array::from_fn(|l| -cm * s_j[l]),
            };
            return (rates, false);
        }
        let r = [0, 1, 2].map(|level| mode.brake_rate(level));
        let mut limited = false;
        let mut correct = |level: usize, s: f64| {
            let (c, hit) = mode.limit(level, -cm * s);
            limited |= hit;
            c
        };
        let rates = LeaderMotionRates {
            velocity: std::array::from_fn(|l| {
                self.acceleration[l] - r[0] * self.velocity[l] + correct(0, s_v[l])
            }),
            acceleration: std::array::from_fn(|l| {
                self.jerk[l] - r[1] * self.acceleration[l] + correct(1, s_a[l])
            }),
            jerk: std::array::from_fn(|l| -r[2] * self.jerk[l] + correct(2, s_j[l])),
        };
        (rates, limited)
    }

    pub fn euler_step(&mut self, rates: &LeaderMotionRates<N>, dt: f64) {
        for l in 0..N {
            self.velocity[l] += dt * rates.velocity[l];
            self.acceleration[l] += dt * rates.acceleration[l];
            self.jerk[l] += dt * rates.jerk[l];
        }
    }
}
