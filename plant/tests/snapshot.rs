//! Snapshots (keyframes) of the plant: a vehicle written with postcard mid-flight and read back
//! into a new value flies on bit for bit as the original does.

mod common;

use std::path::Path;

use quadswarm::Scenario;
use quadswarm::config::{DisturbanceKind, MixerKind};
use quadswarm::messages::Command;
use quadswarm::scenario::Disturbance;
use quadswarm_plant::{QuadrotorPlant, RigidBodyState, RotorOutput};

const WARMUP_TICKS: u64 = 300;
const FURTHER_TICKS: u64 = 300;

fn load(file: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn bytes<T: serde::Serialize>(x: &T) -> Vec<u8> {
    postcard::to_allocvec(x).expect("postcard writes every state")
}

fn restore(b: &[u8]) -> QuadrotorPlant {
    postcard::from_bytes(b).expect("postcard reads back what it wrote")
}

/// A flight-like command of tick `k`: near hover with slow attitude manoeuvres, and every
/// 50 ticks a 5-tick burst of yaw torque that saturates the rotors (both mixers' limits).
fn command(uav: u32, k: u64, gravity: f64) -> Command {
    let t = k as f64 * 1e-3;
    let burst = if k % 50 < 5 { 40.0 } else { 0.0 };
    Command {
        tick: k,
        uav,
        thrust: gravity * (1.0 + 0.05 * (3.0 * t).sin()),
        torque: [
            0.3 * (5.0 * t).sin(),
            0.3 * (4.0 * t).cos(),
            0.05 * (2.0 * t).sin() + burst,
        ],
        ..Command::default()
    }
}

/// One tick; returns what it produced as postcard bytes (f64 as their bits): the state
/// reported before the step and the rotor output.
fn step(p: &mut QuadrotorPlant, k: u64, gravity: f64, dt: f64) -> Vec<u8> {
    let report = p.report();
    let RotorOutput {
        rotor_speeds,
        thrust,
        torque,
        imbalance,
        saturated,
    } = p.step(&command(report.uav, k, gravity), k as f64 * dt, dt);
    bytes(&(report, (rotor_speeds, thrust, torque, imbalance, saturated)))
}

/// Flies `plant`, snapshots it, restores it into a second plant, then flies both on: every
/// tick's output must be bit-identical, and so must the final snapshots. Returns the original.
fn assert_restored_plant_flies_on_bit_for_bit(
    mut plant: QuadrotorPlant,
    gravity: f64,
    dt: f64,
) -> QuadrotorPlant {
    let fresh = bytes(&plant);
    for k in 0..WARMUP_TICKS {
        step(&mut plant, k, gravity, dt);
    }
    let r = plant.report();
    assert!(r.saturated_ticks > 0, "the bursts saturate the rotors");
    assert!(r.position.iter().chain(&r.attitude).all(|x| x.is_finite()));
    let key = bytes(&plant);
    assert_ne!(
        key, fresh,
        "a flown plant's snapshot differs from a fresh one"
    );
    let mut restored = restore(&key);
    assert_eq!(bytes(&restored), key, "written back differently");
    for k in WARMUP_TICKS..WARMUP_TICKS + FURTHER_TICKS {
        let (a, b) = (
            step(&mut plant, k, gravity, dt),
            step(&mut restored, k, gravity, dt),
        );
        assert!(a == b, "the restored plant departs at tick {k}");
    }
    assert_eq!(bytes(&plant), bytes(&restored), "the final states differ");
    plant
}

#[test]
fn a_restored_paper5_plant_flies_on_bit_for_bit() {
    // The paper's disturbances, the clamping mixer, the initial states of the file.
    let s = load("paper5.toml");
    assert_eq!(s.spec.disturbance.kind, DisturbanceKind::Paper);
    let mut sizes = Vec::new();
    for i in 0..s.uavs() {
        let plant = QuadrotorPlant::from_scenario(&s, i);
        let flown = assert_restored_plant_flies_on_bit_for_bit(plant, s.spec.gravity, s.dt());
        sizes.push(bytes(&flown).len());
    }
    eprintln!("paper5 plant snapshots (postcard): {sizes:?} B");
}

#[test]
fn a_restored_plant_with_the_priority_mixer_flies_on_bit_for_bit() {
    let paper5 = load("paper5.toml");
    let mut spec = paper5.spec.clone();
    spec.vehicle.default.mixer = MixerKind::Priority;
    let s = Scenario::from_spec(spec, &paper5.file).expect("valid variant of paper5");
    for i in 0..s.uavs() {
        let plant = QuadrotorPlant::from_scenario(&s, i);
        assert_restored_plant_flies_on_bit_for_bit(plant, s.spec.gravity, s.dt());
    }
}

#[test]
fn a_nan_state_survives_the_snapshot_bit_for_bit() {
    // A NaN with a payload, and the fault injection's NaN.
    let payload = f64::from_bits(0x7ff8_dead_beef_0001);
    let initial = RigidBodyState {
        position: [payload, 0.0, 1.0],
        ..RigidBodyState::default()
    };
    let mut plant = QuadrotorPlant::new(
        1,
        common::vehicle(MixerKind::Clamp),
        9.8,
        Disturbance::new(DisturbanceKind::Paper),
        initial,
    );
    plant.inject_nan();
    let restored = restore(&bytes(&plant));
    assert_eq!(restored.state().position[0].to_bits(), payload.to_bits());
    assert_eq!(
        restored.state().velocity[0].to_bits(),
        f64::NAN.to_bits(),
        "the injected NaN"
    );
    assert_eq!(bytes(&restored), bytes(&plant));
}
