//! The vehicle's attitude as a quaternion, for `foxglove.FrameTransform`.
//!
//! `PlantState::attitude` holds the Euler angles `[phi, theta, psi]` of the paper's rotation
//! body -> earth, ZYX: `R = Rz(psi) Ry(theta) Rx(phi)` (MODEL.md §2; the plant's thrust
//! direction `R e3` in `plant/src/dynamics.rs` is its third column). Earth and body frames are
//! both z up (gravity is `-g e3`), so `R` is also the rotation of frame `uav<i>` in frame
//! `world` that Foxglove wants: it maps body vectors into the earth frame.

use super::foxglove::Quaternion;

/// The unit quaternion of `R = Rz(psi) Ry(theta) Rx(phi)`, i.e. `qz(psi) qy(theta) qx(phi)`.
pub fn quaternion_zyx([phi, theta, psi]: [f64; 3]) -> Quaternion {
    let (sr, cr) = (phi / 2.0).sin_cos();
    let (sp, cp) = (theta / 2.0).sin_cos();
    let (sy, cy) = (psi / 2.0).sin_cos();
    Quaternion {
        x: sr * cp * cy - cr * sp * sy,
        y: cr * sp * cy + sr * cp * sy,
        z: cr * cp * sy - sr * sp * cy,
        w: cr * cp * cy + sr * sp * sy,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::config::{MixerKind, VehicleParams};
    use quadswarm::scenario::DisturbanceSample;
    use quadswarm_plant::{RigidBodyState, RotorOutput, derivative};

    /// `q v q*`.
    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        let u = [q.x, q.y, q.z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        // v + 2 u x (u x v + w v)
        let uv = cross(u, v);
        let t = [uv[0] + q.w * v[0], uv[1] + q.w * v[1], uv[2] + q.w * v[2]];
        let c = cross(u, t);
        [v[0] + 2.0 * c[0], v[1] + 2.0 * c[1], v[2] + 2.0 * c[2]]
    }

    /// `a b`.
    fn multiply(a: &Quaternion, b: &Quaternion) -> Quaternion {
        Quaternion {
            w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
            x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        }
    }

    fn conjugate(q: &Quaternion) -> Quaternion {
        Quaternion {
            x: -q.x,
            y: -q.y,
            z: -q.z,
            w: q.w,
        }
    }

    /// The rotation body -> earth as MODEL.md §2 prints it.
    fn model_rotation([phi, theta, psi]: [f64; 3]) -> [[f64; 3]; 3] {
        let (sf, cf) = phi.sin_cos();
        let (st, ct) = theta.sin_cos();
        let (ss, cs) = psi.sin_cos();
        [
            [ct * cs, cs * sf * st - ss * cf, cs * cf * st + ss * sf],
            [ss * ct, ss * sf * st + cs * cf, ss * cf * st - cs * sf],
            [-st, sf * ct, cf * ct],
        ]
    }

    /// Attitudes well inside the range a flying vehicle reaches, and some beyond it.
    fn attitudes() -> Vec<[f64; 3]> {
        let mut a = vec![[0.0; 3], [0.3, 0.0, 0.0], [0.0, -0.4, 0.0], [0.0, 0.0, 2.5]];
        for k in 0..50 {
            let k = f64::from(k);
            a.push([
                0.9 * (0.37 * k).sin(),
                0.8 * (0.53 * k + 1.0).sin(),
                7.0 * (0.29 * k + 2.0).sin(),
            ]);
        }
        a
    }

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|l| (a[l] - b[l]).abs() <= tol)
    }

    #[test]
    fn pure_yaw_is_about_z() {
        let psi = 0.7;
        let q = quaternion_zyx([0.0, 0.0, psi]);
        assert_eq!((q.x, q.y), (0.0, 0.0));
        assert!((q.z - (psi / 2.0).sin()).abs() < 1e-15);
        assert!((q.w - (psi / 2.0).cos()).abs() < 1e-15);
        // Body x points at heading psi.
        let x = rotate(&q, [1.0, 0.0, 0.0]);
        assert!(close(x, [psi.cos(), psi.sin(), 0.0], 1e-15), "{x:?}");
    }

    #[test]
    fn pure_roll_and_pitch_are_about_x_and_y() {
        let q = quaternion_zyx([0.3, 0.0, 0.0]);
        assert!(q.x > 0.0 && q.y == 0.0 && q.z == 0.0);
        let q = quaternion_zyx([0.0, 0.3, 0.0]);
        assert!(q.y > 0.0 && q.x == 0.0 && q.z == 0.0);
    }

    /// The quaternion rotates each body axis onto the matching column of MODEL.md's `R`.
    #[test]
    fn rotates_body_axes_as_the_model_matrix() {
        for att in attitudes() {
            let q = quaternion_zyx(att);
            let norm = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
            assert!((norm - 1.0).abs() < 1e-14, "{att:?}: |q|^2 = {norm}");
            let r = model_rotation(att);
            for (col, axis) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
                .into_iter()
                .enumerate()
            {
                let want = [r[0][col], r[1][col], r[2][col]];
                let got = rotate(&q, axis);
                assert!(
                    close(got, want, 1e-14),
                    "{att:?} axis {col}: {got:?} vs {want:?}"
                );
            }
        }
    }

    fn params() -> VehicleParams {
        VehicleParams {
            mass: 2.0,
            inertia: [0.03, 0.03, 0.05],
            arm_length: 0.2,
            thrust_coefficient: 1e-5,
            drag_coefficient: 1e-7,
            rotor_inertia: 6e-5,
            translational_drag: [0.0; 3],
            rotational_drag: [0.0; 3],
            rotor_speed_min: 0.0,
            rotor_speed_max: 1000.0,
            mixer: MixerKind::default(),
        }
    }

    /// The body z axis the quaternion gives is the plant's own thrust direction: with
    /// `U_s = 1`, no gravity, drag or disturbance, the plant's `v'` is exactly `R e3`.
    #[test]
    fn body_z_is_the_plants_thrust_direction() {
        let rotors = RotorOutput {
            rotor_speeds: [0.0; 4],
            thrust: 1.0,
            torque: [0.0; 3],
            imbalance: 0.0,
            saturated: false,
        };
        for att in attitudes() {
            let s = RigidBodyState {
                attitude: att,
                ..Default::default()
            };
            let d = derivative(&s, &rotors, &params(), 0.0, &DisturbanceSample::default());
            let got = rotate(&quaternion_zyx(att), [0.0, 0.0, 1.0]);
            assert!(
                close(got, d.velocity, 1e-14),
                "{att:?}: {got:?} vs {:?}",
                d.velocity
            );
        }
    }

    /// The plant's Euler kinematics (23) with body rates `[p, q, r]` turn the quaternion by
    /// those rates in the body frame: `q(t)* q(t + h) = [1, h/2 (p, q, r)] + O(h^2)`. This
    /// pins the whole convention (the thrust direction alone leaves the heading free).
    #[test]
    fn plant_kinematics_turn_the_quaternion_by_the_body_rates() {
        let rotors = RotorOutput {
            rotor_speeds: [0.0; 4],
            thrust: 0.0,
            torque: [0.0; 3],
            imbalance: 0.0,
            saturated: false,
        };
        let h = 1e-6;
        for (n, att) in attitudes().into_iter().enumerate() {
            let rates = [0.5, -1.2, 0.8].map(|w: f64| w * (1.0 + 0.1 * n as f64));
            let s = RigidBodyState {
                attitude: att,
                body_rates: rates,
                ..Default::default()
            };
            let d = derivative(&s, &rotors, &params(), 0.0, &DisturbanceSample::default());
            let next = std::array::from_fn(|l| att[l] + h * d.attitude[l]);
            let turn = multiply(&conjugate(&quaternion_zyx(att)), &quaternion_zyx(next));
            let got = [turn.x, turn.y, turn.z].map(|v| 2.0 * v / h);
            assert!(close(got, rates, 1e-4), "{att:?}: {got:?} vs {rates:?}");
        }
    }
}
