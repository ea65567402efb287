//! The adaptive disturbance-rejection attitude controller, (32)-(43).

use quadswarm::config::{Gains, Remedies};
use quadswarm::math::smooth_sign;
use serde::{Deserialize, Serialize};

use crate::adaptive::AdaptiveEstimate;
use crate::estimators::{CommandFilter, DisturbanceObserver};
use crate::laws::{BetaArgs, RollPitchTrig};

/// What the attitude loop sees at one tick.
#[derive(Debug, Clone, Copy)]
pub struct AttitudeInputs {
    /// Euler angles `m_i`.
    pub m: [f64; 3],
    /// Body rates `n_i`.
    pub n: [f64; 3],
    /// `O` of the previous step's rotor speeds (docs/model.md §9.2).
    pub rotor_imbalance: f64,
    /// `vartheta_i = [phi_i0, theta_i0, psi_i0]`.
    pub reference: [f64; 3],
    pub delta: f64,
    pub delta_dot: f64,
    /// The adaptive laws hold this tick (the link failsafe, while cut off or rejoining).
    pub hold_adaptation: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeOutput {
    /// `U_n = [U_p, U_q, U_r]` (38).
    pub torque: [f64; 3],
    pub eps: [f64; 3],
    pub rho: [f64; 3],
    /// The reference actually tracked (command-filtered if that remedy is on).
    pub reference: [f64; 3],
}

/// `AttitudeController` of agent `i`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AttitudeController {
    k_m: f64,
    k_n: f64,
    pub mu_m: [AdaptiveEstimate; 3],
    pub mu_n: [AdaptiveEstimate; 3],
    /// `Phihat_1` (3), `Phihat_2` (3), `Phihat_3` (2): axis `l` uses the first
    /// `REGRESSOR_LEN[l]` entries.
    pub phi_hat: [[AdaptiveEstimate; 3]; 3],
    observer: Option<DisturbanceObserver>,
    filter: Option<CommandFilter>,
    /// Remedy: divide the `Phihat` law by `1 + |xi_l|^2`.
    normalised_adaptation: bool,
}

/// Length of the regressor `xi_il` per axis.
const REGRESSOR_LEN: [usize; 3] = [3, 3, 2];

/// The regressors `xi_il` of (29) (axis 3 uses the first two entries).
fn regressors(n: [f64; 3], o: f64) -> [[f64; 3]; 3] {
    [
        [n[1] * n[2], o * n[1], n[0]],
        [n[0] * n[2], o * n[0], n[1]],
        [n[0] * n[1], n[2], 0.0],
    ]
}

impl AttitudeController {
    pub fn new(gains: &Gains, remedies: &Remedies) -> Self {
        let (lk, pj) = (remedies.leakage, remedies.projection);
        let phi = AdaptiveEstimate::new(gains.lambda_phi, lk.phi, pj.phi, false);
        Self {
            k_m: gains.k_m,
            k_n: gains.k_n,
            mu_m: [AdaptiveEstimate::new(gains.lambda_m, lk.mu_m, pj.mu_m, true); 3],
            mu_n: [AdaptiveEstimate::new(gains.lambda_n, lk.mu_n, pj.mu_n, true); 3],
            phi_hat: [[phi; 3]; 3],
            observer: remedies
                .disturbance_observer
                .attitude
                .map(DisturbanceObserver::new),
            filter: remedies
                .attitude_command_filter
                .map(|c| CommandFilter::new(c.omega, c.zeta)),
            normalised_adaptation: remedies.normalised_adaptation,
        }
    }

