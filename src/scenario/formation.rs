use serde::{Deserialize, Serialize};

use crate::config::FormationSection;

/// `F_i(t)` with its first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationPoint {
    pub f: [f64; 3],
    pub f_dot: [f64; 3],
    pub f_ddot: [f64; 3],
}

/// The formation of section 4: a rotating circle
/// `F_i(t) = r [cos(2 pi i / N + phase + rate t), sin(..), 0]` plus a fixed offset per UAV.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Formation {
    spec: FormationSection,
    uavs: usize,
}

impl Formation {
    pub fn new(spec: &FormationSection, uavs: usize) -> Self {
        Self {
            spec: spec.clone(),
            uavs,
        }
    }

    /// `F_i(t)` for UAV index `i` (0-based; the paper's id is `i + 1`).
    pub fn at(&self, i: usize, t: f64) -> FormationPoint {
        let s = &self.spec;
        let id = (i + 1) as f64;
        let angle = 2.0 * std::f64::consts::PI * id / self.uavs as f64 + s.phase + s.rate * t;
        let (sn, cs) = angle.sin_cos();
        let (r, w) = (s.radius, s.rate);
        let offset = s.offsets.get(i).copied().unwrap_or([0.0; 3]);
        FormationPoint {
            f: [r * cs + offset[0], r * sn + offset[1], offset[2]],
            f_dot: [-r * w * sn, r * w * cs, 0.0],
            f_ddot: [-r * w * w * cs, -r * w * w * sn, 0.0],
        }
    }
}
