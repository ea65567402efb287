//! The virtual controls of the two backstepping loops as pure functions, with their analytic
//! partial derivatives (tested against finite differences in `tests/derivatives.rs`).

use quadswarm::math::{smooth_sign, smooth_sign_ddelta, smooth_sign_dx};

/// What the virtual control `alpha_il` (11) of one axis depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaArgs<'a> {
    pub h_i: f64,
    pub f_i: f64,
    pub f_i_dot: f64,
    /// `(h_j, F_j)` of every neighbour.
    pub neighbours: &'a [(f64, f64)],
    pub d_i: f64,
    /// `n_l` (used only if `d_i > 0`).
    pub n: f64,
    /// The velocity feed-forward: `d_i n_l'` as printed, or a follower's estimate of `n_l'`.
    pub leader_velocity: f64,
    pub k_h: f64,
    pub mu_h: f64,
    pub delta: f64,
    /// Factor on the consensus sum of (8): 1 as printed, `1 / (|N_i| + d_i)` normalised.
    pub consensus_scale: f64,
    /// Weight of the absolute term `h_i - F_i - n_hat_i` (0 as printed).
    pub tracking: f64,
    /// The agent's estimate `n_hat_il` of `n_l` (used only if `tracking > 0`).
    pub n_hat: f64,
}

/// Partial derivatives of `alpha_il`.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaPartials {
    pub chi: f64,
    pub h_i: f64,
    /// Per neighbour, in the order of `AlphaArgs::neighbours`.
    pub h_j: f64,
    pub f_i: f64,
    pub f_j: f64,
    pub f_i_dot: f64,
    pub n: f64,
    pub leader_velocity: f64,
    pub mu_h: f64,
    pub delta: f64,
    pub n_hat: f64,
}

impl AlphaArgs<'_> {
    /// The formation error `chi_il` (8), scaled by `consensus_scale`, plus the tracking term
    /// of the leader-position observer remedy.
    pub fn chi(&self) -> f64 {
        let own = self.h_i - self.f_i;
        let mut chi: f64 = self.neighbours.iter().map(|&(hj, fj)| own - hj + fj).sum();
        chi += self.d_i * (own - self.n);
        // `chi * 1.0` is `chi` exactly, but `chi + 0.0` turns -0.0 into +0.0: the branch keeps
        // the printed chi's bits.
        chi *= self.consensus_scale;
        if self.tracking != 0.0 {
            chi += self.tracking * (own - self.n_hat);
        }
        chi
    }

    /// `alpha_il` (11).
    pub fn alpha(&self) -> f64 {
        let chi = self.chi();
        -self.k_h * chi + self.f_i_dot + self.leader_velocity
            - smooth_sign(chi, self.delta) * self.mu_h
    }

    pub fn partials(&self) -> AlphaPartials {
        let chi = self.chi();
        let d_chi = -self.k_h - self.mu_h * smooth_sign_dx(chi, self.delta);
        let s = self.consensus_scale;
        // d chi / d h_i: the consensus weight |N_i| + d_i, scaled, plus the tracking weight.
        let own = s * (self.neighbours.len() as f64 + self.d_i) + self.tracking;
        AlphaPartials {
            chi: d_chi,
            h_i: d_chi * own,
            h_j: -d_chi * s,
            f_i: -d_chi * own,
            f_j: d_chi * s,
            f_i_dot: 1.0,
            n: -self.d_i * s * d_chi,
            leader_velocity: 1.0,
            mu_h: -smooth_sign(chi, self.delta),
            delta: -self.mu_h * smooth_sign_ddelta(chi, self.delta),
            n_hat: -self.tracking * d_chi,
        }
    }
}

/// The sines and cosines of roll and pitch that the coupling (29) and its Jacobian read: one
/// step of the attitude loop needs them five times for the same angles, and `sin_cos` was a
/// fifth of a step's time.
#[derive(Debug, Clone, Copy)]
pub struct RollPitchTrig {
    sphi: f64,
    cphi: f64,
    sth: f64,
    cth: f64,
}

impl RollPitchTrig {
    pub fn of(m: [f64; 3]) -> Self {
        let (sphi, cphi) = m[0].sin_cos();
        let (sth, cth) = m[1].sin_cos();
        Self {
            sphi,
            cphi,
            sth,
            cth,
        }
    }

