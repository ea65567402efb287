//! Whether the vehicles can fly the leader's path at all: the peak acceleration the path and
//! the formation need, against the controller's acceleration limit and the rotors' thrust.
//! `quadswarm check` prints it before a run; a run that does not converge names it.

use crate::Scenario;

use super::{DesiredTrajectory, PeakMotion};

/// What the path needs and what the swarm has.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    /// The leader's path, tick by tick over the run.
    pub peak: PeakMotion,
    /// `radius rate^2` of a rotating formation (m/s^2), added to each horizontal axis.
    pub formation_acceleration: f64,
    /// The largest acceleration needed on each axis (m/s^2): the path's plus the formation's.
    pub axis_needed: [f64; 3],
    /// The controller's per-axis limit `remedies.accel_limit` (m/s^2), if any.
    pub accel_limit: Option<f64>,
    /// The specific thrust (m/s^2) the worst tick needs: `|n'' + F'' + g e_3|`, bounded by
    /// the axis peaks.
    pub thrust_needed: f64,
    /// The least specific thrust all four rotors at full speed give, over the vehicles
    /// (m/s^2), and the UAV (1-based) that has it.
    pub thrust_available: f64,
    pub weakest_uav: usize,
}

impl Feasibility {
    pub fn of(s: &Scenario) -> Self {
        let spec = &s.spec;
        let peak = DesiredTrajectory::new(&spec.trajectory).peak_motion(s.time(s.ticks), s.dt());
        let f = &spec.formation;
        let formation_acceleration = f.radius.abs() * f.rate * f.rate;
        let axis_needed = [
            peak.axis_acceleration[0] + formation_acceleration,
            peak.axis_acceleration[1] + formation_acceleration,
            peak.axis_acceleration[2],
        ];
        let [ax, ay, az] = axis_needed;
        let thrust_needed = (ax * ax + ay * ay + (spec.gravity + az).powi(2)).sqrt();
        let (weakest_uav, thrust_available) = s
            .vehicles
            .iter()
            .map(|v| 4.0 * v.thrust_coefficient * v.rotor_speed_max.powi(2) / v.mass)
            .enumerate()
            .fold((0, f64::INFINITY), |best, (i, a)| {
                if a < best.1 { (i + 1, a) } else { best }
            });
        Self {
            peak,
            formation_acceleration,
            axis_needed,
            accel_limit: spec.remedies.accel_limit,
            thrust_needed,
            thrust_available,
            weakest_uav,
        }
    }

    /// Every reason the path cannot be flown, in words; empty when it can.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(limit) = self.accel_limit {
            for (axis, needed) in ["x", "y", "z"].iter().zip(self.axis_needed) {
                if needed > limit {
                    out.push(format!(
                        "the path needs {needed:.3} m/s^2 on {axis}, above the controller's \
                         accel_limit of {limit} m/s^2"
                    ));
                }
            }
        }
        if self.thrust_needed > self.thrust_available {
            out.push(format!(
                "the path needs a specific thrust of {:.2} m/s^2, above the {:.2} m/s^2 that \
                 UAV {}'s rotors give at full speed",
                self.thrust_needed, self.thrust_available, self.weakest_uav
            ));
        }
        out
    }

    /// One paragraph for `quadswarm check`: the peaks, what they need and what is available.
    pub fn describe(&self) -> String {
        let [ax, ay, az] = self.axis_needed;
        let limit = self.accel_limit.map_or("no accel_limit".to_string(), |a| {
            format!("accel_limit {a} m/s^2")
        });
        let verdict = match self.problems().as_slice() {
            [] => "feasible".to_string(),
            p => format!("INFEASIBLE: {}", p.join("; ")),
        };
        format!(
            "leader: peak speed {:.3} m/s, peak acceleration {:.3} m/s^2; needs per \
             axis {ax:.3}, {ay:.3}, {az:.3} m/s^2 against {limit}, and a specific thrust of \
             {:.2} of the {:.2} m/s^2 UAV {} has: {verdict}",
            self.peak.speed,
            self.peak.acceleration,
            self.thrust_needed,
            self.thrust_available,
            self.weakest_uav
        )
    }
}
