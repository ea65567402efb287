//! Before flying: whether the formation's slots, the starting positions and the straight
//! lines between them keep the collision envelopes (`[safety]`) apart. `quadswarm check` and
//! `run` print it; a formation whose slots overlap is refused when the scenario is loaded.

use crate::Scenario;
use crate::config::FormationSection;
use crate::safety::{SeparationScan, separation};

use super::{DesiredTrajectory, Formation};

/// The most crossing start-to-slot lines `check` lists.
pub const CROSSINGS_LISTED: usize = 8;

/// What a scenario's places look like before it flies.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// The closest two slots over the run (a formation whose slots overlap does not load).
    pub slots: Option<Close>,
    /// The closest two starting positions.
    pub starts: Option<Close>,
    /// The start-to-slot lines that cross within an envelope, closest first.
    pub crossings: Vec<Close>,
    /// How many lines cross in all (only the first [`CROSSINGS_LISTED`] are kept).
    pub crossing_count: usize,
}

impl Clearance {
    pub fn of(s: &Scenario) -> Self {
        let r = &s.envelopes;
        let n0 = DesiredTrajectory::new(&s.spec.trajectory)
            .reference(0, 0.0)
            .n;
        let shape = Formation::new(&s.spec.formation, s.uavs());
        let slots0: Vec<[f64; 3]> = (0..s.uavs())
            .map(|i| {
                let f = shape.at(i, 0.0).f;
                std::array::from_fn(|l| n0[l] + f[l])
            })
            .collect();
        let starts = &s.spec.initial.positions;
        let all = crossing_paths(starts, &slots0, r, usize::MAX);
        Self {
            slots: closest_slots(&s.spec.formation, r, s.spec.duration),
            starts: closest_starts(starts, r),
            crossing_count: all.len(),
            crossings: all.into_iter().take(CROSSINGS_LISTED).collect(),
        }
    }

    /// Every warning, in words (empty when the places keep the envelopes apart).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(c) = self.slots.filter(|c| c.separation < CLEARANCE_WARNING) {
            out.push(format!(
                "the slots of UAVs {} and {} come to {:.2} of the distance at which their \
                 collision envelopes touch (t = {:.1} s): little room to hold the formation",
                c.pair[0], c.pair[1], c.separation, c.at
            ));
        }
        if let Some(c) = self.starts.filter(|c| c.separation < CLEARANCE_WARNING) {
            let what = if c.separation < 1.0 {
                "overlap: the run starts in a collision"
            } else {
                "are close to touching"
            };
            out.push(format!(
                "UAVs {} and {} start {:.2} of the touching distance apart: their collision \
                 envelopes {what}",
                c.pair[0], c.pair[1], c.separation
            ));
        }
        if self.crossing_count > 0 {
            let pairs: Vec<String> = self
                .crossings
                .iter()
                .map(|c| {
                    format!(
                        "{}-{} ({:.0}% of the way)",
                        c.pair[0],
                        c.pair[1],
                        100.0 * c.at
                    )
                })
                .collect();
            out.push(format!(
                "{} pair{} of straight lines from start to slot cross within their collision \
                 envelopes: {}{}",
                self.crossing_count,
                if self.crossing_count == 1 { "" } else { "s" },
                pairs.join(", "),
                if self.crossing_count > self.crossings.len() {
                    ", ..."
                } else {
                    ""
                }
            ));
        }
        out
    }

    /// One paragraph for `quadswarm check`.
    pub fn describe(&self) -> String {
        let near = |c: Option<Close>| {
            c.map_or("-".to_string(), |c| {
                format!(
                    "UAVs {} and {} at {:.2}",
                    c.pair[0], c.pair[1], c.separation
                )
            })
        };
        let warnings = self.warnings();
        format!(
            "clearance (normalised separation of the collision envelopes, 1 = touching): \
             closest slots {}, closest starts {}, {} crossing start-to-slot line{}: {}",
            near(self.slots),
            near(self.starts),
            self.crossing_count,
            if self.crossing_count == 1 { "" } else { "s" },
            if warnings.is_empty() {
                "clear".to_string()
            } else {
                format!("WARNING: {}", warnings.join("; "))
            }
        )
    }
}

/// Below this normalised separation two places are "closer than the envelopes allow" with
/// room to spare: a warning, not a refusal (the safety layer keeps vehicles this far apart).
pub const CLEARANCE_WARNING: f64 = 1.25;

/// The closest two places of a kind came (normalised separation, 1-based UAVs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Close {
    pub separation: f64,
    pub pair: [u32; 2],
    /// When (s into the run, for slots; the fraction of the way, for start-to-slot lines).
    pub at: f64,
}