    /// [`kinematic_coupling`] at these angles.
    pub fn coupling(&self, n: [f64; 3]) -> [f64; 3] {
        let (sphi, cphi, cth) = (self.sphi, self.cphi, self.cth);
        let tth = self.sth / cth;
        [
            tth * sphi * n[1] + tth * cphi * n[2],
            cphi * n[1] - sphi * n[2] - n[1],
            (sphi / cth) * n[1] + (cphi / cth) * n[2] - n[2],
        ]
    }

    /// [`kinematic_coupling_jacobian`] at these angles.
    pub fn coupling_jacobian(&self, n: [f64; 3]) -> [[f64; 3]; 3] {
        let Self {
            sphi,
            cphi,
            sth,
            cth,
        } = *self;
        let tth = sth / cth;
        let sec2 = 1.0 / (cth * cth);
        let a = sphi * n[1] + cphi * n[2];
        let b = cphi * n[1] - sphi * n[2];
        [
            [tth * b, sec2 * a, 0.0],
            [-sphi * n[1] - cphi * n[2], 0.0, 0.0],
            [b / cth, a * sth * sec2, 0.0],
        ]
    }
}

/// The kinematic coupling `f_i` of (29): `m' = n + f(m, n) + w_m`.
pub fn kinematic_coupling(m: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    RollPitchTrig::of(m).coupling(n)
}

/// Jacobian `d f_l / d m_k` (rows `l`, columns `k`; `f` does not depend on `psi`).
pub fn kinematic_coupling_jacobian(m: [f64; 3], n: [f64; 3]) -> [[f64; 3]; 3] {
    RollPitchTrig::of(m).coupling_jacobian(n)
}

/// What the virtual control `beta_i` (34) depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct BetaArgs {
    /// Euler angles `m_i`.
    pub m: [f64; 3],
    /// Body rates `n_i`.
    pub n: [f64; 3],
    /// Desired attitude `vartheta_i` (or its command-filtered version).
    pub reference: [f64; 3],
    /// Extra known terms added to `beta` (remedies: `-w_m_hat + vartheta_c'`); zero as printed.
    pub feedforward: [f64; 3],
    pub k_m: f64,
    pub mu_m: [f64; 3],
    pub delta: f64,
}

/// Partial derivatives of `beta_il` for one axis `l`.
#[derive(Debug, Clone, PartialEq)]
pub struct BetaPartials {
    /// `d beta_l / d m_k`, the full Jacobian row.
    pub m: [f64; 3],
    /// `d beta_l / d vartheta_l`.
    pub reference: f64,
    pub mu_m: f64,
    pub delta: f64,
}

impl BetaArgs {
    /// The attitude error `eps_i` (32).
    pub fn eps(&self) -> [f64; 3] {
        std::array::from_fn(|l| self.m[l] - self.reference[l])
    }

    /// `beta_i` (34).
    pub fn beta(&self) -> [f64; 3] {
        self.beta_with(&kinematic_coupling(self.m, self.n))
    }

    /// [`beta`](Self::beta) with the coupling `f = kinematic_coupling(m, n)` given.
    pub fn beta_with(&self, f: &[f64; 3]) -> [f64; 3] {
        let eps = self.eps();
        std::array::from_fn(|l| {
            -self.k_m * eps[l] - f[l] - smooth_sign(eps[l], self.delta) * self.mu_m[l]
                + self.feedforward[l]
        })
    }

    pub fn partials(&self, l: usize) -> BetaPartials {
        self.partials_with(l, &kinematic_coupling_jacobian(self.m, self.n))
    }

    /// [`partials`](Self::partials) with the coupling's Jacobian
    /// `jf = kinematic_coupling_jacobian(m, n)` given.
    pub fn partials_with(&self, l: usize, jf: &[[f64; 3]; 3]) -> BetaPartials {
        let eps = self.eps()[l];
        let d_eps = -self.k_m - self.mu_m[l] * smooth_sign_dx(eps, self.delta);
        BetaPartials {
            m: std::array::from_fn(|k| -jf[l][k] + if k == l { d_eps } else { 0.0 }),
            reference: -d_eps,
            mu_m: -smooth_sign(eps, self.delta),
            delta: -self.mu_m[l] * smooth_sign_ddelta(eps, self.delta),
        }
    }
}
