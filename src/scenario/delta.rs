use serde::{Deserialize, Serialize};

use crate::config::DeltaSection;

/// `delta(t) = max(delta0 exp(-rate t), floor)`, the width of the robust terms (11), (16).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeltaSchedule {
    delta0: f64,
    rate: f64,
    floor: f64,
}

impl DeltaSchedule {
    pub fn new(spec: &DeltaSection) -> Self {
        Self {
            delta0: spec.delta0,
            rate: spec.rate,
            floor: spec.floor,
        }
    }

    /// `(delta(t), delta'(t))`; on the floor the derivative is zero.
    pub fn at(&self, t: f64) -> (f64, f64) {
        let d = self.delta0 * (-self.rate * t).exp();
        if d > self.floor {
            (d, -self.rate * d)
        } else {
            (self.floor, 0.0)
        }
    }
}
