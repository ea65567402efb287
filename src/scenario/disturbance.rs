use serde::{Deserialize, Serialize};

use crate::config::DisturbanceKind;

/// The four disturbances of (3) and (29) at one time, the same on every axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DisturbanceSample {
    /// Added to `h'`.
    pub w_h: f64,
    /// Added to `v'`.
    pub w_v: f64,
    /// Added to the Euler-angle rates.
    pub w_m: f64,
    /// Added to the body-rate derivatives.
    pub w_n: f64,
}

/// The disturbance model; only the plant evaluates it (the controller never sees it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    kind: DisturbanceKind,
    scale: [f64; 4],
}

impl Disturbance {
    pub fn new(kind: DisturbanceKind) -> Self {
        Self::scaled(kind, [1.0; 4])
    }

    /// With scale factors on `[w_h, w_v, w_m, w_n]`.
    pub fn scaled(kind: DisturbanceKind, scale: [f64; 4]) -> Self {
        Self { kind, scale }
    }

    pub fn at(&self, t: f64) -> DisturbanceSample {
        match self.kind {
            DisturbanceKind::None => DisturbanceSample::default(),
            DisturbanceKind::Paper => {
                let (s, c) = t.sin_cos();
                let pos = 0.25 * s * c;
                let att = 0.15 * c * c + 0.25 * s;
                let k = self.scale;
                DisturbanceSample {
                    w_h: k[0] * pos,
                    w_v: k[1] * pos,
                    w_m: k[2] * att,
                    w_n: k[3] * att,
                }
            }
        }
    }
}
