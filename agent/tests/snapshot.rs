//! Snapshots (keyframes) of a flying swarm: every role's state written with postcard and read
//! back into new values flies on bit for bit as the original does, tick by tick.
//!
//! The swarm is flown closed loop as the agent's bench does it (plants report, the leader
//! publishes, agents share, agents command, plants integrate: docs/model.md §9.1), so that
//! every controller and observer state is away from its initial value when it is snapshotted.

use std::path::Path;

use quadswarm::Scenario;
use quadswarm::config::EstimatorGains;
use quadswarm::messages::{PlantState, SharedData};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};
use quadswarm_leader::VirtualLeader;
use quadswarm_plant::QuadrotorPlant;

/// Ticks flown before the snapshot (0.3 s at dt = 1 ms), and after it.
const WARMUP_TICKS: u64 = 300;
const FURTHER_TICKS: u64 = 300;

/// A shipped scenario without its safety layer: the layer holds no state of its own (only its
/// settings, which a snapshot carries), and its sensing comes from the leader's process, which
/// this swarm of pure roles does not fly.
fn load(file: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(file);
    let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut spec = s.spec;
    spec.remedies.safety_filter = None;
    Scenario::from_spec(spec, &path).expect("the same scenario without the layer")
}

fn bytes<T: serde::Serialize>(x: &T) -> Vec<u8> {
    postcard::to_allocvec(x).expect("postcard writes every state")
}

fn restore<T: serde::de::DeserializeOwned>(b: &[u8]) -> T {
    postcard::from_bytes(b).expect("postcard reads back what it wrote")
}

/// Every role's snapshot, each on its own as a role process would write it.
#[derive(Debug, Clone, PartialEq)]
struct Keyframe {
    leader: Vec<u8>,
    agents: Vec<Vec<u8>>,
    plants: Vec<Vec<u8>>,
}

/// The whole swarm of a scenario, flown in process.
struct Swarm {
    leader: VirtualLeader,
    agents: Vec<Agent>,
    plants: Vec<QuadrotorPlant>,
}

impl Swarm {
    fn new(s: &Scenario) -> Self {
        let n = s.uavs();
        Self {
            leader: VirtualLeader::new(s),
            agents: (0..n)
                .map(|i| Agent::new(AgentConfig::from_scenario(s, i)))
                .collect(),
            plants: (0..n)
                .map(|i| QuadrotorPlant::from_scenario(s, i))
                .collect(),
        }
    }

    fn keyframe(&self) -> Keyframe {
        Keyframe {
            leader: bytes(&self.leader),
            agents: self.agents.iter().map(bytes).collect(),
            plants: self.plants.iter().map(bytes).collect(),
        }
    }

    fn restore(k: &Keyframe) -> Self {
        Self {
            leader: restore(&k.leader),
            agents: k.agents.iter().map(|b| restore(b)).collect(),
            plants: k.plants.iter().map(|b| restore(b)).collect(),
        }
    }

    fn states(&self) -> Vec<PlantState> {
        self.plants.iter().map(QuadrotorPlant::report).collect()
    }

    /// One tick of the swarm; returns everything it produced as postcard bytes (f64 as their
    /// bits): each UAV's state, shared data, command, telemetry and rotor output.
    fn step(&mut self) -> Vec<u8> {
        let tick = self.agents[0].tick();
        let dt = self.agents[0].config().dt;
        let states = self.states();
        let shared: Vec<SharedData> = self
            .agents
            .iter()
            .zip(&states)
            .map(|(a, st)| a.shared_data(st))
            .collect();
        let reference = self.leader.reference(tick);
        let mut record = bytes(&reference);
        for ((agent, plant), (state, own_shared)) in self
            .agents
            .iter_mut()
            .zip(&mut self.plants)
            .zip(states.iter().zip(&shared))
        {
            let cfg = agent.config();
            let neighbours: Vec<SharedData> = cfg.neighbours.iter().map(|&j| shared[j]).collect();
            let leader = (cfg.d_i > 0.0).then_some(&reference);
            let out = agent
                .step(&AgentInputs {
                    own: state,
                    neighbours: &neighbours,
                    leader,
                    traffic: None,
                })
                .expect("agent step");
            let rotors = plant.step(&out.command, tick as f64 * dt, dt);
            record.extend(bytes(&(
                state,
                own_shared,
                out.command,
                out.telemetry,
                (
                    rotors.rotor_speeds,
                    rotors.thrust,
                    rotors.torque,
                    rotors.imbalance,
                    rotors.saturated,
                ),
            )));
        }
        record
    }

    fn fly(&mut self, ticks: u64) {
        for _ in 0..ticks {
            self.step();
        }
    }
}

/// Flies `s` for [`WARMUP_TICKS`], snapshots every role, restores the snapshot into a second
/// swarm, then flies both [`FURTHER_TICKS`] more: every tick's output must be bit-identical,
/// and so must the final snapshots. Returns the flown swarm.
fn assert_restored_swarm_flies_on_bit_for_bit(s: &Scenario) -> Swarm {
    let mut swarm = Swarm::new(s);
    swarm.fly(WARMUP_TICKS);
    assert!(
        swarm.states().iter().all(|st| st
            .position
            .iter()
            .chain(&st.attitude)
            .all(|x| x.is_finite())),
        "{}: the swarm left the finite range in the warm-up",
        s.spec.name
    );
    let key = swarm.keyframe();
    let mut restored = Swarm::restore(&key);
    assert!(
        restored.keyframe() == key,
        "{}: a restored snapshot is written back differently",
        s.spec.name
    );
    for k in 0..FURTHER_TICKS {
        let (a, b) = (swarm.step(), restored.step());
        assert!(
            a == b,
            "{}: the restored swarm departs at tick {}",
            s.spec.name,
            WARMUP_TICKS + k
        );
    }
    assert!(
        swarm.keyframe() == restored.keyframe(),
        "{}: the final states differ",
        s.spec.name
    );
    swarm
}

