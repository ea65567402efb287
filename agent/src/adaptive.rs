//! One adaptive parameter estimate with the paper's update law plus the optional remedies
//! (sigma-modification leakage and projection onto a box).

use serde::{Deserialize, Serialize};

/// An estimate `x` updated by explicit Euler: `x' = rate * regressor - sigma * x`, then
/// projected onto `[lower, upper]` (docs/model.md §9.1: one Euler step per tick).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveEstimate {
    pub value: f64,
    rate: f64,
    leakage: f64,
    lower: f64,
    upper: f64,
}

impl AdaptiveEstimate {
    /// `bound`: projection onto `[-bound, bound]` (`[0, bound]` if `non_negative`).
    pub fn new(rate: f64, leakage: Option<f64>, bound: Option<f64>, non_negative: bool) -> Self {
        let upper = bound.unwrap_or(f64::INFINITY);
        let lower = if non_negative { 0.0 } else { -upper };
        Self {
            value: 0.0,
            rate,
            leakage: leakage.unwrap_or(0.0),
            lower,
            upper,
        }
    }

    /// `x'` for the given regressor (the bracket of (13), (19), (36), (43)).
    pub fn derivative(&self, regressor: f64) -> f64 {
        self.rate * regressor - self.leakage * self.value
    }

    pub fn euler_step(&mut self, derivative: f64, dt: f64) {
        self.value = (self.value + dt * derivative).clamp(self.lower, self.upper);
    }
}
