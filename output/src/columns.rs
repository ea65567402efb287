//! The columns of `timeseries.csv`: one table that the recorder writes from and the figures
//! read by (`plot::data`). A new column is one line here.
//!
//! A row is [`LEADING`], then [`PER_UAV`] for each UAV, then [`SWARM`]: the swarm's columns
//! come last, so that adding them moved no column of the files written before them.

use quadswarm::math::norm3;
use quadswarm::messages::{Command, ControllerTelemetry, PlantState};

use crate::frame::SwarmFrame;
use crate::monitor::SwarmMonitor;

/// The columns before the per-UAV ones: time and the leader's position `n`.
pub const LEADING: [&str; 4] = ["t", "nx", "ny", "nz"];

/// What one UAV's columns are read from at a recorded tick.
pub struct UavSample<'a> {
    pub state: &'a PlantState,
    /// The formation error `h_i - F_i - n`.
    pub error: [f64; 3],
    pub telemetry: &'a ControllerTelemetry,
    pub command: &'a Command,
}

/// A per-UAV column: the CSV names it `<name>_<i>`.
pub struct Column {
    pub name: &'static str,
    pub value: fn(&UavSample) -> f64,
}

const fn col(name: &'static str, value: fn(&UavSample) -> f64) -> Column {
    Column { name, value }
}

/// The per-UAV columns, in the order of the file.
pub const PER_UAV: [Column; 24] = [
    col("x", |s| s.state.position[0]),
    col("y", |s| s.state.position[1]),
    col("z", |s| s.state.position[2]),
    col("vx", |s| s.state.velocity[0]),
    col("vy", |s| s.state.velocity[1]),
    col("vz", |s| s.state.velocity[2]),
    col("phi", |s| s.state.attitude[0]),
    col("theta", |s| s.state.attitude[1]),
    col("psi", |s| s.state.attitude[2]),
    col("ex", |s| s.error[0]),
    col("ey", |s| s.error[1]),
    col("ez", |s| s.error[2]),
    col("e", |s| norm3(s.error)),
    col("eps_phi", |s| s.telemetry.eps[0]),
    col("eps_theta", |s| s.telemetry.eps[1]),
    col("eps_psi", |s| s.telemetry.eps[2]),
    col("Us", |s| s.command.thrust),
    col("Up", |s| s.command.torque[0]),
    col("Uq", |s| s.command.torque[1]),
    col("Ur", |s| s.command.torque[2]),
    col("W1", |s| s.state.rotor_speeds[0]),
    col("W2", |s| s.state.rotor_speeds[1]),
    col("W3", |s| s.state.rotor_speeds[2]),
    col("W4", |s| s.state.rotor_speeds[3]),
];

/// A column of the whole swarm, after every UAV's.
pub struct SwarmColumn {
    pub name: &'static str,
    pub value: fn(&SwarmFrame) -> f64,
}

/// The swarm's columns, in the order of the file: the closest pair of the tick's collision
/// envelopes (`[safety]`), its normalised separation (below 1 they overlap; `inf` for one
/// UAV) and its two UAVs (1-based, the smaller first; 0 for one UAV).
pub const SWARM: [SwarmColumn; 3] = [
    SwarmColumn {
        name: "closest_separation",
        value: |f| f.closest.separation,
    },
    SwarmColumn {
        name: "closest_a",
        value: |f| f64::from(f.closest.pair[0]),
    },
    SwarmColumn {
        name: "closest_b",
        value: |f| f64::from(f.closest.pair[1]),
    },
];

/// The position of the column `name` in [`PER_UAV`] (a compile error if there is none).
const fn index(name: &str) -> usize {
    let mut k = 0;
    while k < PER_UAV.len() {
        if eq(PER_UAV[k].name.as_bytes(), name.as_bytes()) {
            return k;
        }
        k += 1;
    }
    panic!("no such column")
}

const fn eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut k = 0;
    while k < a.len() {
        if a[k] != b[k] {
            return false;
        }
        k += 1;
    }
    true
}

/// Index of each quantity the figures read, in [`PER_UAV`].
pub mod q {
    use super::index;
    pub const X: usize = index("x");
    pub const Y: usize = index("y");
    pub const Z: usize = index("z");
    pub const EX: usize = index("ex");
    pub const EY: usize = index("ey");
    pub const E: usize = index("e");
    pub const EPS_PHI: usize = index("eps_phi");
    pub const US: usize = index("Us");
    pub const W1: usize = index("W1");
}

/// The header of a file with `uavs` UAVs.
pub fn header(uavs: usize) -> Vec<String> {
    let mut h: Vec<String> = LEADING.map(String::from).to_vec();
    for i in 1..=uavs {
        h.extend(PER_UAV.iter().map(|c| format!("{}_{i}", c.name)));
    }
    h.extend(SWARM.iter().map(|c| c.name.to_owned()));
    h
}

/// The number of values in a row of a file with `uavs` UAVs.
pub fn width(uavs: usize) -> usize {
    LEADING.len() + uavs * PER_UAV.len() + SWARM.len()
}

/// The row of `frame`, in the order of [`header`], into `out` (cleared first): what
/// `timeseries.csv` writes and the figures reduce, from one table.
pub fn row(frame: &SwarmFrame, monitor: &SwarmMonitor, out: &mut Vec<f64>) {
    out.clear();
    out.push(frame.t);
    out.extend_from_slice(&frame.reference.n);
    for i in 0..frame.states.len() {
        let sample = UavSample {
            state: &frame.states[i],
            error: monitor.error(frame, i),
            telemetry: &frame.telemetry[i],
            command: &frame.commands[i],
        };
        out.extend(PER_UAV.iter().map(|c| (c.value)(&sample)));
    }
    out.extend(SWARM.iter().map(|c| (c.value)(frame)));
}
