//! `quadswarm new`'s generator (`quadswarm::generate`): every generated file loads, its graph
//! satisfies Lemma 1, a seed always gives the same file, and every generated number is what
//! the spec asked for, checked here from the scenario's own formulas, not the generator's.

use std::collections::BTreeSet;
use std::path::Path;

use quadswarm::Scenario;
use quadswarm::config::{DisturbanceKind, PathSpec};
use quadswarm::generate::{
    GenerateError, GenerateSpec, GraphKind, LeaderLinks, RandomDensity, TrajectoryKind, generate,
};

const PAPER5_CALM: &str = include_str!("../configs/paper5-calm.toml");

fn spec(uavs: usize, graph: GraphKind) -> GenerateSpec {
    GenerateSpec {
        uavs,
        graph,
        ..GenerateSpec::default()
    }
}

/// Generates and loads, as `quadswarm check` would.
fn load(spec: &GenerateSpec) -> (String, Scenario) {
    let text = generate(spec).unwrap_or_else(|e| panic!("{spec:?}: {e}"));
    let s = Scenario::from_toml(&text, Path::new("generated.toml"))
        .unwrap_or_else(|e| panic!("{spec:?} does not load: {e}\n{text}"));
    (text, s)
}

fn error(spec: &GenerateSpec) -> GenerateError {
    match generate(spec) {
        Ok(_) => panic!("{spec:?} was accepted"),
        Err(e) => e,
    }
}

