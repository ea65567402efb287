use serde::{Deserialize, Serialize};

use super::{ConfigError, Field, Validator};

/// The leader's reference: the desired trajectory `n(t)` and yaw `psi_0(t)`.
// No `deny_unknown_fields` here: serde cannot combine it with `flatten`; the flattened
// `PathSpec` rejects unknown keys instead.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrajectorySection {
    #[serde(flatten)]
    pub path: PathSpec,
    pub yaw: YawSpec,
}

/// The desired trajectory `n(t)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathSpec {
    /// Per-axis polynomial coefficients `c0 + c1 t + c2 t^2 + ...`.
    Polynomial {
        x: Vec<f64>,
        y: Vec<f64>,
        z: Vec<f64>,
    },
    Hover {
        position: [f64; 3],
    },
    /// Horizontal circle `center + radius [cos(omega t), sin(omega t), 0]`.
    Circle {
        center: [f64; 3],
        radius: f64,
        omega: f64,
    },
    /// A circle that climbs at `climb_rate` (m/s).
    Helix {
        center: [f64; 3],
        radius: f64,
        omega: f64,
        climb_rate: f64,
    },
    /// A horizontal figure-eight, the lemniscate of Gerono:
    /// `center + radius [sin(omega t), sin(omega t) cos(omega t), 0]`, `2 radius` wide and
    /// `radius` deep; peak speed `sqrt(2) radius omega` (at the crossing), peak acceleration
    /// `17/8 radius omega^2`.
    Lemniscate {
        center: [f64; 3],
        radius: f64,
        omega: f64,
    },
}

/// The desired yaw `psi_0(t) = initial + rate t`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawSpec {
    #[serde(default)]
    pub initial: f64,
    #[serde(default)]
    pub rate: f64,
}

impl TrajectorySection {
    /// The path's keys sit in the section itself (it is flattened), the yaw's under `yaw`.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        self.path.validate(v)?;
        section!(v, self.yaw)
    }
}

impl PathSpec {
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        match self {
            Self::Polynomial { x, y, z } => [field!(x), field!(y), field!(z)]
                .into_iter()
                .try_for_each(|(axis, c)| v.all_finite((axis, c))),
            Self::Hover { position } => v.all_finite(field!(position)),
            Self::Circle {
                center,
                radius,
                omega,
            } => Self::circle(v, field!(center), field!(radius), field!(omega)),
            Self::Lemniscate {
                center,
                radius,
                omega,
            } => Self::circle(v, field!(center), field!(radius), field!(omega)),
            Self::Helix {
                center,
                radius,
                omega,
                climb_rate,
            } => {
                Self::circle(v, field!(center), field!(radius), field!(omega))?;
                v.finite(field!(climb_rate))
            }
        }
    }

    /// The centre, size and rate a `circle`, a `helix` and a `lemniscate` share.
    fn circle(
        v: &Validator,
        (center, xs): Field<[f64; 3]>,
        radius: Field<f64>,
        omega: Field<f64>,
    ) -> Result<(), ConfigError> {
        v.all_finite((center, xs))?;
        v.non_negative(radius)?;
        v.finite(omega)
    }
}

impl YawSpec {
    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.finite(field!(self.initial))?;
        v.finite(field!(self.rate))
    }
}
