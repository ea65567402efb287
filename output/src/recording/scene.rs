//! What `run.mcap` shows in Foxglove's 3-D panel: a `foxglove.FrameTransform` per UAV
//! (`world` -> `uav<i>`) and for the leader (`world` -> `leader`), and one `foxglove.SceneUpdate`
//! topic that draws the vehicles, the leader, the formation slots `n + F_i`, the communication
//! graph and the trails.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/uav<i>/transform` | `foxglove.FrameTransform` | `world` -> `uav<i>`: `h_i`, attitude as a quaternion ([`super::attitude`]) |
//! | `/leader/transform` | `foxglove.FrameTransform` | `world` -> `leader`: `n`, not rotated (`F_i` is in the earth frame) |
//! | `/scene` | `foxglove.SceneUpdate` | the entities below |
//!
//! Entities of `/scene`, each replaced by the next update with the same id:
//! - `vehicle/uav<i>` (frame `uav<i>`, frame-locked, so it moves with the transform): the
//!   body, the two arms, the four rotors at the arm length of its vehicle parameters (rotor 1,
//!   red, at +x, the heading; 2 at -y, 3 at -x, 4 at +y, as the mixer numbers them) and a label;
//! - `leader` (frame `leader`): a black sphere and a label;
//! - `slots` (frame `world`): a sphere at each slot `n + F_i(t)` in its UAV's colour, and a
//!   thin line from each slot to its UAV (the formation error `h_i - F_i - n`);
//! - `graph` (frame `world`): a grey line between every two neighbours of the scenario's graph
//!   (with `[links]`, a faint red dashed one while their edge is down), a dark one from the
//!   leader to every UAV that sees it (`d_i > 0`);
//! - `trail/uav<i>` (frame `world`): the UAV's recent path;
//! - `envelope/uav<i>` (frame `uav<i>`, frame-locked): the UAV's collision envelope
//!   (`[safety]`), a translucent ellipsoid of its radii, grey, red while it overlaps another
//!   (the frame's `overlapping`). The envelope is axis-aligned in `world`, so its pose undoes
//!   the vehicle's attitude at the scene tick: frame-locked, it stays on the vehicle between
//!   updates, and tilts with it only by what the attitude changed since.
//!
//! **Decimation**, so that the 3-D view costs a small part of the file (the 120 s paper5 run:
//! 35.3 MB without it, 38.5 MB with it; README "Opening a run in Foxglove"): transforms every
//! [`TRANSFORM_PERIOD`] of simulated time (Foxglove interpolates between them), the scene every
//! [`SCENE_PERIOD`], trail points every [`TRAIL_PERIOD`] over the last [`TRAIL_LENGTH`]; every
//! period is rounded to a whole number of recorded ticks (`output.every`), at least one. The
//! scene's coordinates are rounded to the millimetre (the drawing needs no more, and the JSON is
//! half as long); the transforms carry the state's values exactly. Every update carries the
//! whole scene, so Foxglove shows it within one [`SCENE_PERIOD`] of any point it seeks to.
//!
//! A value that is not finite (a diverged run's last tick) is left out: JSON has no NaN, and a
//! `null` where the schema has a number would not validate.

use std::collections::VecDeque;

use quadswarm::Scenario;
use quadswarm::scenario::Formation;

use super::attitude::quaternion_zyx;
use super::foxglove::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, LinePrimitive, LineType, NoItems,
    Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Time, Vector3,
};
use crate::frame::SwarmFrame;
use quadswarm::links::LinkState;
use quadswarm::messages::PlantState;

/// Simulated time between two transforms of a frame (20 Hz: smooth once Foxglove interpolates
/// between them; the 100 Hz of the recorded ticks would cost five times as much for nothing
/// seen). Half of [`SCENE_PERIOD`], so that every scene update has transforms of its own tick.
pub const TRANSFORM_PERIOD: f64 = 0.05;

/// Simulated time between two scene updates (10 Hz: the slots and graph lines, drawn in
/// `world`, lag the vehicles by at most this; a vehicle moves a few centimetres in it).
pub const SCENE_PERIOD: f64 = 0.1;

