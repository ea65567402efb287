//! Remark 1 (22): from the commanded acceleration `u_i` and a yaw to the desired roll, pitch
//! and specific thrust.

/// `(phi_0, theta_0, U_s)` of (22). Uses `atan`, not `atan2` (docs/model.md §9.3), so a negative
/// `u_3 + g` inverts the thrust exactly as the paper's formula does.
pub fn desired_attitude_and_thrust(u: [f64; 3], yaw: f64, g: f64) -> (f64, f64, f64) {
    let (s, c) = yaw.sin_cos();
    let uz = u[2] + g;
    let theta0 = ((c * u[0] + s * u[1]) / uz).atan();
    let phi0 = ((s * u[0] - c * u[1]) * theta0.cos() / uz).atan();
    let thrust = (u[0] * u[0] + u[1] * u[1] + uz * uz).sqrt();
    (phi0, theta0, thrust)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The thrust direction `R(phi0, theta0, psi) e3 U_s` must reproduce `u + g e3`.
    #[test]
    fn remark1_inverts_the_translational_map() {
        let g = 9.8;
        for (u, psi) in [
            ([0.3, -0.7, 1.2], 0.4),
            ([-2.0, 1.0, -3.0], 2.9),
            ([0.0, 0.0, 0.0], -1.0),
        ] {
            let (phi, th, us) = desired_attitude_and_thrust(u, psi, g);
            let (sphi, cphi) = phi.sin_cos();
            let (sth, cth) = th.sin_cos();
            let (spsi, cpsi) = psi.sin_cos();
            let a = [
                (cphi * sth * cpsi + sphi * spsi) * us,
                (cphi * sth * spsi - sphi * cpsi) * us,
                cphi * cth * us - g,
            ];
            for l in 0..3 {
                assert!(
                    (a[l] - u[l]).abs() < 1e-12,
                    "axis {l}: {} vs {}",
                    a[l],
                    u[l]
                );
            }
        }
    }

    #[test]
    fn remark1_inverts_thrust_when_u3_plus_g_is_negative() {
        let g = 9.8;
        let u = [1.0, 0.0, -12.0];
        let (phi, th, us) = desired_attitude_and_thrust(u, 0.0, g);
        let realised_x = phi.cos() * th.sin() * us;
        let realised_z = phi.cos() * th.cos() * us - g;
        // docs/model.md §10.3: the vehicle realises (-u_1, -u_2, -u_3 - 2g).
        assert!((realised_x + 1.0).abs() < 1e-12);
        assert!((realised_z - (12.0 - 2.0 * g)).abs() < 1e-12);
    }
}