/// paper5 with the remedies' alternatives to what it sets: the sign estimator of the leader's
/// velocity instead of the leader-motion observer, the first-order position observer instead
/// of the ramp one (each pair is exclusive, so no one scenario has all of them).
fn paper5_with_the_alternative_observers() -> Scenario {
    let s = load("paper5.toml");
    let mut spec = s.spec.clone();
    let r = &mut spec.remedies;
    r.leader_motion_observer = None;
    r.leader_velocity_estimator = Some(EstimatorGains {
        eps1: 2.0,
        eps2: 2.0,
    });
    r.disturbance_observer.position = r.disturbance_observer.position_ramp.take();
    Scenario::from_spec(spec, &s.file).expect("valid variant of paper5")
}

#[test]
fn a_restored_paper5_swarm_flies_on_bit_for_bit() {
    let s = load("paper5.toml");
    // Every stateful remedy but the two alternatives of the next test: each of the agent's
    // optional observers is built from its remedy (Agent::new), so each is live here.
    let r = &s.spec.remedies;
    let d = &r.disturbance_observer;
    assert!(r.yaw_observer.is_some() && r.leader_motion_observer.is_some());
    assert!(r.leader_position_observer.is_some() && r.attitude_command_filter.is_some());
    assert!(d.position_ramp.is_some() && d.velocity.is_some() && d.attitude.is_some());
    let swarm = assert_restored_swarm_flies_on_bit_for_bit(&s);

    // The observers carry state: a follower's shared estimates have moved off zero.
    let states = swarm.states();
    let follower = swarm.agents[2].shared_data(&states[2]);
    assert!(follower.yaw_rate_estimate != 0.0, "{follower:?}");
    assert!(
        follower.leader_acceleration_estimate != [0.0; 3],
        "{follower:?}"
    );
    assert!(
        follower.position_disturbance_estimate != [0.0; 3],
        "{follower:?}"
    );
    assert!(
        follower.leader_position_estimate != [0.0; 3],
        "{follower:?}"
    );

    let key = swarm.keyframe();
    eprintln!(
        "paper5 snapshots (postcard): agent {:?} B, plant {:?} B, leader {} B",
        key.agents.iter().map(Vec::len).collect::<Vec<_>>(),
        key.plants.iter().map(Vec::len).collect::<Vec<_>>(),
        key.leader.len()
    );
}

#[test]
fn a_restored_swarm_with_the_alternative_observers_flies_on_bit_for_bit() {
    let s = paper5_with_the_alternative_observers();
    let d = &s.spec.remedies.disturbance_observer;
    assert!(s.spec.remedies.leader_velocity_estimator.is_some() && d.position.is_some());
    let swarm = assert_restored_swarm_flies_on_bit_for_bit(&s);
    let states = swarm.states();
    let follower = swarm.agents[2].shared_data(&states[2]);
    assert!(
        follower.leader_velocity_estimate != [0.0; 3],
        "{follower:?}"
    );
}

#[test]
fn a_restored_swarm_of_the_printed_law_flies_on_bit_for_bit() {
    // No remedy: the sign estimator of the yaw (31), no observer at all.
    let s = load("paper5-printed.toml");
    assert!(s.spec.remedies.yaw_observer.is_none());
    assert_restored_swarm_flies_on_bit_for_bit(&s);
}

#[test]
fn a_restored_swarm_on_a_path_graph_flies_on_bit_for_bit() {
    // 8 UAVs, 7 hops deep, a helix, two vehicle masses.
    assert_restored_swarm_flies_on_bit_for_bit(&load("line8.toml"));
}

#[test]
fn a_flown_agent_snapshot_differs_from_a_fresh_one() {
    for s in [load("paper5.toml"), paper5_with_the_alternative_observers()] {
        let fresh = Swarm::new(&s).keyframe();
        let mut swarm = Swarm::new(&s);
        swarm.fly(WARMUP_TICKS);
        let flown = swarm.keyframe();
        for (i, (a, b)) in fresh.agents.iter().zip(&flown.agents).enumerate() {
            assert_ne!(a, b, "{}: agent {i}", s.spec.name);
        }
        for (i, (a, b)) in fresh.plants.iter().zip(&flown.plants).enumerate() {
            assert_ne!(a, b, "{}: plant {i}", s.spec.name);
        }
    }
}

#[test]
fn a_nan_state_survives_the_snapshot_bit_for_bit() {
    let s = load("paper5.toml");
    let mut swarm = Swarm::new(&s);
    swarm.fly(WARMUP_TICKS);
    swarm.agents[2].inject_nan();
    swarm.plants[3].inject_nan();
    let key = swarm.keyframe();
    let mut restored = Swarm::restore(&key);
    assert!(restored.keyframe() == key);
    let nan = bytes(&f64::NAN);
    assert!(
        key.agents[2].windows(nan.len()).any(|w| w == nan),
        "the agent's snapshot holds the NaN"
    );
    assert!(restored.plants[3].state().velocity[0].is_nan());
    for k in 0..10 {
        assert!(swarm.step() == restored.step(), "tick {k} after the NaN");
    }
}