/// Simulated time between two points of a trail.
pub const TRAIL_PERIOD: f64 = 0.5;

/// How far back a trail reaches (s): a fifth of the paper's formation period (100 s) is a
/// visible arc without hiding the rest.
pub const TRAIL_LENGTH: f64 = 20.0;

/// The frame every other is placed in.
pub const WORLD: &str = "world";

/// The leader's frame.
pub const LEADER: &str = "leader";

/// The frame of UAV `i` (1-based).
pub fn uav_frame(i: usize) -> String {
    format!("uav{i}")
}

/// `period` in ticks: a multiple of `every` (the recorded ticks), at least `every`.
fn stride(period: f64, dt: f64, every: u64) -> u64 {
    let kept = dt * every as f64;
    // At least one recorded tick; the ratio is small and positive for any valid scenario.
    every * ((period / kept).round() as u64).max(1)
}

/// Millimetres: what the drawing needs.
fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn finite(p: [f64; 3]) -> Option<[f64; 3]> {
    p.iter().all(|v| v.is_finite()).then_some(p)
}

fn point(p: [f64; 3]) -> Vector3 {
    p.map(mm).into()
}

/// The fixed look of one UAV.
struct Vehicle {
    frame: String,
    colour: (u8, u8, u8),
    arm: f64,
    /// Its collision envelope's radii (m).
    envelope: [f64; 3],
}

/// Builds the transforms and scene updates of a run, frame by frame; holds the trails.
pub struct Scene {
    transform_stride: u64,
    scene_stride: u64,
    trail_stride: u64,
    trail_points: usize,
    formation: Formation,
    vehicles: Vec<Vehicle>,
    /// Neighbour pairs `(i, j)`, `i < j`, 0-based.
    edges: Vec<(usize, usize)>,
    /// UAVs (0-based) that see the leader.
    leader_links: Vec<usize>,
    /// Per UAV, its trail points, oldest first, at most `trail_points`.
    trails: Vec<VecDeque<[f64; 3]>>,
}

impl Scene {
    pub fn new(scenario: &Scenario) -> Self {
        let (dt, every) = (scenario.dt(), scenario.spec.output.every);
        let n = scenario.uavs();
        let graph = &scenario.graph;
        let scene_stride = stride(SCENE_PERIOD, dt, every);
        // Trail points fall on scene ticks, so that each update shows the newest one.
        let trail_stride = scene_stride * ((TRAIL_PERIOD / SCENE_PERIOD).round() as u64).max(1);
        let trail_points = (TRAIL_LENGTH / (trail_stride as f64 * dt)).ceil() as usize;
        Self {
            transform_stride: stride(TRANSFORM_PERIOD, dt, every),
            scene_stride,
            trail_stride,
            trail_points,
            formation: Formation::new(&scenario.spec.formation, n),
            vehicles: (0..n)
                .map(|i| Vehicle {
                    frame: uav_frame(i + 1),
                    colour: crate::plot::palette_rgb(i + 1),
                    arm: scenario.vehicles[i].arm_length,
                    envelope: scenario.envelopes[i],
                })
                .collect(),
            edges: (0..n)
                .flat_map(|i| {
                    graph
                        .neighbours(i)
                        .iter()
                        .filter(move |&&j| j > i)
                        .map(move |&j| (i, j))
                })
                .collect(),
            leader_links: (0..n).filter(|&i| graph.sees_leader(i)).collect(),
            trails: (0..n)
                .map(|_| VecDeque::with_capacity(trail_points))
                .collect(),
        }
    }

