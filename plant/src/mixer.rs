use quadswarm::config::VehicleParams;
use quadswarm::messages::Command;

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

/// The vehicle's mixer (MODEL.md §7): solves for the squared rotor speeds with the true
/// parameters and clamps each to `[W_min^2, W_max^2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    mass: f64,
    inertia: [f64; 3],
    arm: f64,
    b: f64,
    d: f64,
    w2_min: f64,
    w2_max: f64,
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
}
