use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// The formation `F_i(t)` of section 4, the offsets the swarm holds around the leader.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// Rotating circle `F_i = radius [cos(phase_i + rate t), sin(phase_i + rate t), 0]`,
    /// `phase_i = 2 pi i / N + phase`. Radius 0 disables it.
    #[serde(default)]
    pub radius: f64,
    #[serde(default)]
    pub phase: f64,
    #[serde(default)]
    pub rate: f64,
    /// Fixed offsets added to the circle, one per UAV (or none).
    #[serde(default)]
    pub offsets: Vec<[f64; 3]>,
}

impl FormationSection {
    pub(super) fn validate(&self, v: &Validator, uavs: usize) -> Result<(), ConfigError> {
        v.non_negative(field!(self.radius))?;
        v.finite(field!(self.phase))?;
        v.finite(field!(self.rate))?;
        v.per_uav(field!(self.offsets), uavs, false)
    }
}
