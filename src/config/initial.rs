use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// Initial states, one entry per UAV; velocities, attitudes and rates default to zero.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    pub positions: Vec<[f64; 3]>,
    #[serde(default)]
    pub velocities: Vec<[f64; 3]>,
    #[serde(default)]
    pub attitudes: Vec<[f64; 3]>,
}

impl InitialSection {
    pub(super) fn validate(&self, v: &Validator, uavs: usize) -> Result<(), ConfigError> {
        v.per_uav(field!(self.positions), uavs, true)?;
        v.per_uav(field!(self.velocities), uavs, false)?;
        let (key, attitudes) = field!(self.attitudes);
        v.per_uav((key, attitudes), uavs, false)?;
        // Past +-pi/2 in roll or pitch the thrust points down, and the Euler kinematics are
        // singular at pitch +-pi/2.
        if attitudes
            .iter()
            .any(|a| a[0].abs() >= FRAC_PI_2 || a[1].abs() >= FRAC_PI_2)
        {
            return Err(v.invalid(key, "roll and pitch must lie in (-pi/2, pi/2)"));
        }
        Ok(())
    }
}
