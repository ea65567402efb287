//! How close the vehicles come: the normalised separation of two collision envelopes
//! (`[safety]`), and the closest pair of a whole swarm in one sort-and-sweep.
//!
//! Two envelopes with radii `a` and `b` (axis-aligned ellipsoids about the centres) are tested
//! on the ellipsoid with the summed radii `a + b` about one centre: the pair's *normalised
//! separation* is `|(p_i - p_j) ./ (a + b)|`, below 1 when the envelopes overlap. For envelopes
//! of one shape (the same radii, or radii in proportion) that is exactly the overlap test;
//! for envelopes of different shapes it is the test on the largest ellipsoid inside their
//! Minkowski sum, which can miss an overlap only in a diagonal direction and only by the
//! difference of the shapes.
//!
//! Every runtime computes it from the same states in the same order (the orchestrator's frame
//! of each tick), so it is the same bits in process, as threads, over processes and across
//! hosts.

use crate::messages::{Contact, TRAFFIC_CAPACITY, Traffic};

/// The normalised separation of two envelopes whose centres are `d = p_i - p_j` apart.
pub fn separation(d: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let q = [
        d[0] / (a[0] + b[0]),
        d[1] / (a[1] + b[1]),
        d[2] / (a[2] + b[2]),
    ];
    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()
}

/// How deep (m) two envelopes `d` apart overlap along the line of their centres (0 if they do
/// not): the summed envelope's reach in that direction less the centres' distance.
pub fn depth(d: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let s = separation(d, a, b);
    if s >= 1.0 {
        return 0.0;
    }
    let distance = norm(d);
    if s > 0.0 {
        distance * (1.0 / s - 1.0)
    } else {
        (0..3).map(|k| a[k] + b[k]).fold(f64::INFINITY, f64::min)
    }
}

fn norm(d: [f64; 3]) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The closest pair of a swarm at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Closest {
    /// Its normalised separation (below 1: the envelopes overlap; infinite for fewer than two
    /// vehicles).
    pub separation: f64,
    /// The two UAVs (1-based, the smaller first; `[0, 0]` for fewer than two vehicles).
    pub pair: [u32; 2],
    /// The distance of their centres (m).
    pub distance: f64,
    /// How deep their envelopes overlap (m), 0 if they do not.
    pub depth: f64,
}

impl Closest {
    /// No pair at all.
    pub const NONE: Closest = Closest {
        separation: f64::INFINITY,
        pair: [0, 0],
        distance: f64::INFINITY,
        depth: 0.0,
    };

    pub fn overlaps(&self) -> bool {
        self.separation < 1.0
    }

    /// The pair `(i, j)` (0-based, `i < j`) at `positions`.
    fn of(positions: &[[f64; 3]], radii: &[[f64; 3]], i: usize, j: usize, s: f64) -> Self {
        let d = sub(positions[i], positions[j]);
        Closest {
            separation: s,
            pair: [i as u32 + 1, j as u32 + 1],
            distance: norm(d),
            depth: depth(d, radii[i], radii[j]),
        }
    }
}

/// The closest pair of a scan so far, and who overlaps: what both scans do with each pair.
struct PairScan<'a> {
    positions: &'a [[f64; 3]],
    radii: &'a [[f64; 3]],
    overlapping: &'a mut [bool],
    /// `(separation, i, j)`; `usize::MAX` before the first pair.
    best: (f64, usize, usize),
}

impl<'a> PairScan<'a> {
    fn new(positions: &'a [[f64; 3]], radii: &'a [[f64; 3]], overlapping: &'a mut [bool]) -> Self {
        overlapping.iter_mut().for_each(|o| *o = false);
        Self {
            positions,
            radii,
            overlapping,
            best: (f64::INFINITY, usize::MAX, usize::MAX),
        }
    }

    /// Pair `(i, j)`, `i < j`. Ties go to the smaller pair, so that any scan order finds the
    /// same one.
    fn consider(&mut self, i: usize, j: usize) {
        let p = self.positions;
        let s = separation(sub(p[i], p[j]), self.radii[i], self.radii[j]);
        if s < 1.0 {
            self.overlapping[i] = true;
            self.overlapping[j] = true;
        }
        let b = self.best;
        if s < b.0 || (s == b.0 && (i, j) < (b.1, b.2)) {
            self.best = (s, i, j);
        }
    }

    fn closest(&self) -> Closest {
        match self.best {
            (_, usize::MAX, _) => Closest::NONE,
            (s, i, j) => Closest::of(self.positions, self.radii, i, j, s),
        }
    }
}

/// Every pair, for reference (tests) and for swarms too small to sort.
pub fn closest_all_pairs(
    positions: &[[f64; 3]],
    radii: &[[f64; 3]],
    overlapping: &mut [bool],
) -> Closest {
    let mut pairs = PairScan::new(positions, radii, overlapping);
    for i in 0..positions.len() {
        for j in i + 1..positions.len() {
            pairs.consider(i, j);
        }
    }
    pairs.closest()
}