    /// Every `Phihat` entry in the order `Phihat_1, Phihat_2, Phihat_3`.
    pub fn phi_hat_values(&self) -> impl Iterator<Item = f64> + '_ {
        self.phi_hat
            .iter()
            .zip(REGRESSOR_LEN)
            .flat_map(|(row, len)| row[..len].iter().map(|e| e.value))
    }

    /// Computes `U_n` for this tick, then advances every state of the loop by one Euler step.
    pub fn step(&mut self, inp: &AttitudeInputs, dt: f64) -> AttitudeOutput {
        let trig = RollPitchTrig::of(inp.m);
        let f = trig.coupling(inp.n);
        let w_m = self.observer.as_ref().map(|o| o.estimate(inp.m));
        // Remedy: track a command-filtered reference with its rate as feed-forward.
        let (reference, ref_rate, ref_accel) = match self.filter.as_mut() {
            Some(cf) => {
                cf.start(inp.reference);
                (
                    cf.value,
                    Some(cf.rate),
                    Some(cf.acceleration(inp.reference)),
                )
            }
            None => (inp.reference, None, None),
        };
        let feedforward =
            std::array::from_fn(|l| ref_rate.map_or(0.0, |r| r[l]) - w_m.map_or(0.0, |w| w[l]));
        let args = BetaArgs {
            m: inp.m,
            n: inp.n,
            reference,
            feedforward,
            k_m: self.k_m,
            mu_m: self.mu_m.map(|e| e.value),
            delta: inp.delta,
        };
        let eps = args.eps();
        let beta = args.beta_with(&f);
        let jf = trig.coupling_jacobian(inp.n);
        let xi = regressors(inp.n, inp.rotor_imbalance);
        // Known rate of the angles: n + f (+ w_m_hat with the observer).
        let m_dot: [f64; 3] = std::array::from_fn(|k| inp.n[k] + f[k] + w_m.map_or(0.0, |w| w[k]));
        let mut out = AttitudeOutput {
            reference,
            eps,
            ..Default::default()
        };
        let mut mu_m_dot = [0.0; 3];
        let mut mu_n_dot = [0.0; 3];
        for l in 0..3 {
            let p = args.partials_with(l, &jf);
            let rho = inp.n[l] - beta[l];
            if !inp.hold_adaptation {
                mu_m_dot[l] = self.mu_m[l]
                    .derivative(eps[l] * eps[l] / (eps[l] * eps[l] + inp.delta * inp.delta).sqrt());
            }
            // d(beta)/dt along the known signals, with the full Jacobian row (docs/model.md §6).
            let mut beta_dot = (0..3).map(|k| p.m[k] * m_dot[k]).sum::<f64>()
                + p.mu_m * mu_m_dot[l]
                + p.delta * inp.delta_dot;
            if let (Some(r), Some(a)) = (ref_rate, ref_accel) {
                beta_dot += p.reference * r[l] + a[l];
            }
            // Robust weight psi_il = 1 + (d beta_l / d m_l)^2 (docs/model.md §9.6).
            let psi = 1.0 + p.m[l] * p.m[l];
            let rp = rho * psi;
            let len = REGRESSOR_LEN[l];
            let regression: f64 = self.phi_hat[l][..len]
                .iter()
                .zip(&xi[l][..len])
                .map(|(e, x)| e.value * x)
                .sum();
            // (38).
            out.torque[l] = -self.k_n * rho - eps[l] - regression + beta_dot
                - smooth_sign(rp, inp.delta) * psi * self.mu_n[l].value;
            if !inp.hold_adaptation {
                mu_n_dot[l] =
                    self.mu_n[l].derivative(rp * rp / (rp * rp + inp.delta * inp.delta).sqrt());
            }
            out.rho[l] = rho;
        }

        // Explicit Euler on every state of this loop (docs/model.md §9.1).
        if let (Some(o), Some(w)) = (self.observer.as_mut(), w_m) {
            let known = std::array::from_fn(|k| inp.n[k] + f[k]);
            o.euler_step(inp.m, known, w, dt);
        }
        if let (Some(cf), Some(a)) = (self.filter.as_mut(), ref_accel) {
            cf.euler_step(a, dt);
        }
        for l in 0..3 {
            if inp.hold_adaptation {
                break;
            }
            let rho = out.rho[l];
            let len = REGRESSOR_LEN[l];
            let norm = if self.normalised_adaptation {
                1.0 + xi[l][..len].iter().map(|x| x * x).sum::<f64>()
            } else {
                1.0
            };
            for (e, x) in self.phi_hat[l][..len].iter_mut().zip(&xi[l][..len]) {
                // As printed `norm` is 1.0, and `/ 1.0` changes no bit.
                let d = e.derivative(rho * x / norm);
                e.euler_step(d, dt);
            }
            self.mu_m[l].euler_step(mu_m_dot[l], dt);
            self.mu_n[l].euler_step(mu_n_dot[l], dt);
        }
        out
    }
}
