//! The safety layer (`remedies.safety_filter`): a distributed filter on the position loop's
//! commanded acceleration `u_i` (16) that keeps every sensed vehicle's collision envelope off,
//! and leaves `u_i` exactly as the law made it while none is near.
//!
//! For each vehicle `j` the agent senses (its relative position and velocity, a tick old, and
//! its envelope radii), the pair's offset `d = h_i - h_j` and relative velocity `w` are scaled
//! by the summed envelope radii `R` (`q = d ./ R`, `z = w ./ R`), so that the envelopes touch
//! at `s = |q| = 1`. The barrier is that of the safety barrier certificates of Wang, Ames and
//! Egerstedt (2017) for double integrators with bounded braking:
//! `h = sqrt(2 a (s - b)) + s'`, `s' = q.z / s`, with `b` the buffer and `a` the scaled
//! deceleration the pair can give (`2 braking |g|`, `g = q ./ R / s`, its most along the
//! line of centres): two vehicles may close only as fast as
//! they can still stop short of the buffer. Keeping `h' >= -gamma h` is one half-space in the
//! pair's accelerations,
//! `g . (a_i - a_j) >= -(gamma h + a s' / sqrt(2 a (s - b)) + (|z|^2 - s'^2) / s)`,
//! and each vehicle takes [`SHARE`] of it. The command is moved onto the intersection of
//! these half-spaces by cyclic projection (the least change, for one neighbour in closed
//! form; the nearest vehicle last, so that it wins where they do not meet), then held within
//! the acceleration limit. The half-spaces act on what the vehicle asks beyond its slot's
//! acceleration (`n'' + F_i''`): two vehicles flying their slots are not closing. A vehicle
//! also turns to its right of each vehicle it brakes for, by `deflection` times that braking,
//! so that two meeting head on pass instead of holding each other in a deadlock.
//!
//! The braking barrier can only stop for what is sensed: two vehicles closing at `c` need
//! `c^2 / (4 braking)` to stop. So the layer also bounds each vehicle's speed beyond its slot's,
//! `|w| <= v_max` with `w = v_i - (n' + F_i')`, by the barrier `V = v_max^2 - |w|^2`,
//! `V' >= -gamma V`: the half-space `-w . a >= -gamma V / 2` on the same part of the command.
//! By default `v_max` is the speed at which two vehicles closing head on still stop inside the
//! sensing range ([`SafetyFilter::speed_within`]).

use quadswarm::config::SafetyFilter;
use quadswarm::messages::{Contact, Traffic};
use serde::{Deserialize, Serialize};

/// Sweeps of the cyclic projection: with the few vehicles near at once, it has converged to
/// rounding long before this.
const SWEEPS: usize = 16;

/// The part of each pair's barrier condition each vehicle of the pair takes on. Halves would
/// meet it exactly if both always could; but a vehicle held between two others cannot do its
/// share for either, and with halves 5 of 80 swarms of the tuning seed collided, with three
/// quarters 1 (docs/control.md, "Safety").
const SHARE: f64 = 0.75;

/// One pair's half-space `g . a >= bound` on the vehicle's own acceleration.
#[derive(Debug, Clone, Copy)]
struct HalfSpace {
    g: [f64; 3],
    bound: f64,
}

impl HalfSpace {
    /// `a` moved onto the half-space, and how far it moved (0 if it was inside).
    fn project(&self, a: [f64; 3]) -> ([f64; 3], f64) {
        let gg = dot(self.g, self.g);
        let short = self.bound - dot(self.g, a);
        if short <= 0.0 || gg == 0.0 {
            return (a, 0.0);
        }
        let k = short / gg;
        (std::array::from_fn(|l| a[l] + k * self.g[l]), k * gg.sqrt())
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The motion of the vehicle's slot `n + F_i` (the leader's, as seen or as estimated, plus the
/// formation's): two vehicles each flying its slot are not closing, so the layer acts only on
/// what each asks beyond it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SlotMotion {
    pub velocity: [f64; 3],
    pub acceleration: [f64; 3],
}

/// The layer of one vehicle: its envelope and the filter's settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SafetyLayer {
    filter: SafetyFilter,
    envelope: [f64; 3],
    dt: f64,
    /// The per-axis acceleration limit (`remedies.accel_limit`) the result is held within.
    limit: Option<f64>,
    /// The half-spaces of this tick, kept to avoid an allocation per tick (cleared before
    /// every use, so a restored snapshot computes the same).
    #[serde(skip)]
    spaces: Vec<HalfSpace>,
    /// With the link failsafe: what the vehicles near were measured to do, which a pair's
    /// condition is split about where that is stricter than the slots (`None`: the slots only).
    measured: Option<MeasuredMotion>,
}

