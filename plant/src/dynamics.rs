use quadswarm::config::VehicleParams;
use quadswarm::scenario::DisturbanceSample;
use serde::{Deserialize, Serialize};

use crate::RotorOutput;

/// The 12 continuous states of one quadrotor.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RigidBodyState {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// `[phi, theta, psi]`.
    pub attitude: [f64; 3],
    /// `[p, q, r]`.
    pub body_rates: [f64; 3],
}

impl RigidBodyState {
    fn as_array(&self) -> [f64; 12] {
        let mut a = [0.0; 12];
        a[0..3].copy_from_slice(&self.position);
        a[3..6].copy_from_slice(&self.velocity);
        a[6..9].copy_from_slice(&self.attitude);
        a[9..12].copy_from_slice(&self.body_rates);
        a
    }

    fn from_array(a: &[f64; 12]) -> Self {
        let v3 = |k: usize| [a[k], a[k + 1], a[k + 2]];
        Self {
            position: v3(0),
            velocity: v3(3),
            attitude: v3(6),
            body_rates: v3(9),
        }
    }

    /// `self + h * k`.
    pub fn add_scaled(&self, k: &Self, h: f64) -> Self {
        let (a, b) = (self.as_array(), k.as_array());
        Self::from_array(&std::array::from_fn(|i| a[i] + h * b[i]))
    }

    /// The RK4 update `self + dt/6 (k1 + 2 k2 + 2 k3 + k4)`.
    pub fn rk4_combine(&self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, dt: f64) -> Self {
        let (s, a, b, c, d) = (
            self.as_array(),
            k1.as_array(),
            k2.as_array(),
            k3.as_array(),
            k4.as_array(),
        );
        Self::from_array(&std::array::from_fn(|i| {
            s[i] + dt / 6.0 * (a[i] + 2.0 * b[i] + 2.0 * c[i] + d[i])
        }))
    }
}

/// Time derivative of the state: translational dynamics (2) with the disturbances of (3),
/// Euler kinematics (23) plus `w_m`, rotational dynamics (28) plus `w_n`.
pub fn derivative(
    s: &RigidBodyState,
    rotors: &RotorOutput,
    p: &VehicleParams,
    g: f64,
    w: &DisturbanceSample,
) -> RigidBodyState {
    let [phi, theta, psi] = s.attitude;
    let [pr, qr, rr] = s.body_rates;
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let (spsi, cpsi) = psi.sin_cos();
    let us = rotors.thrust;
    // Third column of R (ZYX) times U_s, drag -(1/m) d v.
    let thrust_dir = [
        cpsi * cphi * sth + spsi * sphi,
        spsi * cphi * sth - cpsi * sphi,
        cphi * cth,
    ];
    let v = s.velocity;
    let acc = std::array::from_fn(|l| {
        thrust_dir[l] * us - p.translational_drag[l] / p.mass * v[l] + w.w_v
            - if l == 2 { g } else { 0.0 }
    });
    let tth = sth / cth;
    let attitude_rate = [
        pr + tth * sphi * qr + tth * cphi * rr + w.w_m,
        cphi * qr - sphi * rr + w.w_m,
        (sphi / cth) * qr + (cphi / cth) * rr + w.w_m,
    ];
    let [jx, jy, jz] = p.inertia;
    let jr = p.rotor_inertia;
    let [dp, dq, dr] = p.rotational_drag;
    let o = rotors.imbalance;
    let [up, uq, ur] = rotors.torque;
    let rate_dot = [
        (jy - jz) / jx * qr * rr - jr / jx * o * qr - dp / jx * pr + up + w.w_n,
        (jz - jx) / jy * pr * rr + jr / jy * o * pr - dq / jy * qr + uq + w.w_n,
        (jx - jy) / jz * pr * qr - dr / jz * rr + ur + w.w_n,
    ];
    RigidBodyState {
        position: std::array::from_fn(|l| v[l] + w.w_h),
        velocity: acc,
        attitude: attitude_rate,
        body_rates: rate_dot,
    }
}
