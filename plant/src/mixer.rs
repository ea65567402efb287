use quadswarm::config::{MixerKind, VehicleParams};
use quadswarm::messages::Command;
use serde::{Deserialize, Serialize};

/// What the rotors produce after clamping: speeds and the resulting `(U_s, U_p, U_q, U_r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorOutput {
    pub rotor_speeds: [f64; 4],
    /// `U_s, U_p, U_q, U_r` of (2), (28) from the clamped rotor speeds.
    pub thrust: f64,
    pub torque: [f64; 3],
    /// `O = W1 - W2 + W3 - W4`.
    pub imbalance: f64,
    /// At least one `W_k^2` was clamped.
    pub saturated: bool,
}

/// The vehicle's mixer (docs/model.md §7): solves for the squared rotor speeds with the true
/// parameters and clamps each to `[W_min^2, W_max^2]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mixer {
    mass: f64,
    inertia: [f64; 3],
    arm: f64,
    b: f64,
    d: f64,
    w2_min: f64,
    w2_max: f64,
    kind: MixerKind,
}

impl Mixer {
    pub fn new(p: &VehicleParams) -> Self {
        Self {
            mass: p.mass,
            inertia: p.inertia,
            arm: p.arm_length,
            b: p.thrust_coefficient,
            d: p.drag_coefficient,
            w2_min: p.rotor_speed_min * p.rotor_speed_min,
            w2_max: p.rotor_speed_max * p.rotor_speed_max,
            kind: p.mixer,
        }
    }

    /// Squared rotor speeds that realise `cmd` exactly (before clamping).
    pub fn squared_speeds(&self, cmd: &Command) -> [f64; 4] {
        let sum = self.mass * cmd.thrust / self.b; // W1^2 + W2^2 + W3^2 + W4^2
        let roll = self.inertia[0] * cmd.torque[0] / (self.arm * self.b); // W4^2 - W2^2
        let pitch = self.inertia[1] * cmd.torque[1] / (self.arm * self.b); // W3^2 - W1^2
        let yaw = self.inertia[2] * cmd.torque[2] / self.d; // W1^2 - W2^2 + W3^2 - W4^2
        let odd = (sum + yaw) / 2.0; // W1^2 + W3^2
        let even = (sum - yaw) / 2.0; // W2^2 + W4^2
        [
            (odd - pitch) / 2.0,
            (even - roll) / 2.0,
            (odd + pitch) / 2.0,
            (even + roll) / 2.0,
        ]
    }

    /// The inverse map: `(U_s, U_p, U_q, U_r)` produced by squared rotor speeds `w2`.
    pub fn forces(&self, w2: &[f64; 4]) -> (f64, [f64; 3]) {
        let thrust = self.b * (w2[0] + w2[1] + w2[2] + w2[3]) / self.mass;
        let torque = [
            self.arm * self.b * (w2[3] - w2[1]) / self.inertia[0],
            self.arm * self.b * (w2[2] - w2[0]) / self.inertia[1],
            self.d * (w2[0] - w2[1] + w2[2] - w2[3]) / self.inertia[2],
        ];
        (thrust, torque)
    }

    pub fn mix(&self, cmd: &Command) -> RotorOutput {
        let (w2, saturated) = match self.kind {
            MixerKind::Clamp => self.clamped(cmd),
            MixerKind::Priority => self.prioritised(cmd),
        };
        let (thrust, torque) = self.forces(&w2);
        let rotor_speeds = w2.map(f64::sqrt);
        let w = rotor_speeds;
        RotorOutput {
            rotor_speeds,
            thrust,
            torque,
            imbalance: w[0] - w[1] + w[2] - w[3],
            saturated,
        }
    }

    /// [`MixerKind::Clamp`]: each squared speed clamped on its own.
    fn clamped(&self, cmd: &Command) -> ([f64; 4], bool) {
        let mut w2 = self.squared_speeds(cmd);
        let mut saturated = false;
        for x in &mut w2 {
            // A NaN command fails both comparisons and stays NaN: the divergence check sees it.
            if *x < self.w2_min {
                *x = self.w2_min;
                saturated = true;
            } else if *x > self.w2_max {
                *x = self.w2_max;
                saturated = true;
            }
        }
        (w2, saturated)
    }

    /// [`MixerKind::Priority`]: the squared speeds are `c + a_k + y_k` with the collective
    /// `c = sum / 4`, the roll/pitch part `a = (-pitch, -roll, pitch, roll) / 2` and the yaw
    /// part `y = (yaw, -yaw, yaw, -yaw) / 4` of [`Mixer::squared_speeds`]. Within the limits
    /// this is that exact solution. Beyond them: roll/pitch is scaled down only if its spread
    /// alone exceeds the rotors' range; the collective moves only as far as it must for
    /// roll/pitch to fit; yaw gets the largest share of its demand that still fits. Attitude
    /// authority then never goes to yaw, which the clamp of each rotor on its own allows.
    fn prioritised(&self, cmd: &Command) -> ([f64; 4], bool) {
        let w = self.squared_speeds(cmd);
        let sum = w.iter().sum::<f64>();
        let yaw = w[0] - w[1] + w[2] - w[3];
        let c = sum / 4.0;
        let y = [yaw / 4.0, -yaw / 4.0, yaw / 4.0, -yaw / 4.0];
        let mut a: [f64; 4] = std::array::from_fn(|k| w[k] - c - y[k]);
        if !(c.is_finite() && yaw.is_finite() && a.iter().all(|x| x.is_finite())) {
            // A NaN command stays NaN: the divergence check sees it.
            return (w, false);
        }
        let (lo, hi) = (self.w2_min, self.w2_max);
        let mut saturated = false;
        let spread = max4(&a) - min4(&a);
        if spread > hi - lo {
            let s = (hi - lo) / spread;
            a = a.map(|x| x * s);
            saturated = true;
        }
        // Not `clamp`: after scaling the interval may be inverted by round-off.
        let c_fit = c.max(lo - min4(&a)).min(hi - max4(&a));
        saturated |= c_fit != c;
        // The largest t in [0, 1] with lo <= c + a_k + t y_k <= hi for every rotor.
        let mut t: f64 = 1.0;
        for k in 0..4 {
            let base = c_fit + a[k];
            if y[k] > 0.0 {
                t = t.min((hi - base) / y[k]);
            } else if y[k] < 0.0 {
                t = t.min((lo - base) / y[k]);
            }
        }
        let t = t.clamp(0.0, 1.0);
        saturated |= t < 1.0;
        let out = std::array::from_fn(|k| (c_fit + a[k] + t * y[k]).clamp(lo, hi));
        (out, saturated)
    }
}

fn max4(x: &[f64; 4]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn min4(x: &[f64; 4]) -> f64 {
    x.iter().copied().fold(f64::INFINITY, f64::min)
}