/// The closest pair of a swarm, by sort-and-sweep along x: after sorting the centres by x, a
/// pair further apart in x than the largest summed x radius times the separation sought
/// cannot be closer, so each vehicle is compared only with the few that follow it within that
/// band. The same pair, the same bits, as [`closest_all_pairs`].
#[derive(Debug, Clone)]
pub struct SeparationScan {
    radii: Vec<[f64; 3]>,
    /// The largest summed x radius of any pair.
    max_pair_x: f64,
    order: Vec<usize>,
}

impl SeparationScan {
    pub fn new(radii: Vec<[f64; 3]>) -> Self {
        let max_x = radii.iter().map(|r| r[0]).fold(0.0, f64::max);
        Self {
            order: (0..radii.len()).collect(),
            max_pair_x: max_x + max_x,
            radii,
        }
    }

    pub fn radii(&self) -> &[[f64; 3]] {
        &self.radii
    }

    /// The closest pair at `positions` (one per vehicle), and in `overlapping` whether each
    /// vehicle's envelope overlaps another's.
    pub fn scan(&mut self, positions: &[[f64; 3]], overlapping: &mut [bool]) -> Closest {
        let n = positions.len();
        assert_eq!(n, self.radii.len(), "one position per envelope");
        let mut pairs = PairScan::new(positions, &self.radii, overlapping);
        if n < 2 {
            return Closest::NONE;
        }
        // NaN positions sort last and compare with nothing; the monitor reports them.
        self.order
            .sort_unstable_by(|&a, &b| positions[a][0].total_cmp(&positions[b][0]).then(a.cmp(&b)));
        for (k, &a) in self.order.iter().enumerate() {
            for &b in &self.order[k + 1..] {
                // Every pair from here on is at least this far apart (normalised); stop once
                // that is past both the best so far and the overlap bound (a hair of slack
                // covers the rounding of the square root).
                let bound = (positions[b][0] - positions[a][0]) / self.max_pair_x;
                if bound > pairs.best.0.max(1.0) * (1.0 + 1e-12) {
                    break;
                }
                pairs.consider(a.min(b), a.max(b));
            }
        }
        pairs.closest()
    }
}

/// What each vehicle senses of the others (`remedies.safety_filter`): the ground station's
/// picture of the traffic, as a ground radar would track it. For every vehicle, the others
/// whose centres are within `range`, nearest first (ties to the smaller id), at most
/// [`TRAFFIC_CAPACITY`] of them, with their envelopes, relative to it. It is built from the
/// states the radar was last told (a tick old when the traffic is sent), a pure function of
/// them, so every runtime sends the same bits.
#[derive(Debug, Clone)]
pub struct TrafficRadar {
    radii: Vec<[f64; 3]>,
    range: f64,
    positions: Vec<[f64; 3]>,
    velocities: Vec<[f64; 3]>,
    order: Vec<usize>,
    near: Vec<(f64, usize)>,
}

impl TrafficRadar {
    /// The radar of a scenario with the safety layer (`None` without it), knowing where the
    /// vehicles were placed and how they moved at the start (`[initial]`): what the traffic
    /// of tick 0 is built from.
    pub fn of(s: &crate::Scenario) -> Option<Self> {
        let f = s.spec.remedies.safety_filter?;
        let init = &s.spec.initial;
        let velocities = (0..s.uavs())
            .map(|i| init.velocities.get(i).copied().unwrap_or([0.0; 3]))
            .collect();
        Some(Self::new(
            s.envelopes.clone(),
            f.range,
            init.positions.clone(),
            velocities,
        ))
    }

    /// A radar over vehicles of envelopes `radii` last seen at `positions` moving at
    /// `velocities`.
    pub fn new(
        radii: Vec<[f64; 3]>,
        range: f64,
        positions: Vec<[f64; 3]>,
        velocities: Vec<[f64; 3]>,
    ) -> Self {
        assert!(positions.len() == radii.len() && velocities.len() == radii.len());
        Self {
            order: (0..radii.len()).collect(),
            near: Vec::new(),
            radii,
            range,
            positions,
            velocities,
        }
    }

    /// Tracks vehicle `i` (0-based) at `position`, moving at `velocity`.
    pub fn track(&mut self, i: usize, position: [f64; 3], velocity: [f64; 3]) {
        self.positions[i] = position;
        self.velocities[i] = velocity;
    }