    /// The transforms of `frame` if it is a transform tick: one per UAV (index `i` for UAV
    /// `i + 1`, `None` if its state is not finite), then the leader's.
    pub fn transforms<'a>(
        &'a self,
        frame: &SwarmFrame,
        time: Time,
    ) -> Option<(Vec<Option<FrameTransform<'a>>>, Option<FrameTransform<'a>>)> {
        if !frame.tick.is_multiple_of(self.transform_stride) {
            return None;
        }
        let uavs = self
            .vehicles
            .iter()
            .zip(frame.states)
            .map(|(v, s)| {
                let position = finite(s.position)?;
                let attitude = finite(s.attitude)?;
                Some(FrameTransform {
                    timestamp: time,
                    parent_frame_id: WORLD,
                    child_frame_id: &v.frame,
                    translation: position.into(),
                    rotation: quaternion_zyx(attitude),
                })
            })
            .collect();
        let leader = finite(frame.reference.n).map(|n| FrameTransform {
            timestamp: time,
            parent_frame_id: WORLD,
            child_frame_id: LEADER,
            translation: n.into(),
            rotation: Quaternion::IDENTITY,
        });
        Some((uavs, leader))
    }

    /// The scene of `frame` if it is a scene tick; takes a trail point on trail ticks.
    pub fn update(
        &mut self,
        frame: &SwarmFrame,
        links: Option<&LinkState>,
        time: Time,
    ) -> Option<SceneUpdate> {
        if !frame.tick.is_multiple_of(self.scene_stride) {
            return None;
        }
        let positions: Vec<Option<[f64; 3]>> =
            frame.states.iter().map(|s| finite(s.position)).collect();
        if frame.tick.is_multiple_of(self.trail_stride) {
            for (trail, p) in self.trails.iter_mut().zip(&positions) {
                if let Some(p) = p {
                    if trail.len() == self.trail_points {
                        trail.pop_front();
                    }
                    trail.push_back(*p);
                }
            }
        }
        let n = finite(frame.reference.n);
        let mut entities = Vec::with_capacity(3 * self.vehicles.len() + 3);
        for (i, v) in self.vehicles.iter().enumerate() {
            entities.push(vehicle(v, i + 1, time));
        }
        entities.push(leader(time));
        entities.push(self.slots(frame.t, n, &positions, time));
        entities.push(self.graph(n, &positions, links, time));
        for (i, (v, trail)) in self.vehicles.iter().zip(&self.trails).enumerate() {
            let mut e = SceneEntity::new(time, WORLD, format!("trail/{}", v.frame), false);
            // The trail reaches the vehicle: its points, then where it is now.
            let points: Vec<Vector3> = trail
                .iter()
                .chain(positions[i].as_ref())
                .map(|&p| point(p))
                .collect();
            e.lines.push(line(
                LineType::Strip,
                points,
                1.5,
                Color::rgb8(v.colour, 0.8),
            ));
            entities.push(e);
        }
        for (i, (v, state)) in self.vehicles.iter().zip(frame.states).enumerate() {
            let overlaps = frame.overlapping.get(i).copied().unwrap_or(false);
            entities.push(envelope(v, state, overlaps, time));
        }
        Some(SceneUpdate {
            deletions: NoItems,
            entities,
        })
    }

    /// The slots `n + F_i(t)` and a line from each to its UAV.
    fn slots(
        &self,
        t: f64,
        n: Option<[f64; 3]>,
        positions: &[Option<[f64; 3]>],
        time: Time,
    ) -> SceneEntity {
        let mut e = SceneEntity::new(time, WORLD, "slots".into(), false);
        let Some(n) = n else { return e };
        for (i, v) in self.vehicles.iter().enumerate() {
            let f = self.formation.at(i, t).f;
            let Some(slot) = finite(std::array::from_fn(|l| n[l] + f[l])) else {
                continue;
            };
            e.spheres.push(SpherePrimitive {
                pose: Pose::at(slot.map(mm)),
                size: [0.08; 3].into(),
                color: Color::rgb8(v.colour, 0.5),
            });
            if let Some(h) = positions[i] {
                e.lines.push(line(
                    LineType::List,
                    vec![point(slot), point(h)],
                    1.0,
                    Color::rgb8(v.colour, 0.6),
                ));
            }
        }
        e
    }

    /// Lines between neighbours, and from the leader to the UAVs that see it (each dashed and
    /// faint while its link is down).
    fn graph(
        &self,
        n: Option<[f64; 3]>,
        positions: &[Option<[f64; 3]>],
        links: Option<&LinkState>,
        time: Time,
    ) -> SceneEntity {
        let mut e = SceneEntity::new(time, WORLD, "graph".into(), false);
        // The tracker lists the edges and the leader links in the same order as `self.edges`
        // and `self.leader_links`; without links every one carries.
        let up = |states: Option<&Vec<bool>>, k: usize| {
            states.is_none_or(|s| s.get(k).copied().unwrap_or(true))
        };
        let edges = self.edges.iter().enumerate().map(|(k, &(i, j))| {
            let ends = positions[i].zip(positions[j]);
            (ends, up(links.map(|l| &l.up), k))
        });
        link_lines(&mut e, edges, (110, 110, 110), 0.7, links.is_some());
        let leader = self.leader_links.iter().enumerate().map(|(k, &i)| {
            let ends = n.zip(positions[i]);
            (ends, up(links.map(|l| &l.leader_up), k))
        });
        link_lines(&mut e, leader, (20, 20, 20), 0.8, links.is_some());
        e
    }
}

