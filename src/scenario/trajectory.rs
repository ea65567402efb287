use serde::{Deserialize, Serialize};

use crate::config::{PathSpec, TrajectorySection, YawSpec};
use crate::messages::Reference;

/// The desired trajectory `n(t)` with its first two derivatives, and the desired yaw `psi_0(t)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DesiredTrajectory {
    #[serde(with = "PathSnapshot")]
    path: PathSpec,
    yaw: YawSpec,
}

/// [`PathSpec`] as a snapshot stores it: externally tagged. The file's internally tagged form
/// (`kind = ".."`) can only be read back from a self-describing format, which postcard is not.
/// serde's remote derive matches every variant and field of [`PathSpec`], so the two cannot
/// drift apart: a variant added there fails to compile here until it is added too.
#[derive(Serialize, Deserialize)]
#[serde(remote = "PathSpec", rename_all = "snake_case")]
enum PathSnapshot {
    Polynomial {
        x: Vec<f64>,
        y: Vec<f64>,
        z: Vec<f64>,
    },
    Hover {
        position: [f64; 3],
    },
    Circle {
        center: [f64; 3],
        radius: f64,
        omega: f64,
    },
    Helix {
        center: [f64; 3],
        radius: f64,
        omega: f64,
        climb_rate: f64,
    },
    Lemniscate {
        center: [f64; 3],
        radius: f64,
        omega: f64,
    },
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
            PathSpec::Lemniscate {
                center,
                radius,
                omega,
            } => lemniscate(center, *radius, *omega, t),
        }
    }

    /// The largest speed `|n'|` and acceleration `|n''|` the leader publishes over
    /// `[0, duration]`, tick by tick (what a vehicle following it must be able to fly).
    pub fn peak_motion(&self, duration: f64, dt: f64) -> PeakMotion {
        let ticks = (duration / dt).round() as u64;
        let mut peak = PeakMotion::default();
        for k in 0..=ticks {
            let t = k as f64 * dt;
            let (_, v, a) = self.path_at(t);
            let (speed, accel) = (norm(v), norm(a));
            peak.speed = peak.speed.max(speed);
            peak.acceleration = peak.acceleration.max(accel);
            for (peak_l, a_l) in peak.axis_acceleration.iter_mut().zip(a) {
                *peak_l = peak_l.max(a_l.abs());
            }
        }
        peak
    }
}

/// What [`DesiredTrajectory::peak_motion`] finds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakMotion {
    /// `max |n'|` (m/s).
    pub speed: f64,
    /// `max |n''|` (m/s^2).
    pub acceleration: f64,
    /// `max |n_l''|` per axis (m/s^2).
    pub axis_acceleration: [f64; 3],
}

fn norm(x: [f64; 3]) -> f64 {
    (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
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

fn lemniscate(center: &[f64; 3], r: f64, w: f64, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (s, c) = (w * t).sin_cos();
    let (s2, c2) = (2.0 * w * t).sin_cos();
    (
        [center[0] + r * s, center[1] + 0.5 * r * s2, center[2]],
        [r * w * c, r * w * c2, 0.0],
        [-r * w * w * s, -2.0 * r * w * w * s2, 0.0],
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

    fn path(path: PathSpec) -> DesiredTrajectory {
        DesiredTrajectory {
            path,
            yaw: YawSpec {
                initial: 0.0,
                rate: 0.0,
            },
        }
    }

    fn assert_derivatives_match_finite_differences(tr: &DesiredTrajectory) {
        let h = 1e-5;
        for t in [0.0, 1.3, 7.7] {
            let (_, d, dd) = tr.path_at(t);
            let (p1, d1, _) = tr.path_at(t + h);
            let (p0, d0, _) = tr.path_at(t - h);
            for l in 0..3 {
                assert!(
                    ((p1[l] - p0[l]) / (2.0 * h) - d[l]).abs() < 1e-8,
                    "{tr:?} {t}"
                );
                assert!(
                    ((d1[l] - d0[l]) / (2.0 * h) - dd[l]).abs() < 1e-8,
                    "{tr:?} {t}"
                );
            }
        }
    }

    #[test]
    fn helix_derivatives_match_finite_differences() {
        assert_derivatives_match_finite_differences(&path(PathSpec::Helix {
            center: [1.0, -2.0, 3.0],
            radius: 2.0,
            omega: 0.3,
            climb_rate: 0.2,
        }));
    }

    #[test]
    fn lemniscate_derivatives_match_finite_differences() {
        assert_derivatives_match_finite_differences(&path(PathSpec::Lemniscate {
            center: [1.0, -2.0, 3.0],
            radius: 4.0,
            omega: 0.7,
        }));
    }

    #[test]
    fn lemniscate_is_a_figure_eight_with_its_closed_form_peaks() {
        let (r, w) = (4.0, 0.5);
        let tr = path(PathSpec::Lemniscate {
            center: [0.0, 0.0, 2.0],
            radius: r,
            omega: w,
        });
        // It crosses itself at the centre half a period apart, heading two different ways.
        let period = 2.0 * std::f64::consts::PI / w;
        let (p0, v0, _) = tr.path_at(0.0);
        let (p1, v1, _) = tr.path_at(period / 2.0);
        assert!((p0[0] - p1[0]).abs() < 1e-12 && (p0[1] - p1[1]).abs() < 1e-12);
        assert!((v0[0] + v1[0]).abs() < 1e-12 && (v0[1] - v1[1]).abs() < 1e-12);
        // Sampled over a period, the peaks are the closed forms sqrt(2) r w and 17/8 r w^2.
        let peak = tr.peak_motion(period, 1e-4);
        assert!((peak.speed - 2f64.sqrt() * r * w).abs() < 1e-9, "{peak:?}");
        assert!(
            (peak.acceleration - 17.0 / 8.0 * r * w * w).abs() < 1e-6,
            "{peak:?}"
        );
    }

    #[test]
    fn a_circle_peaks_at_r_omega_and_r_omega_squared() {
        let tr = path(PathSpec::Circle {
            center: [0.0; 3],
            radius: 3.0,
            omega: 0.8,
        });
        let peak = tr.peak_motion(10.0, 1e-3);
        assert!((peak.speed - 2.4).abs() < 1e-12, "{peak:?}");
        assert!((peak.acceleration - 1.92).abs() < 1e-12, "{peak:?}");
    }
}