/// The velocities a vehicle measured of itself and sensed of the others in the two ticks before,
/// from which it knows the accelerations of both vehicles of a pair, as the other does.
///
/// Split about the slots, a pair's condition holds only if both vehicles believe in the same
/// leader: `g . (a_i - a_j)` then gets both shares on top of `g . (F_i'' - F_j'')`. A vehicle
/// cut off from the leader believes in a braked estimate, one still fresh in the true motion,
/// and the difference of the two is on neither's side: a held vehicle and one flying its slot
/// through it met (docs/control.md, "A radio outage never crashes the swarm"). The mean of
/// the two accelerations measured a tick before is the same for both, whatever each believes;
/// but it carries the attitude loop's lag and the disturbances, so the layer takes it only
/// where it is the stricter reference. On the first 120 link cases of seed 1 (`battery --count
/// 120 --seed 1 --links`), 10 collided split about the slots, 12 about the measured mean
/// alone, and 6 about the stricter of the two.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct MeasuredMotion {
    /// Its own velocity one and two ticks before.
    own: [Option<[f64; 3]>; 2],
    /// Each sensed vehicle's velocity as of the tick before the last (`(uav, v)`).
    others: Vec<(u32, [f64; 3])>,
    /// The same as of the last tick, being filled.
    #[serde(skip)]
    next: Vec<(u32, [f64; 3])>,
}

impl MeasuredMotion {
    /// The mean acceleration of this vehicle and `contact` over the tick before last, if both
    /// were measured then.
    fn pair_mean(&self, contact: &Contact, dt: f64) -> Option<[f64; 3]> {
        let [Some(v1), Some(v2)] = self.own else {
            return None;
        };
        let (_, before) = self.others.iter().find(|(uav, _)| *uav == contact.uav)?;
        Some(std::array::from_fn(|l| {
            let own = (v1[l] - v2[l]) / dt;
            let theirs = (v1[l] + contact.velocity[l] - before[l]) / dt;
            0.5 * (own + theirs)
        }))
    }

    /// After the tick: what it sensed becomes the tick before's.
    fn advance(&mut self, velocity: [f64; 3], traffic: &Traffic) {
        self.next.clear();
        if let Some(v1) = self.own[0] {
            self.next.extend(
                traffic
                    .contacts()
                    .iter()
                    .map(|c| (c.uav, std::array::from_fn(|l| v1[l] + c.velocity[l]))),
            );
        }
        std::mem::swap(&mut self.others, &mut self.next);
        self.own = [Some(velocity), self.own[0]];
    }
}

/// The least normalised separation divided by: two centres at one point still give a
/// direction to push along.
const MIN_GAP: f64 = 1e-6;

impl SafetyLayer {
    pub fn new(filter: SafetyFilter, envelope: [f64; 3], dt: f64, limit: Option<f64>) -> Self {
        Self {
            filter,
            envelope,
            dt,
            limit,
            spaces: Vec::new(),
            measured: None,
        }
    }

    /// Split each pair's condition about the mean of the two vehicles' measured accelerations
    /// where that is stricter than about the slots (with the link failsafe, where the slots may
    /// disagree).
    pub fn about_measured_motion(mut self, on: bool) -> Self {
        self.measured = on.then(MeasuredMotion::default);
        self
    }

