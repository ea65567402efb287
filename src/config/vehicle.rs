use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// The vehicle's true parameters (only the plant reads them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass (kg).
    pub mass: f64,
    /// Moments of inertia `J_x, J_y, J_z` (kg m^2).
    pub inertia: [f64; 3],
    /// Arm length `l` (m).
    pub arm_length: f64,
    /// Thrust coefficient `b`.
    pub thrust_coefficient: f64,
    /// Drag-torque coefficient `d`.
    pub drag_coefficient: f64,
    /// Rotor inertia `J_r` (kg m^2).
    pub rotor_inertia: f64,
    /// Translational drag `d_x, d_y, d_z`.
    pub translational_drag: [f64; 3],
    /// Rotational drag `d_phi, d_theta, d_psi`.
    pub rotational_drag: [f64; 3],
    /// Rotor speed limits (rad/s).
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
    /// How the mixer meets the rotor limits (`"clamp"`, the paper's plant, by default).
    #[serde(default)]
    pub mixer: MixerKind,
}

/// The vehicle's control allocation when a command asks more than the rotors can give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixerKind {
    /// Each rotor clamped on its own (docs/model.md §7): yaw can take roll/pitch authority.
    #[default]
    Clamp,
    /// Desaturation by priority, as flight stacks allocate (PX4's control allocation): roll
    /// and pitch first, then collective thrust, yaw last and only with what is left.
    Priority,
}

/// A per-UAV override: any subset of the vehicle parameters.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleOverride {
    pub uav: usize,
    pub mass: Option<f64>,
    pub inertia: Option<[f64; 3]>,
    pub arm_length: Option<f64>,
    pub thrust_coefficient: Option<f64>,
    pub drag_coefficient: Option<f64>,
    pub rotor_inertia: Option<f64>,
    pub translational_drag: Option<[f64; 3]>,
    pub rotational_drag: Option<[f64; 3]>,
    pub rotor_speed_min: Option<f64>,
    pub rotor_speed_max: Option<f64>,
}

/// The vehicles: one default, and per-UAV overrides of it (a heterogeneous swarm).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    pub default: VehicleParams,
    #[serde(default)]
    pub overrides: Vec<VehicleOverride>,
}

impl VehicleSection {
    /// The default vehicle and the override ids. The overridden values are checked on the
    /// vehicles they make ([`VehicleSection::resolve`]).
    pub(super) fn validate(&self, v: &Validator, uavs: usize) -> Result<(), ConfigError> {
        section!(v, self.default)?;
        let (key, overrides) = field!(self.overrides);
        for (k, o) in overrides.iter().enumerate() {
            if o.uav == 0 || o.uav > uavs {
                return Err(v.at(format_args!("{key}[{k}]")).invalid(
                    field!(o.uav).0,
                    format!("UAV id {} out of range 1..={uavs}", o.uav),
                ));
            }
        }
        Ok(())
    }

    /// Vehicle parameters per UAV (index `i - 1`), overrides applied and each vehicle checked;
    /// an error names the UAV, as in `vehicle (UAV 3).mass`.
    pub(super) fn resolve(
        &self,
        v: &Validator,
        uavs: usize,
    ) -> Result<Vec<VehicleParams>, ConfigError> {
        (1..=uavs)
            .map(|uav| {
                let p = self.vehicle_of(uav);
                p.validate(&v.noted(format_args!("(UAV {uav})")))?;
                Ok(p)
            })
            .collect()
    }

    /// The default with every override for `uav` applied, in the file's order.
    fn vehicle_of(&self, uav: usize) -> VehicleParams {
        let mut p = self.default;
        for o in self.overrides.iter().filter(|o| o.uav == uav) {
            macro_rules! apply {
                ($($f:ident),*) => { $( if let Some(x) = o.$f { p.$f = x; } )* };
            }
            apply!(
                mass,
                inertia,
                arm_length,
                thrust_coefficient,
                drag_coefficient,
                rotor_inertia,
                translational_drag,
                rotational_drag,
                rotor_speed_min,
                rotor_speed_max
            );
        }
        p
    }
}

impl VehicleParams {
    /// Physical values: masses, inertias, lengths and thrust/drag-torque coefficients strictly
    /// positive, drags and the rotor inertia non-negative, a non-empty rotor speed range.
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.mass))?;
        v.all_positive(field!(self.inertia))?;
        v.positive(field!(self.arm_length))?;
        v.positive(field!(self.thrust_coefficient))?;
        v.positive(field!(self.drag_coefficient))?;
        v.non_negative(field!(self.rotor_inertia))?;
        v.all_non_negative(field!(self.translational_drag))?;
        v.all_non_negative(field!(self.rotational_drag))?;
        let (min, max) = (field!(self.rotor_speed_min), field!(self.rotor_speed_max));
        v.non_negative(min)?;
        v.positive(max)?;
        if min.1 >= max.1 {
            return Err(v.invalid(max.0, format!("must be greater than {}", min.0)));
        }
        Ok(())
    }
}