/// Hops from the nearest leader-linked UAV, by breadth-first search over the file's edges;
/// `None` for a UAV no leader-linked UAV reaches.
fn hops(s: &Scenario) -> Vec<Option<usize>> {
    let n = s.spec.graph.uavs;
    let mut adjacent = vec![Vec::new(); n + 1];
    for &[a, b] in &s.spec.graph.edges {
        adjacent[a].push(b);
        adjacent[b].push(a);
    }
    let mut hops = vec![None; n + 1];
    let mut frontier = s.spec.graph.leader.clone();
    frontier.iter().for_each(|&i| hops[i] = Some(0));
    let mut depth = 0;
    while !frontier.is_empty() {
        depth += 1;
        let mut next = Vec::new();
        for &i in &frontier {
            for &j in &adjacent[i] {
                if hops[j].is_none() {
                    hops[j] = Some(depth);
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    hops[1..].to_vec()
}

fn assert_lemma1(s: &Scenario, what: &str) {
    assert!(
        hops(s).iter().all(Option::is_some),
        "{what}: a UAV is unreachable from the leader"
    );
    let ev = s.graph.lemma1_eigenvalues();
    assert!(ev[0] > 1e-9, "{what}: eigenvalues of L + D {ev:?}");
}

fn edge_set(s: &Scenario) -> BTreeSet<[usize; 2]> {
    s.spec
        .graph
        .edges
        .iter()
        .map(|&[a, b]| [a.min(b), a.max(b)])
        .collect()
}

/// `n(0)` from the trajectory section, by the formulas of `src/scenario/trajectory.rs`.
fn n0(path: &PathSpec) -> [f64; 3] {
    let c0 = |c: &[f64]| c.first().copied().unwrap_or(0.0);
    match path {
        PathSpec::Hover { position } => *position,
        PathSpec::Circle { center, radius, .. } | PathSpec::Helix { center, radius, .. } => {
            [center[0] + radius, center[1], center[2]]
        }
        PathSpec::Lemniscate { center, .. } => *center,
        PathSpec::Polynomial { x, y, z } => [c0(x), c0(y), c0(z)],
    }
}

/// `F_i(0) = r [cos(2 pi i / N + phase), sin(..), 0] + offset_i` (`src/scenario/formation.rs`).
fn formation0(s: &Scenario, id: usize) -> [f64; 3] {
    let f = &s.spec.formation;
    let n = s.spec.graph.uavs as f64;
    let angle = 2.0 * std::f64::consts::PI * id as f64 / n + f.phase;
    let o = f.offsets.get(id - 1).copied().unwrap_or([0.0; 3]);
    [
        f.radius * angle.cos() + o[0],
        f.radius * angle.sin() + o[1],
        o[2],
    ]
}

/// `|h_i(0) - n(0) - F_i(0)|` per UAV.
fn start_offsets(s: &Scenario) -> Vec<f64> {
    let n = n0(&s.spec.trajectory.path);
    s.spec
        .initial
        .positions
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let f = formation0(s, k + 1);
            (0..3)
                .map(|l| (h[l] - n[l] - f[l]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

#[test]
fn every_graph_and_trajectory_loads_and_satisfies_lemma1() {
    for graph in GraphKind::ALL {
        for trajectory in TrajectoryKind::ALL {
            for uavs in [2, 5, 12] {
                let sp = GenerateSpec {
                    trajectory,
                    seed: 3,
                    ..spec(uavs, graph)
                };
                let (_, s) = load(&sp);
                let what = format!("{graph} {trajectory} N={uavs}");
                assert_eq!(s.uavs(), uavs, "{what}");
                assert_eq!(s.spec.name, format!("{graph}{uavs}-{trajectory}-s3"));
                assert_eq!(s.ticks, 120_000, "{what}");
                assert_lemma1(&s, &what);
                let kind = match s.spec.trajectory.path {
                    PathSpec::Hover { .. } => TrajectoryKind::Hover,
                    PathSpec::Circle { .. } => TrajectoryKind::Circle,
                    PathSpec::Helix { .. } => TrajectoryKind::Helix,
                    PathSpec::Polynomial { .. } => TrajectoryKind::Polynomial,
                    PathSpec::Lemniscate { .. } => TrajectoryKind::Lemniscate,
                };
                assert_eq!(kind, trajectory, "{what}");
            }
        }
    }
}

#[test]
fn a_single_uav_loads() {
    for graph in [
        GraphKind::Ring,
        GraphKind::Path,
        GraphKind::Complete,
        GraphKind::Random,
    ] {
        let (_, s) = load(&spec(1, graph));
        assert!(s.spec.graph.edges.is_empty());
        assert_eq!(s.spec.graph.leader, [1]);
        assert_eq!(s.spec.formation.radius, 0.0);
    }
}

#[test]
fn graph_shapes_are_as_named() {
    let n = 9;
    let (_, ring) = load(&spec(n, GraphKind::Ring));
    assert_eq!(ring.spec.graph.edges.len(), n);
    assert!(ring.graph.neighbours(0).len() == 2);
    let (_, path) = load(&spec(n, GraphKind::Path));
    assert_eq!(path.spec.graph.edges.len(), n - 1);
    assert_eq!(hops(&path)[n - 1], Some(n - 1), "the far end of the path");
    let (_, complete) = load(&spec(n, GraphKind::Complete));
    assert_eq!(complete.spec.graph.edges.len(), n * (n - 1) / 2);
    let star = GenerateSpec {
        hub: Some(4),
        ..spec(n, GraphKind::Star)
    };
    let (_, star) = load(&star);
    assert!(star.spec.graph.edges.iter().all(|e| e.contains(&4)));
    assert_eq!(star.spec.graph.leader, [4], "the hub sees the leader");
    assert_eq!(star.graph.max_hops_from_leader(), 1);
}

#[test]
fn the_paper_ring_is_paper5_calms() {
    let (_, s) = load(&spec(5, GraphKind::Ring));
    let paper = Scenario::from_toml(PAPER5_CALM, Path::new("paper5-calm.toml")).expect("loads");
    assert_eq!(edge_set(&s), edge_set(&paper));
    assert_eq!(s.spec.graph.leader, paper.spec.graph.leader);
    let (a, b) = (
        s.graph.lemma1_min_eigenvalue(),
        paper.graph.lemma1_min_eigenvalue(),
    );
    assert!((a - b).abs() < 1e-12, "{a} vs {b}");
}

#[test]
fn controller_settings_are_paper5_calms() {
    let paper = Scenario::from_toml(PAPER5_CALM, Path::new("paper5-calm.toml")).expect("loads");
    let p = &paper.spec;
    for disturbance in [DisturbanceKind::None, DisturbanceKind::Paper] {
        let (_, s) = load(&GenerateSpec {
            disturbance,
            ..spec(7, GraphKind::Random)
        });
        let g = &s.spec;
        assert_eq!(format!("{:?}", g.gains), format!("{:?}", p.gains));
        assert_eq!(format!("{:?}", g.delta), format!("{:?}", p.delta));
        assert_eq!(format!("{:?}", g.remedies), format!("{:?}", p.remedies));
        assert_eq!(g.vehicle.default, p.vehicle.default);
        assert_eq!(g.gravity, p.gravity);
        assert_eq!(g.disturbance.kind, disturbance);
    }
}

#[test]
fn every_section_is_commented() {
    let sp = GenerateSpec {
        mass: Some([2.0, 3.0]),
        ..spec(6, GraphKind::Random)
    };
    let (text, _) = load(&sp);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("# Generated by"));
    assert!(
        lines[1].starts_with("#   quadswarm new --uavs 6 --graph random --seed 0 "),
        "the command that makes the file again: {}",
        lines[1]
    );
    for (k, line) in lines.iter().enumerate() {
        // Each table header (the first of the overrides too) has a comment right above it.
        let first_override =
            line.starts_with("[[") && !text[..].lines().take(k).any(|l| l == *line);
        if line.starts_with('[') && (!line.starts_with("[[") || first_override) {
            assert!(
                lines[k - 1].starts_with('#'),
                "no comment above `{line}`:\n{text}"
            );
        }
    }
    for fact in ["hops", "smallest eigenvalue of L + D", "paper5-calm's"] {
        assert!(text.contains(fact), "the text does not mention `{fact}`");
    }
}

#[test]
fn a_seed_gives_the_same_text() {
    let sp = GenerateSpec {
        mass: Some([2.0, 3.5]),
        offset: 2.0,
        seed: 42,
        ..spec(15, GraphKind::Random)
    };
    let first = generate(&sp).expect("generates");
    assert_eq!(generate(&sp).expect("generates"), first);
    // A change of mass range does not move the graph or the starts (separate streams).
    let other_mass = GenerateSpec {
        mass: Some([1.0, 2.0]),
        ..sp.clone()
    };
    let (_, a) = load(&sp);
    let (_, b) = load(&other_mass);
    assert_eq!(a.spec.graph.edges, b.spec.graph.edges);
    assert_eq!(a.spec.initial.positions, b.spec.initial.positions);
}

#[test]
fn different_seeds_give_different_random_graphs() {
    let graphs: BTreeSet<Vec<[usize; 2]>> = (0..20)
        .map(|seed| {
            let (_, s) = load(&GenerateSpec {
                seed,
                ..spec(12, GraphKind::Random)
            });
            s.spec.graph.edges.clone()
        })
        .collect();
    assert!(
        graphs.len() >= 19,
        "only {} distinct graphs of 20",
        graphs.len()
    );
}

#[test]
fn random_graphs_are_connected_from_the_leader_for_many_seeds() {
    for seed in 0..200u64 {
        let uavs = 2 + (seed as usize * 7) % 39; // 2..=40
        let density = match seed % 3 {
            0 => None,
            1 => Some(RandomDensity::ExtraEdgeProbability(0.0)), // the spanning tree alone
            _ => Some(RandomDensity::AverageDegree(3.0_f64.min(uavs as f64 - 1.0))),
        };
        let leaders = LeaderLinks::Count(1 + seed as usize % 3.min(uavs));
        let sp = GenerateSpec {
            seed,
            density,
            leaders,
            ..spec(uavs, GraphKind::Random)
        };
        let (_, s) = load(&sp);
        assert_lemma1(&s, &format!("seed {seed}, {uavs} UAVs"));
        if density == Some(RandomDensity::ExtraEdgeProbability(0.0)) {
            assert_eq!(s.spec.graph.edges.len(), uavs - 1, "a tree");
        }
    }
}

#[test]
fn average_degree_is_met() {
    for (uavs, degree) in [(10, 4.0), (40, 6.0), (7, 6.0), (10, 1.8)] {
        let (_, s) = load(&GenerateSpec {
            density: Some(RandomDensity::AverageDegree(degree)),
            ..spec(uavs, GraphKind::Random)
        });
        let got = 2.0 * s.spec.graph.edges.len() as f64 / uavs as f64;
        assert!(
            (got - degree).abs() <= 1.0 / uavs as f64,
            "{uavs} UAVs: degree {got}, asked {degree}"
        );
    }
}

#[test]
fn leader_links_are_as_asked_or_spread() {
    let with = |graph, leaders| {
        let (_, s) = load(&GenerateSpec {
            leaders,
            ..spec(12, graph)
        });
        s.spec.graph.leader
    };
    assert_eq!(with(GraphKind::Ring, LeaderLinks::Count(3)), [1, 5, 9]);
    assert_eq!(with(GraphKind::Path, LeaderLinks::Ids(vec![7, 2])), [2, 7]);
    assert_eq!(with(GraphKind::Star, LeaderLinks::Count(1)), [1]);
    assert_eq!(with(GraphKind::Star, LeaderLinks::Count(3)), [1, 2, 7]);
    assert_eq!(with(GraphKind::Random, LeaderLinks::Count(12)).len(), 12);
}

#[test]
fn masses_lie_in_the_range() {
    let (lo, hi) = (1.8, 3.2);
    let (_, s) = load(&GenerateSpec {
        mass: Some([lo, hi]),
        seed: 9,
        ..spec(30, GraphKind::Ring)
    });
    let overridden: BTreeSet<usize> = s.spec.vehicle.overrides.iter().map(|o| o.uav).collect();
    assert_eq!(overridden, (1..=30).collect(), "one override per UAV");
    let masses: Vec<f64> = s.vehicles.iter().map(|v| v.mass).collect();
    assert!(masses.iter().all(|m| (lo..=hi).contains(m)), "{masses:?}");
    let distinct: BTreeSet<u64> = masses.iter().map(|m| m.to_bits()).collect();
    assert!(distinct.len() > 20, "drawn, not constant: {masses:?}");
    // Without a range every UAV keeps paper5-calm's vehicle.
    let (_, plain) = load(&spec(4, GraphKind::Ring));
    assert!(plain.spec.vehicle.overrides.is_empty());
    // A point range is allowed: every UAV has that mass.
    let (_, point) = load(&GenerateSpec {
        mass: Some([3.0, 3.0]),
        ..spec(4, GraphKind::Ring)
    });
    assert!(point.vehicles.iter().all(|v| v.mass == 3.0));
}

#[test]
fn starts_are_at_the_offset_from_the_formation() {
    for trajectory in TrajectoryKind::ALL {
        for (uavs, offset) in [(1, 0.7), (6, 1.5), (25, 3.0), (5, 0.0)] {
            let (_, s) = load(&GenerateSpec {
                trajectory,
                offset,
                seed: 11,
                ..spec(uavs, GraphKind::Path)
            });
            for (k, d) in start_offsets(&s).into_iter().enumerate() {
                // The file has micrometres: each coordinate within 0.5e-6 m.
                assert!(
                    (d - offset).abs() < 1e-6,
                    "{trajectory} N={uavs}: UAV {} starts {d} m off, asked {offset}",
                    k + 1
                );
            }
        }
    }
}

#[test]
fn start_directions_differ() {
    let (_, s) = load(&GenerateSpec {
        offset: 1.0,
        ..spec(8, GraphKind::Ring)
    });
    let n = n0(&s.spec.trajectory.path);
    let dirs: BTreeSet<[i64; 3]> = (1..=8)
        .map(|id| {
            let (h, f) = (s.spec.initial.positions[id - 1], formation0(&s, id));
            [0, 1, 2].map(|l| ((h[l] - n[l] - f[l]) * 1e3).round() as i64)
        })
        .collect();
    assert_eq!(dirs.len(), 8, "every UAV its own direction");
}

#[test]
fn formation_neighbours_keep_clear() {
    for uavs in [2, 5, 12, 40] {
        let (_, s) = load(&spec(uavs, GraphKind::Ring));
        let (a, b) = (formation0(&s, 1), formation0(&s, 2));
        let gap = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(gap >= 1.0 - 1e-9, "{uavs} UAVs: neighbours {gap} m apart");
    }
}

#[test]
fn timing_and_check_window_follow_the_spec() {
    let (_, s) = load(&GenerateSpec {
        duration: 30.0,
        dt: 0.002,
        name: Some("short-one".into()),
        disturbance: DisturbanceKind::Paper,
        ..spec(3, GraphKind::Complete)
    });
    assert_eq!(s.spec.name, "short-one");
    assert_eq!(s.ticks, 15_000);
    assert_eq!(s.spec.check.settle_time, 27.5);
    assert_eq!(
        s.spec.check.tolerance, 0.2,
        "the battery's target with disturbances"
    );
    // dt = 2 ms is past what the template's leader-motion and yaw observers (400 1/s) allow:
    // their gain is scaled to 0.4 / dt, and the file says so.
    let motion = s
        .spec
        .remedies
        .leader_motion_observer
        .expect("the observer");
    assert_eq!(motion.gain, 200.0);
    assert_eq!(s.spec.remedies.yaw_observer.map(|o| o.gain), Some(200.0));
    let (text, _) = load(&GenerateSpec {
        dt: 0.002,
        ..spec(3, GraphKind::Complete)
    });
    assert!(
        text.contains("scaled to 0.4 / dt for dt = 0.002 s"),
        "{text}"
    );
    let (_, calm) = load(&spec(3, GraphKind::Complete));
    assert_eq!(calm.spec.check.tolerance, 0.05, "paper5-calm's without");
    assert!(calm.spec.check.require_falling);
}

#[test]
fn bad_input_gives_the_documented_errors() {
    use GenerateError as E;
    // The spec, which variant it must give, what its message must say.
    type Is = fn(&E) -> bool;
    let cases: Vec<(GenerateSpec, Is, &str)> = vec![
        (
            spec(0, GraphKind::Ring),
            |e| matches!(e, E::NoUavs),
            "at least 1 UAV",
        ),
        (
            spec(1001, GraphKind::Ring),
            |e| matches!(e, E::TooManyUavs { .. }),
            "more than the 1000",
        ),
        (
            spec(1, GraphKind::Star),
            |e| matches!(e, E::StarTooSmall { uavs: 1 }),
            "at least 2 UAVs",
        ),
        (
            GenerateSpec {
                hub: Some(6),
                ..spec(5, GraphKind::Star)
            },
            |e| matches!(e, E::HubOutOfRange { hub: 6, uavs: 5 }),
            "hub: UAV id 6 out of range 1..=5",
        ),
        (
            GenerateSpec {
                hub: Some(2),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::HubWithoutStar { .. }),
            "only the star graph",
        ),
        (
            GenerateSpec {
                density: Some(RandomDensity::AverageDegree(3.0)),
                ..spec(5, GraphKind::Path)
            },
            |e| matches!(e, E::DensityWithoutRandom { .. }),
            "only the random graph",
        ),
        (
            GenerateSpec {
                density: Some(RandomDensity::ExtraEdgeProbability(1.5)),
                ..spec(5, GraphKind::Random)
            },
            |e| matches!(e, E::ExtraEdgeProbability { .. }),
            "must lie in [0, 1]",
        ),
        (
            GenerateSpec {
                density: Some(RandomDensity::AverageDegree(5.0)),
                ..spec(5, GraphKind::Random)
            },
            |e| matches!(e, E::AverageDegree { .. }),
            "must lie in [1.6, 4]",
        ),
        (
            GenerateSpec {
                density: Some(RandomDensity::AverageDegree(1.0)),
                ..spec(5, GraphKind::Random)
            },
            |e| matches!(e, E::AverageDegree { .. }),
            "a spanning tree",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Ids(vec![]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::NoLeaderLinks),
            "Lemma 1",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Ids(vec![1, 6]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::LeaderIdOutOfRange { id: 6, uavs: 5 }),
            "leaders: UAV id 6 out of range 1..=5",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Ids(vec![0]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::LeaderIdOutOfRange { id: 0, .. }),
            "out of range",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Ids(vec![2, 3, 2]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::DuplicateLeader { id: 2 }),
            "listed twice",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Count(0),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::LeaderCount { count: 0, .. }),
            "must lie in 1..=5",
        ),
        (
            GenerateSpec {
                leaders: LeaderLinks::Count(6),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::LeaderCount { count: 6, .. }),
            "must lie in 1..=5",
        ),
        (
            GenerateSpec {
                mass: Some([3.0, 2.0]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::MassRange { .. }),
            "0 < min <= max",
        ),
        (
            GenerateSpec {
                mass: Some([0.0, 2.0]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::MassRange { .. }),
            "0 < min <= max",
        ),
        (
            GenerateSpec {
                mass: Some([2.0, f64::NAN]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::MassRange { .. }),
            "finite",
        ),
        (
            GenerateSpec {
                mass: Some([2.0, 9.0]),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::TooHeavy { .. }),
            "could not hover",
        ),
        (
            GenerateSpec {
                offset: -1.0,
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::Offset { .. }),
            ">= 0",
        ),
        (
            GenerateSpec {
                offset: f64::INFINITY,
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::Offset { .. }),
            "finite",
        ),
        (
            GenerateSpec {
                dt: 0.0,
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::Dt { .. }),
            "> 0",
        ),
        (
            GenerateSpec {
                duration: 0.0005,
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::Duration { .. }),
            "at least one tick",
        ),
        (
            // Longer than the leader-position observer's explicit Euler allows (c dt <= 1).
            GenerateSpec {
                dt: 0.02,
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::DtTooLong { .. }),
            "needs dt <= 0.01 s (its leader-position observer, gain 100 1/s",
        ),
        (
            GenerateSpec {
                name: Some("my run/1".into()),
                ..spec(5, GraphKind::Ring)
            },
            |e| matches!(e, E::Name { .. }),
            "letters, digits",
        ),
    ];
    for (sp, is_expected, message) in cases {
        let e = error(&sp);
        assert!(is_expected(&e), "{sp:?}: unexpected error {e:?}");
        assert!(
            e.to_string().contains(message),
            "`{e}` does not say `{message}`"
        );
    }
}

#[test]
fn names_parse_and_unknown_ones_are_refused() {
    for g in GraphKind::ALL {
        assert_eq!(g.name().parse::<GraphKind>(), Ok(g));
    }
    for t in TrajectoryKind::ALL {
        assert_eq!(t.name().parse::<TrajectoryKind>(), Ok(t));
    }
    let e = "tree".parse::<GraphKind>().expect_err("unknown graph");
    assert_eq!(
        e.to_string(),
        "unknown graph `tree`: expected one of ring, path, star, complete, random"
    );
    assert_eq!(
        quadswarm::generate::parse_disturbance("paper"),
        Ok(DisturbanceKind::Paper)
    );
}

#[test]
fn yaw_rate_is_the_trajectorys_unless_asked() {
    for trajectory in TrajectoryKind::ALL {
        let (text, s) = load(&GenerateSpec {
            trajectory,
            ..spec(4, GraphKind::Ring)
        });
        let paper = if trajectory == TrajectoryKind::Polynomial {
            1.0
        } else {
            0.0
        };
        assert_eq!(s.spec.trajectory.yaw.rate, paper, "{trajectory} by default");
        assert!(!text.contains("--yaw-rate"), "{trajectory}: no flag asked");
        for rate in [0.0, 0.37, -0.5] {
            let sp = GenerateSpec {
                trajectory,
                yaw_rate: Some(rate),
                ..spec(4, GraphKind::Ring)
            };
            let (text, s) = load(&sp);
            assert_eq!(
                s.spec.trajectory.yaw.rate, rate,
                "{trajectory} asked {rate}"
            );
            assert_eq!(s.spec.trajectory.yaw.initial, 0.0);
            assert!(
                text.lines()
                    .nth(1)
                    .is_some_and(|l| l.contains(&format!("--yaw-rate {rate}"))),
                "the header's command asks for the rate: {text}"
            );
            // Only the heading changes: the path and the starts are the default's.
            let (_, plain) = load(&GenerateSpec {
                trajectory,
                ..spec(4, GraphKind::Ring)
            });
            assert_eq!(s.spec.initial.positions, plain.spec.initial.positions);
        }
    }
    for rate in [f64::NAN, f64::INFINITY] {
        let e = error(&GenerateSpec {
            yaw_rate: Some(rate),
            ..spec(4, GraphKind::Ring)
        });
        assert!(matches!(e, GenerateError::YawRate { .. }), "{e}");
        assert!(e.to_string().contains("yaw rate"), "{e}");
    }
}

/// The leader's peak speed and acceleration over the generated scenario, as its leader flies
/// it (sampled every tick).
fn peak_motion(s: &Scenario) -> quadswarm::scenario::PeakMotion {
    quadswarm::scenario::DesiredTrajectory::new(&s.spec.trajectory)
        .peak_motion(s.spec.duration, s.dt())
}

#[test]
fn speed_and_radius_set_the_moving_paths() {
    for trajectory in TrajectoryKind::MOVING {
        for (speed, radius) in [(0.1, 1.0), (1.2, 3.0), (3.0, 4.6), (2.0, 10.0)] {
            let (text, s) = load(&GenerateSpec {
                trajectory,
                speed: Some(speed),
                radius: Some(radius),
                ..spec(4, GraphKind::Ring)
            });
            let what = format!("{trajectory} at {speed} m/s on {radius} m");
            let peak = peak_motion(&s);
            // The helix climbs on top of its horizontal speed; the others are flat.
            let horizontal = if trajectory == TrajectoryKind::Helix {
                (peak.speed.powi(2) - 0.1f64.powi(2)).sqrt()
            } else {
                peak.speed
            };
            assert!(
                (horizontal - speed).abs() < 1e-9,
                "{what}: peak speed {peak:?}"
            );
            let (accel, factor) = match trajectory {
                TrajectoryKind::Lemniscate => (peak.acceleration, 17.0 / 16.0),
                _ => (peak.acceleration, 1.0),
            };
            assert!(
                (accel - factor * speed * speed / radius).abs() < 1e-6,
                "{what}: peak acceleration {peak:?}"
            );
            assert!(
                text.contains(&format!("--speed {speed} --radius {radius}")),
                "{text}"
            );
        }
    }
    // Without the flags the moving paths keep 0.1 rad/s on 3 m, as before.
    let (_, plain) = load(&GenerateSpec {
        trajectory: TrajectoryKind::Circle,
        ..spec(4, GraphKind::Ring)
    });
    assert!((peak_motion(&plain).speed - 0.3).abs() < 1e-12);
}

#[test]
fn bad_speeds_and_radii_are_refused() {
    let moving = |trajectory, speed, radius| GenerateSpec {
        trajectory,
        speed,
        radius,
        ..spec(4, GraphKind::Ring)
    };
    for (sp, message) in [
        (
            moving(TrajectoryKind::Hover, Some(1.0), None),
            "the hover path has no speed",
        ),
        (
            moving(TrajectoryKind::Polynomial, None, Some(2.0)),
            "the polynomial path has no speed",
        ),
        (
            moving(TrajectoryKind::Circle, Some(0.0), None),
            "speed 0 m/s: must be finite and > 0",
        ),
        (
            moving(TrajectoryKind::Circle, Some(f64::NAN), None),
            "speed NaN m/s",
        ),
        (
            moving(TrajectoryKind::Lemniscate, Some(1.0), Some(-1.0)),
            "radius -1 m",
        ),
        (
            moving(TrajectoryKind::Helix, None, Some(f64::INFINITY)),
            "radius inf m",
        ),
        // 5 m/s on 3 m needs 8.3 m/s^2 per axis: the accel limit is 3.
        (
            moving(TrajectoryKind::Circle, Some(5.0), None),
            "needs 8.333 m/s^2 on one axis, above the controller's accel_limit of 3 m/s^2 per \
             axis; a radius of at least 8.33 m",
        ),
        (
            moving(TrajectoryKind::Lemniscate, Some(4.0), Some(5.0)),
            "needs 3.200 m/s^2",
        ),
    ] {
        let e = error(&sp);
        assert!(
            e.to_string().contains(message),
            "`{e}` does not say `{message}`"
        );
    }
}

#[test]
fn link_options_write_a_links_section_the_scenario_reads_back() {
    let sp = GenerateSpec {
        delay_ms: Some(12.0),
        drop: Some(0.15),
        switching: Some([1.0, 10.0]),
        seed: 4,
        ..spec(6, GraphKind::Random)
    };
    let (text, s) = load(&sp);
    let links = &s.spec.links;
    assert!(links.is_active());
    // 12 ms of 1 ms ticks, on the neighbour links and the leader's.
    assert_eq!(links.delay, quadswarm::config::Delay::Fixed(12));
    assert_eq!(links.leader.delay, quadswarm::config::Delay::Fixed(12));
    assert_eq!((links.drop, links.leader.drop, links.seed), (0.15, 0.15, 4));
    assert_eq!(links.switching.as_ref().map(|w| w.dwell), Some([1.0, 10.0]));
    assert_eq!(links.missing, quadswarm::config::MissingPolicy::Drop);
    assert!(
        text.lines()
            .nth(1)
            .is_some_and(|l| l.contains("--delay 12 --drop 0.15 --switching 1,10")),
        "{text}"
    );
    // Without the options, no section: the file is as before links existed.
    let (plain, s) = load(&spec(6, GraphKind::Random));
    assert!(!plain.contains("[links]") && !s.spec.links.is_active());
    for bad in [
        GenerateSpec {
            delay_ms: Some(-1.0),
            ..spec(3, GraphKind::Ring)
        },
        GenerateSpec {
            drop: Some(1.2),
            ..spec(3, GraphKind::Ring)
        },
        GenerateSpec {
            switching: Some([5.0, 1.0]),
            ..spec(3, GraphKind::Ring)
        },
    ] {
        let e = error(&bad).to_string();
        assert!(
            e.starts_with("--delay") || e.starts_with("--drop") || e.starts_with("--switching"),
            "{e}"
        );
    }
}

/// Whatever the swarm, `quadswarm new` never writes a formation whose slots bring two
/// collision envelopes within the warning distance, nor starts two UAVs overlapping: over
/// the whole range of sizes, every graph, offsets up to 30 m, with and without crossing starts.
#[test]
fn generated_swarms_keep_their_envelopes_apart_at_the_slots_and_at_the_start() {
    use quadswarm::scenario::clearance::{CLEARANCE_WARNING, Clearance};
    // The largest swarm `new` writes (1000) on one graph: its slots are the ring's.
    let sizes = (1..=24).chain([37, 64, 256, 1000]);
    for uavs in sizes {
        // A star needs a hub and a leaf.
        let graphs = GraphKind::ALL.into_iter().filter(|&g| {
            (uavs > 1 || g != GraphKind::Star) && (uavs < 1000 || g == GraphKind::Ring)
        });
        for graph in graphs {
            for (k, offset) in [0.0, 0.3, 1.0, 5.0, 15.0, 30.0].into_iter().enumerate() {
                let sp = GenerateSpec {
                    uavs,
                    graph,
                    offset,
                    seed: (uavs * 31 + k) as u64,
                    crossing: k % 2 == 1,
                    ..GenerateSpec::default()
                };
                let (_, s) = load(&sp);
                let c = Clearance::of(&s);
                if let Some(slots) = c.slots {
                    assert!(
                        slots.separation >= CLEARANCE_WARNING,
                        "{}: slots {slots:?}",
                        sp.command_line()
                    );
                }
                if let Some(starts) = c.starts {
                    assert!(
                        starts.separation >= 1.0,
                        "{}: starts {starts:?}",
                        sp.command_line()
                    );
                }
            }
        }
    }
}

/// A crossing swarm starts each UAV across the formation: every path crosses another's.
#[test]
fn crossing_starts_cross_in_the_middle() {
    use quadswarm::scenario::clearance::Clearance;
    let (text, s) = load(&GenerateSpec {
        uavs: 4,
        offset: 0.0,
        crossing: true,
        ..GenerateSpec::default()
    });
    assert!(text.contains("UAV 1: n(0) + F_3(0)"), "{text}");
    let c = Clearance::of(&s);
    // 1 <-> 3 and 2 <-> 4 swap through the centre, each pair head on.
    assert!(c.crossing_count >= 2, "{c:?}");
    assert!(c.crossings.iter().any(|x| x.pair == [1, 3]));
}
