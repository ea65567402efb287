use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator, VehicleParams};

/// `[safety]`: each vehicle's collision envelope and what a run does when two overlap.
///
/// An envelope is an axis-aligned ellipsoid about the vehicle's centre, taller than it is wide
/// because a rotor's downwash reaches further below a vehicle than beside it (Crazyswarm flies
/// Crazyflies on radii 0.12, 0.12, 0.3 m). By default it is derived from the vehicle: the
/// horizontal radius is arm length plus propeller radius plus `margin`, the vertical radius
/// `downwash` times that.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySection {
    /// Added to arm length plus propeller radius (m).
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// Propeller radius as a fraction of the arm length (half the arm by default: on an X
    /// frame, adjacent propellers touch at `1/sqrt(2)`).
    #[serde(default = "default_propeller_ratio")]
    pub propeller_ratio: f64,
    /// Vertical radius over horizontal radius.
    #[serde(default = "default_downwash")]
    pub downwash: f64,
    /// Radii `[x, y, z]` (m) of every vehicle's envelope, instead of the derived ones.
    pub radii: Option<[f64; 3]>,
    /// Per-UAV radii, over the default or the derived ones.
    #[serde(default)]
    pub overrides: Vec<EnvelopeOverride>,
    /// What a run does when two envelopes first overlap: `"report"` flies on to the end and
    /// counts every tick in overlap; `"stop"` ends the run at that tick. Either way the
    /// verdict is COLLISION.
    #[serde(default)]
    pub on_collision: OnCollision,
}

/// One UAV's envelope radii.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeOverride {
    pub uav: usize,
    pub radii: [f64; 3],
}

/// What happens at the first overlap of two envelopes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnCollision {
    /// Fly on and report: the summary counts every tick in overlap, per UAV.
    #[default]
    Report,
    /// End the run at the tick of the first overlap.
    Stop,
}

fn default_margin() -> f64 {
    0.05
}
fn default_propeller_ratio() -> f64 {
    0.5
}
fn default_downwash() -> f64 {
    2.5
}

impl Default for SafetySection {
    fn default() -> Self {
        Self {
            margin: default_margin(),
            propeller_ratio: default_propeller_ratio(),
            downwash: default_downwash(),
            radii: None,
            overrides: Vec::new(),
            on_collision: OnCollision::default(),
        }
    }
}

impl SafetySection {
    /// Whether the section is as if absent (it is then not written out).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    pub(super) fn validate(&self, v: &Validator, uavs: usize) -> Result<(), ConfigError> {
        v.non_negative(field!(self.margin))?;
        v.non_negative(field!(self.propeller_ratio))?;
        v.positive(field!(self.downwash))?;
        if let Some(r) = &self.radii {
            v.all_positive((field!(self.radii).0, r.as_slice()))?;
        }
        let (key, overrides) = field!(self.overrides);
        for (k, o) in overrides.iter().enumerate() {
            let at = v.at(format_args!("{key}[{k}]"));
            if o.uav == 0 || o.uav > uavs {
                return Err(at.invalid(
                    field!(o.uav).0,
                    format!("must name a UAV of the swarm (1..={uavs}), got {}", o.uav),
                ));
            }
            at.all_positive((field!(o.radii).0, o.radii.as_slice()))?;
        }
        Ok(())
    }

    /// The envelope radii `[x, y, z]` (m) of UAV `uav` (1-based) flying `vehicle`.
    pub fn radii_of(&self, uav: usize, vehicle: &VehicleParams) -> [f64; 3] {
        if let Some(o) = self.overrides.iter().rev().find(|o| o.uav == uav) {
            return o.radii;
        }
        if let Some(r) = self.radii {
            return r;
        }
        let horizontal = vehicle.arm_length * (1.0 + self.propeller_ratio) + self.margin;
        [horizontal, horizontal, self.downwash * horizontal]
    }
}
