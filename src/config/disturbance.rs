use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// The external disturbances `w_h, w_v, w_m, w_n` of the model (only the plant applies them).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// Scale factors of `[w_h, w_v, w_m, w_n]`, for sensitivity studies (default 1).
    #[serde(default = "unit_scale")]
    pub scale: [f64; 4],
}

fn unit_scale() -> [f64; 4] {
    [1.0; 4]
}

impl Default for DisturbanceSection {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::None,
            scale: unit_scale(),
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    #[default]
    None,
    /// `w_h = w_v = 0.25 sin t cos t`, `w_m = w_n = 0.15 cos^2 t + 0.25 sin t` on every axis.
    Paper,
}

impl DisturbanceSection {
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.all_finite(field!(self.scale))
    }
}