    /// This vehicle's share of the barrier condition for one sensed vehicle; `slot` is its
    /// slot's acceleration, which its own part comes on top of.
    fn half_space(&self, contact: &Contact, slot: [f64; 3]) -> HalfSpace {
        let f = &self.filter;
        let r: [f64; 3] = std::array::from_fn(|l| self.envelope[l] + contact.radii[l]);
        // The sensed offset is a tick old: advance it by the relative velocity.
        let w: [f64; 3] = contact.velocity.map(|x| -x);
        let d: [f64; 3] = std::array::from_fn(|l| -contact.position[l] + w[l] * self.dt);
        let q: [f64; 3] = std::array::from_fn(|l| d[l] / r[l]);
        let z: [f64; 3] = std::array::from_fn(|l| w[l] / r[l]);
        let s = dot(q, q).sqrt().max(MIN_GAP);
        let s_dot = dot(q, z) / s;
        // The pair's braking `2 braking` (m/s^2) in scaled units along the line of centres:
        // the most a physical deceleration of that size moves `s`.
        let g: [f64; 3] = std::array::from_fn(|l| q[l] / (r[l] * s));
        let a = 2.0 * f.braking * dot(g, g).sqrt();
        let gap = s - f.buffer;
        let bound = if gap > 0.0 {
            let root = (2.0 * a * gap).sqrt();
            let h = root + s_dot;
            f.rate * h + a * s_dot / root + (dot(z, z) - s_dot * s_dot) / s
        } else {
            // Inside the buffer the braking barrier has no room left: a critically damped
            // push back out, `(s^2)'' + 2 c (s^2)' + c^2 (s^2 - b^2) >= 0`, in the same units
            // (divided by 2 s, the slope of s^2).
            let c = f.rate;
            (dot(z, z) + 2.0 * c * s * s_dot + 0.5 * c * c * (s * s - f.buffer * f.buffer)) / s
        };
        let mut bound = -self.share(g, slot) * bound;
        // Where the two measured accelerations say the pair closes faster than the slots do,
        // split about them instead: the stricter of the two.
        if let Some(mean) = self
            .measured
            .as_ref()
            .and_then(|m| m.pair_mean(contact, self.dt))
        {
            bound += (dot(g, mean) - dot(g, slot)).max(0.0);
        }
        // Past what the vehicle can give along g the condition cannot be met (too close, too
        // fast): ask for all it has, and no more, so that one hopeless pair does not swamp
        // the others.
        HalfSpace {
            g,
            bound: bound.min(self.most_along(g, slot)),
        }
    }

    /// This vehicle's share of a pair's condition along `g`: [`SHARE`] when both have the same
    /// room to brake in, and more or less in proportion to the room it has. The room is what
    /// the acceleration limit leaves beyond the slot's acceleration along `g`; the other's,
    /// along `-g`, is taken as its mirror (their slots share the leader's acceleration). On a
    /// fast circle the vehicle on the inside has all the room, the outside one little.
    fn share(&self, g: [f64; 3], slot: [f64; 3]) -> f64 {
        let Some(lim) = self.limit else {
            return SHARE;
        };
        let reach: f64 = g.iter().map(|x| x.abs() * lim).sum();
        let (mine, theirs) = (
            (reach - dot(g, slot)).max(0.0),
            (reach + dot(g, slot)).max(0.0),
        );
        if mine + theirs == 0.0 {
            return SHARE;
        }
        (2.0 * SHARE * mine / (mine + theirs)).min(1.0)
    }

    /// The most acceleration (m/s^2) the layer asks of the vehicle for one pair: the
    /// acceleration limit, or twice the braking it is counted on for.
    fn most(&self) -> f64 {
        self.limit.unwrap_or(2.0 * self.filter.braking)
    }

    /// The most `g . a` the vehicle's own part `a` can give on top of its slot's acceleration
    /// `slot`: within the acceleration limit the whole command is held to, what the slot
    /// already takes is not there to brake with (a fast circle takes 2 of the 3 m/s^2).
    fn most_along(&self, g: [f64; 3], slot: [f64; 3]) -> f64 {
        match self.limit {
            Some(lim) => (g.iter().map(|x| x.abs() * lim).sum::<f64>() - dot(g, slot)).max(0.0),
            None => dot(g, g).sqrt() * self.most(),
        }
    }

    /// `a` (the own part) held to where the whole command is within the acceleration limit.
    fn within_limit(&self, a: [f64; 3], slot: [f64; 3]) -> [f64; 3] {
        match self.limit {
            Some(lim) => std::array::from_fn(|l| a[l].clamp(-lim - slot[l], lim - slot[l])),
            None => a,
        }
    }

    /// The speed bound's half-space for a vehicle flying `w` beyond its slot's velocity.
    fn speed_space(&self, w: [f64; 3], slot: [f64; 3]) -> HalfSpace {
        let v_max = self
            .filter
            .speed_within(self.envelope.iter().fold(0.0, |a, &r| r.max(a)));
        let spare = v_max * v_max - dot(w, w);
        let g = w.map(|x| -x);
        HalfSpace {
            g,
            bound: (-0.5 * self.filter.rate * spare).min(self.most_along(g, slot)),
        }
    }

