use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// The convergence verdict.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckSection {
    /// Start of the window (s) over which the formation error is checked; it ends at `duration`.
    pub settle_time: f64,
    /// Each UAV's max formation error `|h_i - F_i - n|` over the window must stay below this (m).
    pub tolerance: f64,
    /// Also require the error to be falling: the max over the window's second half must not
    /// exceed the max over its first half.
    #[serde(default)]
    pub require_falling: bool,
    /// With `require_falling`: how much (m) the second half's max may exceed the first half's
    /// before the error counts as growing (a run settled at its numerical floor is flat).
    #[serde(default)]
    pub growth_allowance: f64,
    /// Divergence: stop the run when a formation error exceeds this (m).
    #[serde(default = "default_divergence_error")]
    pub divergence_error: f64,
    /// Divergence: stop the run when roll or pitch exceeds this (deg).
    #[serde(default = "default_divergence_tilt")]
    pub divergence_tilt_deg: f64,
}

fn default_divergence_error() -> f64 {
    50.0
}

fn default_divergence_tilt() -> f64 {
    85.0
}

impl CheckSection {
    /// `duration` is the run's length (s): the window must start before it ends.
    pub(super) fn validate(&self, v: &Validator, duration: f64) -> Result<(), ConfigError> {
        let settle_time = field!(self.settle_time);
        v.non_negative(settle_time)?;
        if self.settle_time >= duration {
            return Err(v.invalid(
                settle_time.0,
                format!("must be before the end of the run ({duration} s)"),
            ));
        }
        v.positive(field!(self.tolerance))?;
        v.non_negative(field!(self.growth_allowance))?;
        v.positive(field!(self.divergence_error))?;
        v.positive(field!(self.divergence_tilt_deg))
    }
}
