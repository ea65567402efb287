use crate::config::{PathSpec, TrajectorySection, YawSpec};
use crate::messages::Reference;

/// The desired trajectory `n(t)` with its first two derivatives, and the desired yaw `psi_0(t)`.
#[derive(Debug, Clone)]
pub struct DesiredTrajectory {
    path: PathSpec,
    yaw: YawSpec,
}

impl DesiredTrajectory {
    pub fn new(spec: &TrajectorySection) -> Self {
        Self {
            path: spec.path.clone(),
            yaw: spec.yaw.clone(),
        }
    }

    /// The leader's reference at tick `tick` (time `t`).
    pub fn reference(&self, tick: u64, t: f64) -> Reference {
        let (n, n_dot, n_ddot) = self.path_at(t);
        Reference {
            tick,
            n,
            n_dot,
            n_ddot,
            psi0: self.yaw.initial + self.yaw.rate * t,
            psi0_dot: self.yaw.rate,
            sent_ns: 0,
        }
    }

    fn path_at(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        match &self.path {
            PathSpec::Polynomial { x, y, z } => {
                let axes = [polynomial(x, t), polynomial(y, t), polynomial(z, t)];
                (axes.map(|a| a[0]), axes.map(|a| a[1]), axes.map(|a| a[2]))
            }
            PathSpec::Hover { position } => (*position, [0.0; 3], [0.0; 3]),
            PathSpec::Circle {
                center,
                radius,
                omega,
            } => circle(center, *radius, *omega, 0.0, t),
            PathSpec::Helix {
                center,
                radius,
                omega,
                climb_rate,
            } => circle(center, *radius, *omega, *climb_rate, t),
        }
    }
}

/// Value, first and second derivative of `sum c_k t^k` (Horner).
fn polynomial(c: &[f64], t: f64) -> [f64; 3] {
    let (mut p, mut dp, mut ddp) = (0.0, 0.0, 0.0);
    for &ck in c.iter().rev() {
        ddp = ddp * t + 2.0 * dp;
        dp = dp * t + p;
        p = p * t + ck;
    }
    [p, dp, ddp]
}

fn circle(center: &[f64; 3], r: f64, w: f64, climb: f64, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (s, c) = (w * t).sin_cos();
    (
        [center[0] + r * c, center[1] + r * s, center[2] + climb * t],
        [-r * w * s, r * w * c, climb],
        [-r * w * w * c, -r * w * w * s, 0.0],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_derivatives_match_hand_values() {
        // 1 + 2t + 3t^2 + 4t^3 at t = 2: 49, 2 + 12 + 48 = 62, 6 + 48 = 54.
        assert_eq!(polynomial(&[1.0, 2.0, 3.0, 4.0], 2.0), [49.0, 62.0, 54.0]);
        assert_eq!(polynomial(&[], 2.0), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn helix_derivatives_match_finite_differences() {
        let tr = DesiredTrajectory {
            path: PathSpec::Helix {
                center: [1.0, -2.0, 3.0],
                radius: 2.0,
                omega: 0.3,
                climb_rate: 0.2,
            },
            yaw: YawSpec {
                initial: 0.0,
                rate: 0.0,
            },
        };
        let h = 1e-5;
        for t in [0.0, 1.3, 7.7] {
            let (_, d, dd) = tr.path_at(t);
            let (p1, d1, _) = tr.path_at(t + h);
            let (p0, d0, _) = tr.path_at(t - h);
            for l in 0..3 {
                assert!(((p1[l] - p0[l]) / (2.0 * h) - d[l]).abs() < 1e-8);
                assert!(((d1[l] - d0[l]) / (2.0 * h) - dd[l]).abs() < 1e-8);
            }
        }
    }
}