    /// The commanded acceleration `u` of a vehicle flying at `velocity`, filtered against
    /// `traffic` (sensed a tick before). The barrier's condition is on the pair's relative
    /// acceleration, so each vehicle takes its share of it on what it asks beyond its `slot`'s
    /// acceleration; the speed bound is on the velocity beyond the slot's.
    pub fn filter(
        &mut self,
        u: [f64; 3],
        velocity: [f64; 3],
        slot: SlotMotion,
        traffic: &Traffic,
    ) -> [f64; 3] {
        let own: [f64; 3] = std::array::from_fn(|l| u[l] - slot.acceleration[l]);
        let w: [f64; 3] = std::array::from_fn(|l| velocity[l] - slot.velocity[l]);
        let a = self.filter_own(own, w, slot.acceleration, traffic);
        if let Some(m) = self.measured.as_mut() {
            m.advance(velocity, traffic);
        }
        // Nothing near: the law's command to the bit (not `(u - slot) + slot`).
        if a == own {
            return u;
        }
        let out: [f64; 3] = std::array::from_fn(|l| a[l] + slot.acceleration[l]);
        match self.limit {
            Some(lim) => out.map(|x| x.clamp(-lim, lim)),
            None => out,
        }
    }

    /// [`Self::filter`] on the vehicle's own part of the command.
    fn filter_own(
        &mut self,
        u: [f64; 3],
        w: [f64; 3],
        slot: [f64; 3],
        traffic: &Traffic,
    ) -> [f64; 3] {
        self.spaces.clear();
        let mut nominal = u;
        for contact in traffic.contacts() {
            let space = self.half_space(contact, slot);
            // Turn right of the other (about the vertical) in proportion to the braking this
            // pair alone asks of the law's command.
            let (_, braking) = space.project(u);
            let side = [contact.position[1], -contact.position[0]];
            let side_norm = side[0].hypot(side[1]);
            if braking > 0.0 && side_norm > 0.0 {
                let k = self.filter.deflection * braking.min(self.most()) / side_norm;
                nominal[0] += k * side[0];
                nominal[1] += k * side[1];
            }
            self.spaces.push(space);
        }
        self.spaces.push(self.speed_space(w, slot));
        // When the half-spaces do not meet (a crowd too dense to keep off at once), cyclic
        // projection ends on the last one it visits: the nearest vehicle, as the traffic comes
        // nearest first, then the acceleration limit (the box the whole command is held to).
        let mut a = nominal;
        for _ in 0..SWEEPS {
            let mut moved = 0.0_f64;
            for s in self.spaces.iter().rev() {
                let (next, by) = s.project(a);
                a = next;
                moved = moved.max(by);
            }
            let held = self.within_limit(a, slot);
            if held != a {
                moved = moved.max(1.0);
                a = held;
            }
            if moved == 0.0 {
                break;
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> SafetyLayer {
        SafetyLayer::new(l_filter(), [0.3, 0.3, 0.75], 0.001, None)
    }

    fn one(position: [f64; 3], velocity: [f64; 3]) -> Traffic {
        let mut t = Traffic {
            count: 1,
            ..Traffic::default()
        };
        t.contacts[0] = Contact {
            uav: 2,
            _pad: 0,
            position,
            velocity,
            radii: [0.3, 0.3, 0.75],
        };
        t
    }

    #[test]
    fn a_far_or_receding_vehicle_changes_nothing() {
        let u = [1.0, -0.5, 0.2];
        assert_eq!(
            layer().filter(u, [0.0; 3], SlotMotion::default(), &Traffic::default()),
            u
        );
        assert_eq!(
            layer().filter(
                u,
                [0.0; 3],
                SlotMotion::default(),
                &one([4.0, 0.0, 0.0], [0.0; 3])
            ),
            u
        );
        // Close, but leaving fast.
        assert_eq!(
            layer().filter(
                u,
                [0.0; 3],
                SlotMotion::default(),
                &one([0.8, 0.0, 0.0], [3.0, 0.0, 0.0])
            ),
            u
        );
    }

    #[test]
    fn closing_head_on_brakes_and_turns_right() {
        // The other is 1 m ahead on x and closing at 2 m/s; the law asks for more speed.
        let a = layer().filter(
            [1.0, 0.0, 0.0],
            [0.0; 3],
            SlotMotion::default(),
            &one([1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]),
        );
        assert!(a[0] < -1.0, "brakes hard: {a:?}");
        // Facing +x, the right is -y.
        assert!(a[1] < 0.0, "turns right: {a:?}");
        // And the result satisfies the pair's half of the barrier condition.
        let mut l = layer();
        let t = one([1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]);
        let out = l.filter([1.0, 0.0, 0.0], [0.0; 3], SlotMotion::default(), &t);
        let s = l.spaces[0];
        assert!(dot(s.g, out) >= s.bound - 1e-12);
    }

    #[test]
    fn one_vehicle_is_the_least_change_onto_its_half_space() {
        let mut l = SafetyLayer::new(
            SafetyFilter {
                deflection: 0.0,
                ..l_filter()
            },
            [0.3, 0.3, 0.75],
            0.001,
            None,
        );
        let u = [2.0, 1.0, 0.0];
        let t = one([0.9, 0.3, 0.0], [-1.0, 0.0, 0.0]);
        let a = l.filter(u, [0.0; 3], SlotMotion::default(), &t);
        let s = l.spaces[0];
        // On the boundary, and moved along g only.
        assert!((dot(s.g, a) - s.bound).abs() < 1e-12);
        let moved: [f64; 3] = std::array::from_fn(|k| a[k] - u[k]);
        let cross = [
            moved[1] * s.g[2] - moved[2] * s.g[1],
            moved[2] * s.g[0] - moved[0] * s.g[2],
            moved[0] * s.g[1] - moved[1] * s.g[0],
        ];
        assert!(
            dot(cross, cross).sqrt() < 1e-12,
            "{moved:?} along {:?}",
            s.g
        );
    }

    fn l_filter() -> SafetyFilter {
        SafetyFilter {
            range: 5.0,
            rate: 2.0,
            buffer: 1.2,
            braking: 1.5,
            deflection: 0.5,
            speed: None,
        }
    }

    #[test]
    fn a_vehicle_faster_than_it_can_stop_for_slows_down() {
        let mut l = layer();
        let v_max = l_filter().speed_within(0.75);
        let w = [2.0 * v_max, 0.0, 0.0];
        // Nothing near, the law asking for more speed still.
        let a = l.filter(
            [1.0, 0.2, -0.1],
            w,
            SlotMotion::default(),
            &Traffic::default(),
        );
        assert!(a[0] < 0.0, "slows down: {a:?}");
        // Only along the velocity.
        assert_eq!([a[1], a[2]], [0.2, -0.1]);
        // And it holds `V' >= -gamma V` with V = v_max^2 - |w|^2 (or asks for all it has).
        let spare = v_max * v_max - dot(w, w);
        let v_dot = -2.0 * dot(w, a);
        assert!(v_dot >= -l_filter().rate * spare - 1e-9 || (a[0] + 2.0 * 1.5).abs() < 1e-9);
    }

    #[test]
    fn the_vehicle_with_room_to_brake_takes_more_and_the_command_stays_within_the_limit() {
        let mut l = SafetyLayer::new(l_filter(), [0.3, 0.3, 0.75], 0.001, Some(3.0));
        // The other is 1 m ahead on x, closing at 2 m/s.
        let t = one([1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]);
        let turning = |ax: f64| SlotMotion {
            velocity: [0.0; 3],
            acceleration: [ax, 0.0, 0.0],
        };
        let g = [-1.0 / 0.6, 0.0, 0.0];
        // The slot accelerating towards the other (2 of the 3 m/s^2) leaves room to brake;
        // away from it, little.
        let (with_room, cramped) = (l.share(g, [2.0, 0.0, 0.0]), l.share(g, [-2.0, 0.0, 0.0]));
        assert!(
            with_room > SHARE && cramped < SHARE,
            "{with_room} {cramped}"
        );
        assert_eq!(l.share(g, [0.0; 3]), SHARE);
        for ax in [-2.0, 0.0, 2.0] {
            let out = l.filter([ax, 0.0, 0.0], [0.0; 3], turning(ax), &t);
            assert!(out.iter().all(|x| x.abs() <= 3.0), "{out:?}");
            assert!(out[0] < ax, "brakes: {out:?}");
        }
    }

    #[test]
    fn flying_with_the_slot_is_not_speed() {
        // The slot moves (leader and formation) at 6 m/s, far above the bound, and turns at
        // 2 m/s^2: a vehicle flying with it, nothing near, keeps the law's command.
        let slot = SlotMotion {
            velocity: [6.0, 0.0, 0.0],
            acceleration: [0.0, 2.0, 0.0],
        };
        let u = [0.1, 2.3, 0.0];
        assert_eq!(
            layer().filter(u, [6.0, 0.1, 0.0], slot, &Traffic::default()),
            u
        );
    }
}

#[cfg(test)]
mod pair_tests {
    use super::*;

    const DT: f64 = 0.001;
    const RADII: [f64; 3] = [0.3, 0.3, 0.75];

    fn seen(uav: u32, from: ([f64; 3], [f64; 3]), of: ([f64; 3], [f64; 3])) -> Traffic {
        let mut t = Traffic {
            count: 1,
            ..Traffic::default()
        };
        t.contacts[0] = Contact {
            uav,
            _pad: 0,
            position: std::array::from_fn(|l| of.0[l] - from.0[l]),
            velocity: std::array::from_fn(|l| of.1[l] - from.1[l]),
            radii: RADII,
        };
        t
    }

    /// Two vehicles that believe in different leaders: one flies its slot, which accelerates
    /// toward the other at `1.5 m/s^2`; the other holds where it is. Both layers on, the
    /// vehicles' separation divided by where their envelopes touch, at its least.
    fn least_separation(about_measured_motion: bool) -> f64 {
        let filter = SafetyFilter {
            range: 10.0,
            rate: 2.0,
            buffer: 1.2,
            braking: 1.5,
            deflection: 0.0,
            speed: None,
        };
        let layer = || {
            SafetyLayer::new(filter, RADII, DT, Some(3.0))
                .about_measured_motion(about_measured_motion)
        };
        let (mut chaser, mut held) = (layer(), layer());
        let accel = 1.5;
        let mut c = ([0.0; 3], [0.0; 3]);
        let mut h = ([6.0, 0.0, 0.0], [0.0; 3]);
        let (mut c_seen, mut h_seen) = (c, h);
        let mut least = f64::MAX;
        for k in 0..10_000 {
            let t = k as f64 * DT;
            let slot = SlotMotion {
                velocity: [accel * t, 0.0, 0.0],
                acceleration: [accel, 0.0, 0.0],
            };
            let pd =
                |(x, v): ([f64; 3], [f64; 3]), (sx, sv): ([f64; 3], [f64; 3]), ff: [f64; 3]| {
                    std::array::from_fn(|l| ff[l] + 4.0 * (sx[l] - x[l]) + 4.0 * (sv[l] - v[l]))
                };
            let slot_pos = [0.5 * accel * t * t, 0.0, 0.0];
            let u_c = pd(c, (slot_pos, slot.velocity), slot.acceleration);
            let u_h = pd(h, ([6.0, 0.0, 0.0], [0.0; 3]), [0.0; 3]);
            let u_c = chaser.filter(u_c, c.1, slot, &seen(2, c_seen, h_seen));
            let u_h = held.filter(u_h, h.1, SlotMotion::default(), &seen(1, h_seen, c_seen));
            (c_seen, h_seen) = (c, h);
            for (state, u) in [(&mut c, u_c), (&mut h, u_h)] {
                for ((x, v), a) in state.0.iter_mut().zip(state.1.iter_mut()).zip(u) {
                    *v += DT * a;
                    *x += DT * *v;
                }
            }
            let d: [f64; 3] = std::array::from_fn(|l| (h.0[l] - c.0[l]) / (2.0 * RADII[l]));
            least = least.min(dot(d, d).sqrt());
        }
        least
    }

    #[test]
    fn a_pair_that_believes_in_different_leaders_keeps_apart_when_split_about_what_both_do() {
        let about_slots = least_separation(false);
        let about_measured = least_separation(true);
        // About the slots, the chaser counts on the held vehicle to accelerate away as its
        // own slot does, and the pair is pushed together by the slot's 1.5 m/s^2.
        assert!(about_slots < 1.0, "about the slots: {about_slots}");
        // About what both are measured to do, the pair holds its buffer (1.2).
        assert!(
            about_measured > 1.15,
            "about what both do: {about_measured}"
        );
    }
}
