use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// Every gain of docs/model.md §3, §5, §6.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub k_h: f64,
    pub k_v: f64,
    pub lambda_h: f64,
    pub lambda_v: f64,
    pub lambda_theta: f64,
    pub k_m: f64,
    pub k_n: f64,
    pub lambda_m: f64,
    pub lambda_n: f64,
    pub lambda_phi: f64,
    pub eps1: f64,
    pub eps2: f64,
    /// Which time derivative of `alpha` the position controller (16) uses.
    #[serde(default)]
    pub alpha_derivative: AlphaDerivative,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaDerivative {
    /// The chain rule through `chi`, including the formation terms `F_i, F_j, F_i'`.
    #[default]
    Full,
    /// Exactly the terms the paper lists under (16).
    Paper,
}

/// `delta(t) = max(delta0 exp(-rate t), floor)`: the width of the robust terms' smooth sign.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeltaSection {
    pub delta0: f64,
    pub rate: f64,
    #[serde(default)]
    pub floor: f64,
}

impl Gains {
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        // The feedback gains and the first sign gain act in every loop: strictly positive.
        [
            field!(self.k_h),
            field!(self.k_v),
            field!(self.k_m),
            field!(self.k_n),
            field!(self.eps1),
        ]
        .into_iter()
        .try_for_each(|gain| v.positive(gain))?;
        // Adaptation rates and the sign gain may be zero (adaptation off), never negative.
        [
            field!(self.lambda_h),
            field!(self.lambda_v),
            field!(self.lambda_theta),
            field!(self.lambda_m),
            field!(self.lambda_n),
            field!(self.lambda_phi),
            field!(self.eps2),
        ]
        .into_iter()
        .try_for_each(|rate| v.non_negative(rate))
    }
}

impl DeltaSection {
    /// Checked where it is written: `delta`, or the attitude loop's `remedies.attitude_delta`.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.delta0))?;
        v.non_negative(field!(self.rate))?;
        v.non_negative(field!(self.floor))
    }
}
