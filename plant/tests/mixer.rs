//! The priority mixer (`vehicle.mixer = "priority"`): exact within the rotor limits, and
//! beyond them roll/pitch before collective thrust before yaw.

mod common;

use quadswarm::config::{MixerKind, VehicleParams};
use quadswarm::messages::Command;
use quadswarm_plant::Mixer;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn params(mixer: MixerKind) -> VehicleParams {
    common::vehicle(mixer)
}

fn cmd(thrust: f64, torque: [f64; 3]) -> Command {
    Command {
        thrust,
        torque,
        ..Default::default()
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

/// Within the limits both mixers realise the command (the clamp mixer exactly, the priority
/// mixer to round-off) and report no saturation.
#[test]
fn within_the_limits_priority_equals_clamp() {
    let clamp = Mixer::new(&params(MixerKind::Clamp));
    let prio = Mixer::new(&params(MixerKind::Priority));
    for c in [
        cmd(9.8, [0.0; 3]),
        cmd(12.0, [5.0, -3.0, 0.5]),
        cmd(8.0, [-10.0, 10.0, -1.0]),
    ] {
        let (a, b) = (clamp.mix(&c), prio.mix(&c));
        assert!(!a.saturated && !b.saturated);
        assert!(close(a.thrust, c.thrust) && close(b.thrust, c.thrust));
        for l in 0..3 {
            assert!(
                close(b.torque[l], c.torque[l]),
                "{l}: {:?} vs {:?}",
                b.torque,
                c.torque
            );
        }
    }
}

/// A yaw demand far beyond what the rotors give: the priority mixer keeps the commanded
/// thrust and roll/pitch torques exactly and gives yaw what is left; clamping each rotor
/// loses roll authority instead.
#[test]
fn a_huge_yaw_demand_does_not_take_roll_authority() {
    let clamp = Mixer::new(&params(MixerKind::Clamp));
    let prio = Mixer::new(&params(MixerKind::Priority));
    let c = cmd(9.8, [40.0, 0.0, 200.0]);
    let (a, b) = (clamp.mix(&c), prio.mix(&c));
    assert!(a.saturated && b.saturated);
    assert!(close(b.thrust, 9.8), "thrust {}", b.thrust);
    assert!(close(b.torque[0], 40.0), "roll {}", b.torque[0]);
    assert!(close(b.torque[1], 0.0), "pitch {}", b.torque[1]);
    assert!(
        b.torque[2] > 0.0 && b.torque[2] < 200.0,
        "yaw {}",
        b.torque[2]
    );
    assert!(
        (a.torque[0] - 40.0).abs() > 1.0,
        "the clamp mixer kept roll ({}): the case does not test anything",
        a.torque[0]
    );
}

/// Roll and pitch beyond the rotors' range: scaled down together, so the torque keeps its
/// direction, and the collective sits where both fit.
#[test]
fn roll_and_pitch_beyond_the_range_keep_their_direction() {
    let prio = Mixer::new(&params(MixerKind::Priority));
    let c = cmd(9.8, [3000.0, -1500.0, 0.0]);
    let b = prio.mix(&c);
    assert!(b.saturated);
    let ratio = b.torque[1] / b.torque[0];
    assert!(close(ratio, -0.5), "pitch/roll {ratio}");
    assert!(b.torque[0] > 0.0 && b.torque[0] < 3000.0);
}

/// Whatever is asked, every rotor stays within its limits, and a feasible thrust with
/// feasible roll/pitch is kept exactly.
#[test]
fn rotor_limits_hold_for_any_command() {
    let p = params(MixerKind::Priority);
    let prio = Mixer::new(&p);
    let mut rng = StdRng::seed_from_u64(8);
    let max = p.rotor_speed_max;
    for _ in 0..20_000 {
        let c = cmd(
            rng.random_range(-5.0..60.0),
            [
                rng.random_range(-3000.0..3000.0),
                rng.random_range(-3000.0..3000.0),
                rng.random_range(-400.0..400.0),
            ],
        );
        let out = prio.mix(&c);
        for w in out.rotor_speeds {
            assert!((0.0..=max + 1e-9).contains(&w), "{w} for {c:?}");
        }
        let no_yaw = prio.mix(&cmd(c.thrust, [c.torque[0], c.torque[1], 0.0]));
        if !no_yaw.saturated {
            assert!(close(out.thrust, c.thrust), "{c:?}: thrust {}", out.thrust);
            assert!(
                close(out.torque[0], c.torque[0]),
                "{c:?}: roll {}",
                out.torque[0]
            );
            assert!(
                close(out.torque[1], c.torque[1]),
                "{c:?}: pitch {}",
                out.torque[1]
            );
        }
    }
}