/// Adds the lines of some links to `e`: one solid line list of those that carry, in `colour`,
/// and (with link models) one faint red dashed list of those that are down. A link whose ends
/// are not both known is left out.
fn link_lines(
    e: &mut SceneEntity,
    links: impl Iterator<Item = (Option<([f64; 3], [f64; 3])>, bool)>,
    colour: (u8, u8, u8),
    alpha: f64,
    with_models: bool,
) {
    let (mut carrying, mut down) = (Vec::new(), Vec::new());
    for ((a, b), up) in links.filter_map(|(ends, up)| ends.map(|ends| (ends, up))) {
        if up {
            carrying.extend([point(a), point(b)]);
        } else {
            down.extend(dashes(a, b));
        }
    }
    e.lines.push(line(
        LineType::List,
        carrying,
        1.5,
        Color::rgb8(colour, alpha),
    ));
    if with_models {
        e.lines.push(line(
            LineType::List,
            down,
            1.0,
            Color::rgb8((200, 60, 60), 0.45),
        ));
    }
}

/// Length (m) of a dash and of the gap after it, of an edge that is down.
const DASH: [f64; 2] = [0.15, 0.1];

/// The segments of a dashed line from `a` to `b` (pairs of points for a line list), at least
/// one dash however short the line.
fn dashes(a: [f64; 3], b: [f64; 3]) -> Vec<Vector3> {
    let d: [f64; 3] = std::array::from_fn(|l| b[l] - a[l]);
    let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    let period = DASH[0] + DASH[1];
    let count = ((len / period).floor() as usize).clamp(1, 200);
    let at = |s: f64| -> [f64; 3] { std::array::from_fn(|l| a[l] + d[l] * (s / len.max(1e-9))) };
    (0..count)
        .flat_map(|k| {
            let s = k as f64 * period;
            [point(at(s)), point(at((s + DASH[0]).min(len)))]
        })
        .collect()
}

/// A line in pixels (`scale_invariant`), so that it reads at any zoom.
fn line(kind: LineType, points: Vec<Vector3>, pixels: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: Pose::at([0.0; 3]),
        thickness: pixels,
        scale_invariant: true,
        points,
        color,
        colors: NoItems,
        indices: NoItems,
    }
}

fn label(text: String, at: [f64; 3], color: Color) -> TextPrimitive {
    TextPrimitive {
        pose: Pose::at(at),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color,
        text,
    }
}

