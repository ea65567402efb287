//! Distributed estimators and disturbance observers of the agent.

use quadswarm::math::sgn;

/// The distributed estimator of (31): `x_i' = -eps1 s_i - eps2 sgn(s_i)` with
/// `s_i = sum_j a_ij (x_i - x_j) + d_i (x_i - x_0)`. Used for the desired yaw `psi_0` (31) and,
/// as a remedy, for each axis of the leader's velocity `n'`.
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
