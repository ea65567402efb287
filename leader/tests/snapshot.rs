//! Snapshots (keyframes) of the leader: a leader written with postcard and read back into a new
//! value publishes bit for bit the references the original does, on every kind of path.

use std::path::Path;

use quadswarm::Scenario;
use quadswarm::config::PathSpec;
use quadswarm_leader::VirtualLeader;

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

/// paper5 (a polynomial path), line8 (a helix), and paper5 on each other kind of path.
fn scenarios() -> Vec<Scenario> {
    let paper5 = load("paper5.toml");
    let mut out = vec![paper5.clone(), load("line8.toml")];
    for (kind, path) in [
        (
            "hover",
            PathSpec::Hover {
                position: [1.0, -2.0, 3.0],
            },
        ),
        (
            "circle",
            PathSpec::Circle {
                center: [0.5, 0.0, 2.0],
                radius: 3.0,
                omega: 0.2,
            },
        ),
        (
            "lemniscate",
            PathSpec::Lemniscate {
                center: [0.0, 1.0, 2.0],
                radius: 4.0,
                omega: 0.1,
            },
        ),
    ] {
        let mut spec = paper5.spec.clone();
        spec.name = format!("paper5 on a {kind}");
        spec.trajectory.path = path;
        out.push(Scenario::from_spec(spec, &paper5.file).expect("valid variant of paper5"));
    }
    out
}

#[test]
fn a_restored_leader_publishes_bit_for_bit_on_every_kind_of_path() {
    for s in scenarios() {
        let leader = VirtualLeader::new(&s);
        for k in 0..WARMUP_TICKS {
            let r = leader.reference(k);
            assert!(r.n.iter().chain(&r.n_ddot).all(|x| x.is_finite()));
        }
        let key = bytes(&leader);
        let restored: VirtualLeader = postcard::from_bytes(&key).expect("postcard reads it back");
        assert_eq!(
            bytes(&restored),
            key,
            "{}: written back differently",
            s.spec.name
        );
        for k in WARMUP_TICKS..WARMUP_TICKS + FURTHER_TICKS {
            assert_eq!(
                bytes(&leader.reference(k)),
                bytes(&restored.reference(k)),
                "{}: the restored leader departs at tick {k}",
                s.spec.name
            );
        }
        if s.spec.name == "paper5" {
            eprintln!("paper5 leader snapshot (postcard): {} B", key.len());
        }
    }
}

#[test]
fn leaders_of_different_paths_have_different_snapshots() {
    let keys: Vec<Vec<u8>> = scenarios()
        .iter()
        .map(|s| bytes(&VirtualLeader::new(s)))
        .collect();
    for (i, a) in keys.iter().enumerate() {
        for b in &keys[i + 1..] {
            assert_ne!(a, b);
        }
    }
}