    /// The traffic of tick `tick` for every vehicle (`out[i]` for UAV `i + 1`), from the
    /// states last tracked.
    pub fn picture(&mut self, tick: u64, out: &mut [Traffic]) {
        let (positions, velocities) = (&self.positions, &self.velocities);
        self.order
            .sort_unstable_by(|&a, &b| positions[a][0].total_cmp(&positions[b][0]).then(a.cmp(&b)));
        let range2 = self.range * self.range;
        for (k, &i) in self.order.iter().enumerate() {
            self.near.clear();
            let within = |j: usize| {
                let d = sub(positions[j], positions[i]);
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                (d2 <= range2).then_some((d2, j))
            };
            for &j in self.order[k + 1..].iter() {
                if positions[j][0] - positions[i][0] > self.range {
                    break;
                }
                self.near.extend(within(j));
            }
            for &j in self.order[..k].iter().rev() {
                if positions[i][0] - positions[j][0] > self.range {
                    break;
                }
                self.near.extend(within(j));
            }
            self.near
                .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let t = &mut out[i];
            *t = Traffic {
                tick,
                uav: i as u32 + 1,
                count: self.near.len().min(TRAFFIC_CAPACITY) as u32,
                ..Traffic::default()
            };
            for (c, &(_, j)) in t.contacts.iter_mut().zip(&self.near) {
                *c = Contact {
                    uav: j as u32 + 1,
                    _pad: 0,
                    position: sub(positions[j], positions[i]),
                    velocity: sub(velocities[j], velocities[i]),
                    radii: self.radii[j],
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn separation_is_one_where_equal_envelopes_touch() {
        let r = [0.3, 0.3, 0.75];
        // Side by side: touching at 0.6 m; one above the other: at 1.5 m.
        assert!((separation([0.6, 0.0, 0.0], r, r) - 1.0).abs() < 1e-15);
        assert!((separation([0.0, 0.0, 1.5], r, r) - 1.0).abs() < 1e-15);
        assert!(separation([0.0, 0.0, 1.4], r, r) < 1.0);
        assert!(separation([0.7, 0.0, 0.0], r, r) > 1.0);
        // Half way into each other sideways: 0.3 m deep.
        assert!((depth([0.3, 0.0, 0.0], r, r) - 0.3).abs() < 1e-12);
        assert_eq!(depth([0.9, 0.0, 0.0], r, r), 0.0);
    }

    #[test]
    fn the_sweep_finds_the_pair_every_pair_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..400 {
            let n = rng.random_range(0..60);
            let spread = [0.5, 3.0, 30.0][case % 3];
            let positions: Vec<[f64; 3]> = (0..n)
                .map(|_| {
                    [
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread / 4.0..spread / 4.0),
                    ]
                })
                .collect();
            let radii: Vec<[f64; 3]> = (0..n)
                .map(|_| {
                    let h = rng.random_range(0.1..0.5);
                    [h, h, h * rng.random_range(1.0..3.0)]
                })
                .collect();
            let (mut a, mut b) = (vec![false; n], vec![true; n]);
            let reference = closest_all_pairs(&positions, &radii, &mut a);
            let swept = SeparationScan::new(radii).scan(&positions, &mut b);
            assert_eq!(reference, swept, "case {case}: {n} UAVs");
            assert_eq!(a, b, "case {case}: who overlaps");
        }
    }

    #[test]
    fn the_radar_lists_the_nearest_within_range_nearest_first() {
        // Twelve on a line 0.5 m apart; a 2 m range sees four each side, and the capacity
        // keeps the nearest eight.
        let n = 12;
        let positions: Vec<[f64; 3]> = (0..n).map(|i| [0.5 * i as f64, 0.0, 1.0]).collect();
        let velocities: Vec<[f64; 3]> = (0..n).map(|i| [0.0, i as f64, 0.0]).collect();
        let mut out = vec![Traffic::default(); n];
        TrafficRadar::new(vec![[0.2, 0.2, 0.5]; n], 2.0, positions, velocities)
            .picture(9, &mut out);
        let ids = |t: &Traffic| t.contacts().iter().map(|c| c.uav).collect::<Vec<_>>();
        assert_eq!(ids(&out[0]), [2, 3, 4, 5]);
        assert_eq!(ids(&out[5]), [5, 7, 4, 8, 3, 9, 2, 10]);
        let c = out[0].contacts()[1];
        assert_eq!((out[0].tick, out[0].uav), (9, 1));
        assert_eq!(c.position, [1.0, 0.0, 0.0]);
        assert_eq!(c.velocity, [0.0, 2.0, 0.0]);
        assert_eq!(c.radii, [0.2, 0.2, 0.5]);
    }

    #[test]
    fn ties_go_to_the_smaller_pair_in_any_order() {
        // Four on a line 1 m apart: three pairs at the same separation.
        let positions = [
            [3.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        let radii = vec![[0.25, 0.25, 0.5]; 4];
        let mut o = [false; 4];
        let c = SeparationScan::new(radii.clone()).scan(&positions, &mut o);
        assert_eq!(c.pair, [1, 3]);
        assert_eq!(c, closest_all_pairs(&positions, &radii, &mut o));
        assert!(!c.overlaps() && o.iter().all(|&x| !x));
    }
}