/// The closest the slots `F_i(t)` come over the run (or over one turn of a rotating
/// formation, which repeats): sampled at 720 instants.
pub fn closest_slots(
    formation: &FormationSection,
    radii: &[[f64; 3]],
    duration: f64,
) -> Option<Close> {
    let n = radii.len();
    let f = Formation::new(formation, n);
    let turn = if formation.rate != 0.0 && formation.radius != 0.0 {
        (std::f64::consts::TAU / formation.rate.abs()).min(duration)
    } else {
        0.0
    };
    let samples = if turn > 0.0 { 720 } else { 1 };
    let mut scan = SeparationScan::new(radii.to_vec());
    let mut overlapping = vec![false; n];
    let mut positions = vec![[0.0; 3]; n];
    let mut best: Option<Close> = None;
    for k in 0..samples {
        let t = turn * k as f64 / samples as f64;
        for (i, p) in positions.iter_mut().enumerate() {
            *p = f.at(i, t).f;
        }
        let c = scan.scan(&positions, &mut overlapping);
        // Ties (a rigid rotation keeps every distance) go to the earliest instant.
        if c.pair[0] != 0 && best.is_none_or(|b| c.separation < b.separation * (1.0 - 1e-9)) {
            best = Some(Close {
                separation: c.separation,
                pair: c.pair,
                at: t,
            });
        }
    }
    best
}

/// The closest two starting positions.
pub fn closest_starts(starts: &[[f64; 3]], radii: &[[f64; 3]]) -> Option<Close> {
    let mut overlapping = vec![false; starts.len()];
    let c = SeparationScan::new(radii.to_vec()).scan(starts, &mut overlapping);
    (c.pair[0] != 0).then_some(Close {
        separation: c.separation,
        pair: c.pair,
        at: 0.0,
    })
}

/// Every pair whose straight lines from start to slot, flown at the same pace, bring their
/// envelopes to overlap, closest first (at most `limit` of them).
pub fn crossing_paths(
    starts: &[[f64; 3]],
    slots: &[[f64; 3]],
    radii: &[[f64; 3]],
    limit: usize,
) -> Vec<Close> {
    let n = starts.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            // The pair's offset moves from d0 to d1 along a line; in the envelope's scaled
            // coordinates its closest point to the origin is a quadratic's minimum.
            let r: [f64; 3] = std::array::from_fn(|k| radii[i][k] + radii[j][k]);
            let d0: [f64; 3] = std::array::from_fn(|k| (starts[i][k] - starts[j][k]) / r[k]);
            let d1: [f64; 3] = std::array::from_fn(|k| (slots[i][k] - slots[j][k]) / r[k]);
            let dd: [f64; 3] = std::array::from_fn(|k| d1[k] - d0[k]);
            let a: f64 = dd.iter().map(|x| x * x).sum();
            let b: f64 = d0.iter().zip(&dd).map(|(x, y)| x * y).sum();
            let tau = if a > 0.0 {
                (-b / a).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let at: [f64; 3] = std::array::from_fn(|k| d0[k] + tau * dd[k]);
            let s = separation(at, [0.5; 3], [0.5; 3]);
            if s < 1.0 && tau > 0.0 && tau < 1.0 {
                out.push(Close {
                    separation: s,
                    pair: [i as u32 + 1, j as u32 + 1],
                    at: tau,
                });
            }
        }
    }
    out.sort_by(|a, b| a.separation.total_cmp(&b.separation));
    out.truncate(limit);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(radius: f64, rate: f64) -> FormationSection {
        FormationSection {
            radius,
            phase: 0.0,
            rate,
            offsets: Vec::new(),
        }
    }

    #[test]
    fn slots_on_a_circle_are_a_chord_apart() {
        let r = vec![[0.3, 0.3, 0.75]; 6];
        // Six on a 1 m circle: neighbours 1 m apart, 0.6 m of envelope.
        let c = closest_slots(&circle(1.0, 0.1), &r, 100.0).unwrap();
        assert!((c.separation - 1.0 / 0.6).abs() < 1e-9, "{c:?}");
        // On a 0.25 m circle they overlap.
        assert!(
            closest_slots(&circle(0.25, 0.0), &r, 100.0)
                .unwrap()
                .separation
                < 1.0
        );
    }

    #[test]
    fn crossing_lines_are_found_and_parallel_ones_are_not() {
        let r = vec![[0.3, 0.3, 0.75]; 2];
        // Swapping places head on: they meet half way.
        let starts = [[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let slots = [[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]];
        let c = crossing_paths(&starts, &slots, &r, 8);
        assert_eq!(c.len(), 1);
        assert!((c[0].at - 0.5).abs() < 1e-12 && c[0].separation < 1e-12);
        // Side by side, 2 m apart, both moving up the y axis.
        let slots = [[-2.0, 5.0, 0.0], [2.0, 5.0, 0.0]];
        assert!(crossing_paths(&starts, &slots, &r, 8).is_empty());
    }
}
