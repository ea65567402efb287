//! Known functions of time shared by every process: the desired trajectory `n(t)` and yaw
//! `psi_0(t)`, the formation `F_i(t)`, the robust-term width `delta(t)`, and the disturbances
//! (which only the plant applies).

pub mod clearance;
mod delta;
mod disturbance;
mod feasibility;
mod formation;
mod trajectory;

pub use delta::DeltaSchedule;
pub use disturbance::{Disturbance, DisturbanceSample};
pub use feasibility::Feasibility;
pub use formation::{Formation, FormationPoint};
pub use trajectory::{DesiredTrajectory, PeakMotion};