/// UAV `id`'s body, arms, rotors and label in its own frame, sized by its arm length `l`.
fn vehicle(v: &Vehicle, id: usize, time: Time) -> SceneEntity {
    let l = v.arm;
    let mut e = SceneEntity::new(time, &v.frame, format!("vehicle/{}", v.frame), true);
    let dark = Color::rgb8((60, 60, 60), 1.0);
    e.cubes.push(CubePrimitive {
        pose: Pose::at([0.0; 3]),
        size: [0.6 * l, 0.6 * l, 0.25 * l].map(mm).into(),
        color: Color::rgb8(v.colour, 1.0),
    });
    for size in [[2.0 * l, 0.08 * l, 0.08 * l], [0.08 * l, 2.0 * l, 0.08 * l]] {
        e.cubes.push(CubePrimitive {
            pose: Pose::at([0.0; 3]),
            size: size.map(mm).into(),
            color: dark,
        });
    }
    // Rotor k at the mixer's arm: U_p = l b (W4^2 - W2^2) / J_x puts 4 at +y and 2 at -y,
    // U_q = l b (W3^2 - W1^2) / J_y puts 1 at +x and 3 at -x (body z up).
    let rotors = [[l, 0.0], [0.0, -l], [-l, 0.0], [0.0, l]];
    for (k, [x, y]) in rotors.into_iter().enumerate() {
        let color = if k == 0 {
            Color::rgb8((214, 39, 40), 0.85)
        } else {
            Color::rgb8((60, 60, 60), 0.6)
        };
        e.cylinders.push(CylinderPrimitive {
            pose: Pose::at([x, y, 0.1 * l].map(mm)),
            size: [0.9 * l, 0.9 * l, 0.04 * l].map(mm).into(),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        });
    }
    e.texts.push(label(
        format!("UAV {id}"),
        [0.0, 0.0, mm(1.5 * l)],
        Color::rgb8(v.colour, 1.0),
    ));
    e
}

/// Grey, and red while it overlaps: see-through, so that the vehicle inside stays seen.
const ENVELOPE: ((u8, u8, u8), f64) = ((150, 150, 150), 0.15);
const OVERLAPPING: ((u8, u8, u8), f64) = ((220, 30, 30), 0.4);

/// A vehicle's collision envelope in its own frame, turned back by its attitude so that it is
/// axis-aligned in `world`; no sphere while the attitude is not finite.
fn envelope(v: &Vehicle, state: &PlantState, overlaps: bool, time: Time) -> SceneEntity {
    let mut e = SceneEntity::new(time, &v.frame, format!("envelope/{}", v.frame), true);
    if let Some(attitude) = finite(state.attitude) {
        let q = quaternion_zyx(attitude);
        let (colour, alpha) = if overlaps { OVERLAPPING } else { ENVELOPE };
        e.spheres.push(SpherePrimitive {
            pose: Pose {
                position: [0.0; 3].into(),
                // The conjugate: the rotation from `world` into the vehicle's frame.
                orientation: Quaternion {
                    x: -q.x,
                    y: -q.y,
                    z: -q.z,
                    w: q.w,
                },
            },
            size: v.envelope.map(|r| mm(2.0 * r)).into(),
            color: Color::rgb8(colour, alpha),
        });
    }
    e
}

