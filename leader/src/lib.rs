//! The virtual leader: publishes the desired trajectory `n(t)`, its derivatives and the desired
//! yaw `psi_0(t)` at every tick. Pure logic, no IPC.

use quadswarm::Scenario;
use quadswarm::messages::Reference;
use quadswarm::scenario::DesiredTrajectory;
use serde::{Deserialize, Serialize};

/// `VirtualLeader`: the reference generator of section 4.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VirtualLeader {
    trajectory: DesiredTrajectory,
    dt: f64,
}

impl VirtualLeader {
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            trajectory: DesiredTrajectory::new(&scenario.spec.trajectory),
            dt: scenario.dt(),
        }
    }

    /// `n, n', n'', psi_0, psi_0'` at tick `k`, time `t_k = k dt`.
    pub fn reference(&self, tick: u64) -> Reference {
        self.trajectory.reference(tick, tick as f64 * self.dt)
    }
}