/// The leader, in its own frame.
fn leader(time: Time) -> SceneEntity {
    let mut e = SceneEntity::new(time, LEADER, "leader".into(), true);
    let black = Color::rgb8((0, 0, 0), 1.0);
    e.spheres.push(SpherePrimitive {
        pose: Pose::at([0.0; 3]),
        size: [0.12; 3].into(),
        color: black,
    });
    e.texts
        .push(label("leader".into(), [0.0, 0.0, 0.25], black));
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::messages::{PlantState, Reference};

    #[test]
    fn strides_are_whole_recorded_ticks() {
        assert_eq!(stride(TRANSFORM_PERIOD, 0.001, 10), 50);
        assert_eq!(stride(SCENE_PERIOD, 0.001, 10), 100);
        // Coarser recording than the period: every recorded tick.
        assert_eq!(stride(0.05, 0.001, 100), 100);
        // Rounded to whole recorded ticks.
        assert_eq!(stride(0.05, 0.01, 2), 6);
    }

    fn scenario() -> Scenario {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5-calm.toml");
        Scenario::load(&path).expect("paper5-calm")
    }

    fn frame_at<'a>(
        tick: u64,
        scenario: &Scenario,
        states: &'a [PlantState],
        reference: &'a Reference,
    ) -> SwarmFrame<'a> {
        SwarmFrame {
            tick,
            t: scenario.time(tick),
            states,
            reference,
            shared: &[],
            commands: &[],
            telemetry: &[],
            closest: quadswarm::safety::Closest::NONE,
            overlapping: &[],
            links: None,
        }
    }

    #[test]
    fn draws_every_part_and_keeps_trails_bounded() {
        let s = scenario();
        let mut scene = Scene::new(&s);
        let n = s.uavs();
        let mut states: Vec<PlantState> = (0..n)
            .map(|i| PlantState {
                uav: i as u32 + 1,
                ..Default::default()
            })
            .collect();
        let reference = Reference::default();
        let mut last = None;
        for tick in (0..100_000).step_by(10) {
            for (i, st) in states.iter_mut().enumerate() {
                st.position = [i as f64, tick as f64 * 1e-4, 1.0];
            }
            if let Some(u) = scene.update(
                &frame_at(tick, &s, &states, &reference),
                None,
                Time::from_ns(tick),
            ) {
                last = Some(u);
            }
        }
        let update = last.expect("a scene update");
        let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "vehicle/uav1",
                "vehicle/uav2",
                "vehicle/uav3",
                "vehicle/uav4",
                "vehicle/uav5",
                "leader",
                "slots",
                "graph",
                "trail/uav1",
                "trail/uav2",
                "trail/uav3",
                "trail/uav4",
                "trail/uav5",
                "envelope/uav1",
                "envelope/uav2",
                "envelope/uav3",
                "envelope/uav4",
                "envelope/uav5"
            ]
        );
        let vehicle = &update.entities[0];
        assert_eq!((vehicle.cubes.len(), vehicle.cylinders.len()), (3, 4));
        assert!(vehicle.frame_locked);
        // The ring 1-2-3-4-5-1: five edges, two points each; UAV 1 sees the leader.
        let graph = &update.entities[7];
        assert_eq!(graph.lines[0].points.len(), 10);
        assert_eq!(graph.lines[1].points.len(), 2);
        assert_eq!(update.entities[6].spheres.len(), n);
        // 100 s run: the trail holds the last TRAIL_LENGTH, plus the current position.
        let trail = &update.entities[8].lines[0].points;
        assert_eq!(trail.len(), (TRAIL_LENGTH / TRAIL_PERIOD) as usize + 1);
    }

    /// Each envelope is an ellipsoid of its UAV's radii, axis-aligned in `world` however the
    /// vehicle is turned, and red exactly while the frame says it overlaps.
    #[test]
    fn envelopes_are_upright_and_red_while_they_overlap() {
        let s = scenario();
        let mut scene = Scene::new(&s);
        let states: Vec<PlantState> = (0..s.uavs())
            .map(|i| PlantState {
                attitude: [0.3, -0.2, 1.0 + i as f64],
                ..Default::default()
            })
            .collect();
        let reference = Reference::default();
        let overlapping = [false, true, true, false, false];
        let frame = SwarmFrame {
            overlapping: &overlapping,
            links: None,
            ..frame_at(0, &s, &states, &reference)
        };
        let update = scene
            .update(&frame, None, Time::from_ns(0))
            .expect("tick 0");
        for i in 0..s.uavs() {
            let e = &update.entities[8 + s.uavs() + i];
            assert_eq!(e.id, format!("envelope/uav{}", i + 1));
            assert_eq!(
                (e.frame_id.as_str(), e.frame_locked),
                (uav_frame(i + 1).as_str(), true)
            );
            let [sphere] = e.spheres.as_slice() else {
                panic!("one sphere: {:?}", e.spheres)
            };
            let r = s.envelopes[i];
            let size = [sphere.size.x, sphere.size.y, sphere.size.z];
            assert_eq!(size, r.map(|r| mm(2.0 * r)));
            assert!(r[2] > r[0], "taller than wide: {r:?}");
            // The transform's rotation after the pose's: the identity.
            let (q, p) = (quaternion_zyx(states[i].attitude), sphere.pose.orientation);
            let w = q.w * p.w - q.x * p.x - q.y * p.y - q.z * p.z;
            assert!((w.abs() - 1.0).abs() < 1e-12, "world orientation w = {w}");
            let red = sphere.color.r > 0.8 && sphere.color.g < 0.2;
            assert_eq!(red, overlapping[i], "UAV {}: {:?}", i + 1, sphere.color);
            assert!(sphere.color.a < 0.5, "see-through");
        }
        // A vehicle whose attitude is lost keeps its entity, with no sphere to place.
        let mut lost = states.clone();
        lost[3].attitude[1] = f64::NAN;
        let frame = frame_at(0, &s, &lost, &reference);
        let update = scene
            .update(&frame, None, Time::from_ns(0))
            .expect("tick 0");
        assert!(update.entities[8 + s.uavs() + 3].spheres.is_empty());
        assert_eq!(update.entities[8 + s.uavs() + 2].spheres.len(), 1);
    }

    #[test]
    fn leaves_out_what_is_not_finite() {
        let s = scenario();
        let mut scene = Scene::new(&s);
        let mut states = vec![PlantState::default(); s.uavs()];
        states[2].position[0] = f64::NAN;
        let reference = Reference::default();
        let frame = frame_at(0, &s, &states, &reference);
        let (uavs, leader) = scene.transforms(&frame, Time::from_ns(0)).expect("tick 0");
        assert!(uavs[2].is_none() && uavs[1].is_some() && leader.is_some());
        let update = scene
            .update(&frame, None, Time::from_ns(0))
            .expect("tick 0");
        let text = serde_json::to_string(&update).expect("JSON");
        assert!(!text.contains("null"), "{text}");
        // UAVs 2-3 and 3-4 lose their edge.
        assert_eq!(update.entities[7].lines[0].points.len(), 6);
    }

    #[test]
    fn an_edge_that_is_down_is_drawn_dashed_apart_from_those_that_carry() {
        let s = scenario();
        let mut scene = Scene::new(&s);
        let states: Vec<PlantState> = (0..s.uavs())
            .map(|i| PlantState {
                position: [2.0 * i as f64, 0.0, 1.0],
                ..Default::default()
            })
            .collect();
        let reference = Reference::default();
        let frame = frame_at(0, &s, &states, &reference);
        // The ring's edges in order: 1-2, 1-5, 2-3, 3-4, 4-5; 2-3 is down.
        let links = LinkState {
            tick: 0,
            up: vec![true, true, false, true, true],
            age: vec![],
            leader_age: vec![],
            leader_up: vec![false],
        };
        let update = scene
            .update(&frame, Some(&links), Time::from_ns(0))
            .expect("tick 0");
        let graph = &update.entities[7];
        assert_eq!(graph.lines[0].points.len(), 8, "four edges carry");
        // The leader link of UAV 1, 1 m from the leader, is down: dashed, none solid.
        assert_eq!(
            graph.lines[2].points.len(),
            0,
            "the leader link carries nothing"
        );
        assert_eq!(
            graph.lines[3].points.len(),
            2 * 4,
            "{:?}",
            graph.lines[3].points
        );
        // UAVs 2 and 3 are 2 m apart: dashes of 0.15 m every 0.25 m.
        let dashed = &graph.lines[1].points;
        assert_eq!(dashed.len(), 2 * 8, "{dashed:?}");
        assert!(
            dashed
                .iter()
                .all(|p| p.y == 0.0 && (2.0..=4.0).contains(&p.x))
        );
        // Without links, the graph has no dashed line at all.
        let plain = scene
            .update(&frame, None, Time::from_ns(0))
            .expect("tick 0");
        assert_eq!(plain.entities[7].lines.len(), 2);
        assert_eq!(plain.entities[7].lines[0].points.len(), 10);
    }
}
