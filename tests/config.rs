//! Scenario validation (every bad value is refused with file, key and reason) and the
//! communication graph of section 2.1 (Laplacian, leader matrix, Lemma 1).

use std::path::Path;

use quadswarm::{CommGraph, GraphError, Scenario};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const BASE: &str = include_str!("../configs/paper5-printed.toml");

/// `BASE` with `from` (which must occur exactly once) replaced by `to`.
fn edited(from: &str, to: &str) -> String {
    assert_eq!(
        BASE.matches(from).count(),
        1,
        "`{from}` must occur exactly once in paper5-printed.toml"
    );
    BASE.replacen(from, to, 1)
}

/// Loads `BASE` with one edit and returns the error message; panics if it loads.
fn error_of(from: &str, to: &str) -> String {
    match Scenario::from_toml(&edited(from, to), Path::new("bad.toml")) {
        Ok(_) => panic!("`{from}` -> `{to}` was accepted"),
        Err(e) => e.to_string(),
    }
}

/// The error names the file, the key (as `` `key` ``) and contains every `reason` fragment.
fn assert_refused(from: &str, to: &str, key: &str, reason: &[&str]) {
    let msg = error_of(from, to);
    assert!(msg.starts_with("bad.toml: "), "no file name in: {msg}");
    assert!(
        msg.contains(&format!("`{key}`")),
        "no key `{key}` in: {msg}"
    );
    for r in reason {
        assert!(msg.contains(r), "no `{r}` in: {msg}");
    }
}

#[test]
fn base_config_loads() {
    let s = Scenario::from_toml(BASE, Path::new("paper5-printed.toml")).expect("base config");
    assert_eq!(s.uavs(), 5);
    assert_eq!(s.ticks, 60_000);
    assert_eq!(s.vehicles.len(), 5);
    assert_eq!(s.vehicles[0].mass, 2.5);
}

#[test]
fn graph_errors_name_key_and_reason() {
    const EDGES: &str = "edges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]]";
    // Two components: {1, 2} sees the leader, {3, 4, 5} does not.
    assert_refused(
        EDGES,
        "edges = [[1, 2], [3, 4], [4, 5], [5, 3]]",
        "graph",
        &["UAVs [3, 4, 5] cannot be reached", "connected"],
    );
    // Only UAV 4 isolated.
    assert_refused(
        EDGES,
        "edges = [[1, 2], [2, 3], [3, 5], [5, 1]]",
        "graph",
        &["UAVs [4] cannot be reached"],
    );
    assert_refused(
        "leader = [1]",
        "leader = []",
        "graph",
        &["no UAV sees the leader"],
    );
    assert_refused(
        "leader = [1]",
        "leader = [6]",
        "graph.leader",
        &["UAV 6", "out of range 1..=5"],
    );
    assert_refused(
        "leader = [1]",
        "leader = [0]",
        "graph.leader",
        &["out of range"],
    );
    assert_refused(
        "leader = [1]",
        "leader = [1, 1]",
        "graph.leader",
        &["UAV 1", "twice"],
    );
    assert_refused(
        EDGES,
        "edges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 6]]",
        "graph.edges",
        &["[5, 6]", "out of range 1..=5"],
    );
    assert_refused(
        EDGES,
        "edges = [[0, 2], [2, 3], [3, 4], [4, 5], [5, 1]]",
        "graph.edges",
        &["[0, 2]", "out of range"],
    );
    assert_refused(
        EDGES,
        "edges = [[1, 2], [2, 3], [3, 3], [3, 4], [4, 5], [5, 1]]",
        "graph.edges",
        &["[3, 3]", "self-loop"],
    );
    assert_refused(
        EDGES,
        "edges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1], [1, 2]]",
        "graph.edges",
        &["[1, 2]", "listed twice"],
    );
    // The same undirected edge, reversed.
    assert_refused(
        EDGES,
        "edges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1], [2, 1]]",
        "graph.edges",
        &["[2, 1]", "listed twice"],
    );
    assert_refused("uavs = 5", "uavs = 0", "graph.uavs", &["at least 1"]);
}

#[test]
fn time_errors_name_key_and_reason() {
    assert_refused("dt = 0.001", "dt = 0.0", "dt", &["must be > 0", "got 0"]);
    assert_refused(
        "dt = 0.001",
        "dt = -0.001",
        "dt",
        &["must be > 0", "-0.001"],
    );
    assert_refused(
        "duration = 60.0",
        "duration = 0.0",
        "duration",
        &["must be > 0"],
    );
    assert_refused(
        "duration = 60.0",
        "duration = -5.0",
        "duration",
        &["must be > 0"],
    );
    assert_refused(
        "duration = 60.0",
        "duration = 0.0005",
        "duration",
        &["at least one tick"],
    );
    assert_refused(
        "settle_time = 50.0",
        "settle_time = 60.0",
        "check.settle_time",
        &["before the end of the run (60 s)"],
    );
    assert_refused(
        "settle_time = 50.0",
        "settle_time = 75.0",
        "check.settle_time",
        &["before the end"],
    );
}

#[test]
fn gain_errors_name_key_and_reason() {
    assert_refused(
        "k_h = 1.0",
        "k_h = 0.0",
        "gains.k_h",
        &["must be > 0", "got 0"],
    );
    assert_refused(
        "k_h = 1.0",
        "k_h = -1.0",
        "gains.k_h",
        &["must be > 0", "got -1"],
    );
    assert_refused(
        "lambda_h = 0.01",
        "lambda_h = -0.01",
        "gains.lambda_h",
        &["must be >= 0", "-0.01"],
    );
    assert_refused(
        "lambda_phi = 0.01",
        "lambda_phi = -1e-3",
        "gains.lambda_phi",
        &["must be >= 0"],
    );
    // Zero adaptation is allowed (adaptation off).
    Scenario::from_toml(
        &edited("lambda_h = 0.01", "lambda_h = 0.0"),
        Path::new("ok.toml"),
    )
    .expect("lambda_h = 0 is valid");
}

#[test]
fn vehicle_errors_name_key_and_reason() {
    assert_refused(
        "mass = 2.5",
        "mass = 0.0",
        "vehicle.default.mass",
        &["must be > 0"],
    );
    assert_refused(
        "mass = 2.5",
        "mass = -2.5",
        "vehicle.default.mass",
        &["must be > 0", "-2.5"],
    );
    const INERTIA: &str = "inertia = [0.0291, 0.0291, 0.0467]";
    assert_refused(
        INERTIA,
        "inertia = [0.0291, 0.0, 0.0467]",
        "vehicle.default.inertia",
        &["must be > 0"],
    );
    assert_refused(
        INERTIA,
        "inertia = [0.0291, 0.0291, -0.0467]",
        "vehicle.default.inertia",
        &["must be > 0"],
    );
}

#[test]
fn non_finite_numbers_are_refused() {
    assert_refused(
        "mass = 2.5",
        "mass = nan",
        "vehicle.default.mass",
        &["finite", "NaN"],
    );
    assert_refused("dt = 0.001", "dt = inf", "dt", &["finite", "inf"]);
    assert_refused("k_h = 1.0", "k_h = +inf", "gains.k_h", &["finite"]);
    assert_refused(
        "lambda_h = 0.01",
        "lambda_h = -inf",
        "gains.lambda_h",
        &["finite"],
    );
    assert_refused(
        "[2.0, -2.0, 0.0]]",
        "[2.0, nan, 0.0]]",
        "initial.positions",
        &["finite"],
    );
    assert_refused(
        "rate = 0.06283185307179587",
        "rate = nan",
        "formation.rate",
        &["finite"],
    );
}

#[test]
fn wrong_number_of_initial_positions() {
    assert_refused(
        ", [2.0, -2.0, 0.0]]",
        "]",
        "initial.positions",
        &["one entry per UAV (5), got 4"],
    );
    assert_refused(
        ", [2.0, -2.0, 0.0]]",
        ", [2.0, -2.0, 0.0], [3.0, -2.0, 0.0]]",
        "initial.positions",
        &["got 6"],
    );
}

/// Unknown keys are parse errors: the message names the file and the offending key.
#[test]
fn unknown_keys_are_refused() {
    let cases = [
        (
            "gravity = 9.8\n",
            "gravity = 9.8\nbogus_key = 1\n",
            "bogus_key",
        ),
        ("[gains]\n", "[gains]\nk_x = 1.0\n", "k_x"),
        ("mass = 2.5\n", "mass = 2.5\nmas = 2.5\n", "mas"),
        (
            "settle_time = 50.0\n",
            "settle_time = 50.0\nsettle = 1.0\n",
            "settle",
        ),
        ("delta0 = 0.1\n", "delta0 = 0.1\ndelta_0 = 0.1\n", "delta_0"),
        ("uavs = 5\n", "uavs = 5\nleaders = [1]\n", "leaders"),
        // [trajectory] flattens its path spec; a misspelt key must still be caught.
        ("z = [0.0, 0.1]\n", "z = [0.0, 0.1]\nw = [1.0]\n", "w"),
    ];
    for (from, to, key) in cases {
        let msg = error_of(from, to);
        assert!(msg.starts_with("bad.toml: "), "no file name in: {msg}");
        assert!(msg.contains("unknown field"), "no reason in: {msg}");
        assert!(
            msg.contains(&format!("`{key}`")),
            "no key `{key}` in: {msg}"
        );
    }
}

/// Every config shipped under `configs/` loads and satisfies Lemma 1 (the directory is read at
/// test time, so new configs are covered).
#[test]
fn shipped_configs_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("configs directory") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.graph.lemma1_min_eigenvalue() > 0.0, "{}", path.display());
            assert_eq!(s.uavs(), s.spec.graph.uavs);
            assert_eq!(s.vehicles.len(), s.uavs());
            assert_eq!(s.ticks, (s.spec.duration / s.spec.dt).round() as u64);
            names.push(
                path.file_name()
                    .expect("name")
                    .to_string_lossy()
                    .into_owned(),
            );
        }
    }
    names.sort();
    for required in ["paper5-printed.toml", "paper5.toml"] {
        assert!(
            names.iter().any(|n| n == required),
            "{required} missing: {names:?}"
        );
    }
    assert!(names.len() >= 3, "only {names:?}");
}

// ---------------------------------------------------------------------------------------------
// The communication graph

/// `m - lambda I`.
fn shifted(m: &[Vec<f64>], lambda: f64) -> Vec<Vec<f64>> {
    let n = m.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| m[i][j] - if i == j { lambda } else { 0.0 })
                .collect()
        })
        .collect()
}

/// Number of eigenvalues of the symmetric `m` below `lambda`: by Sylvester's law of inertia,
/// the number of negative pivots of the LDL^T factorisation of `m - lambda I`.
fn eigenvalues_below(m: &[Vec<f64>], lambda: f64) -> usize {
    let n = m.len();
    let mut a = shifted(m, lambda);
    let mut negative = 0;
    for k in 0..n {
        let mut pivot = a[k][k];
        if pivot == 0.0 {
            pivot = -1e-300; // lambda is (numerically) an eigenvalue: count it as below
        }
        negative += usize::from(pivot < 0.0);
        eliminate_below(&mut a, k, pivot);
    }
    negative
}

/// Subtracts multiples of row `k` from the rows below it, zeroing column `k` there.
fn eliminate_below(a: &mut [Vec<f64>], k: usize, pivot: f64) {
    let (top, bottom) = a.split_at_mut(k + 1);
    let pivot_row = &top[k];
    for row in bottom {
        let f = row[k] / pivot;
        for (x, p) in row[k..].iter_mut().zip(&pivot_row[k..]) {
            *x -= f * p;
        }
    }
}

/// `det(m - lambda I)` by Gaussian elimination with partial pivoting.
fn det_shifted(m: &[Vec<f64>], lambda: f64) -> f64 {
    let n = m.len();
    let mut a = shifted(m, lambda);
    let mut det = 1.0;
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .expect("non-empty");
        if p != k {
            a.swap(p, k);
            det = -det;
        }
        det *= a[k][k];
        if a[k][k] == 0.0 {
            return 0.0;
        }
        let pivot = a[k][k];
        eliminate_below(&mut a, k, pivot);
    }
    det
}

/// A root of `det(m - lambda I)` in `[lo, hi]`, where it changes sign, by bisection.
fn eigenvalue_between(m: &[Vec<f64>], mut lo: f64, mut hi: f64) -> f64 {
    let s_lo = det_shifted(m, lo).signum();
    assert_eq!(
        s_lo,
        -det_shifted(m, hi).signum(),
        "no sign change in [{lo}, {hi}]"
    );
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if det_shifted(m, mid).signum() == s_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// `e` is the `k`-th smallest eigenvalue (0-based) of `m` to within `tol`, by inertia.
fn is_kth_eigenvalue(m: &[Vec<f64>], k: usize, e: f64, tol: f64) -> bool {
    eigenvalues_below(m, e - tol) <= k && eigenvalues_below(m, e + tol) > k
}

/// `L + D` from the edges and leader ids directly (not from `CommGraph`).
fn l_plus_d(n: usize, edges: &[[usize; 2]], leader: &[usize]) -> Vec<Vec<f64>> {
    let mut m = vec![vec![0.0; n]; n];
    for &[a, b] in edges {
        let (a, b) = (a - 1, b - 1);
        m[a][a] += 1.0;
        m[b][b] += 1.0;
        m[a][b] -= 1.0;
        m[b][a] -= 1.0;
    }
    for &i in leader {
        m[i - 1][i - 1] += 1.0;
    }
    m
}

#[test]
fn two_uav_path_eigenvalues() {
    let g = CommGraph::new(2, &[[1, 2]], &[1]).expect("valid");
    // L + D = [[2, -1], [-1, 1]]: trace 3, determinant 1.
    let s5 = 5f64.sqrt();
    let ev = g.lemma1_eigenvalues();
    assert_eq!(ev.len(), 2);
    assert!((ev[0] - (3.0 - s5) / 2.0).abs() < 1e-12, "{ev:?}");
    assert!((ev[1] - (3.0 + s5) / 2.0).abs() < 1e-12, "{ev:?}");
    assert!((g.lemma1_min_eigenvalue() - (3.0 - s5) / 2.0).abs() < 1e-12);
}

#[test]
fn five_ring_with_one_leader_link() {
    let edges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]];
    let g = CommGraph::new(5, &edges, &[1]).expect("valid");
    let m = l_plus_d(5, &edges, &[1]);
    // Positive definite: no eigenvalue below 0 (all LDL^T pivots positive).
    assert_eq!(eigenvalues_below(&m, 0.0), 0);
    let ev = g.lemma1_eigenvalues();
    assert_eq!(ev.len(), 5);
    for (k, &e) in ev.iter().enumerate() {
        // The k-th eigenvalue by inertia, and a simple root of det(L + D - lambda I) there.
        assert!(is_kth_eigenvalue(&m, k, e, 1e-6), "eigenvalue {k}: {e}");
        assert!(
            det_shifted(&m, e - 1e-9) * det_shifted(&m, e + 1e-9) < 0.0,
            "eigenvalue {k}: {e}"
        );
    }
    // The smallest, independently: exactly one eigenvalue below 0.5, found by bisection on
    // the sign of the characteristic polynomial.
    assert_eq!(eigenvalues_below(&m, 0.5), 1);
    let min = eigenvalue_between(&m, 0.0, 0.5);
    // By hand: the slowest mode is symmetric about UAV 1, x = (a, b, c, c, b); the rows of
    // UAVs 1, 2, 3 give (3 - l) a = 2 b, (2 - l) b = a + c, (1 - l) c = b, whence
    // l^3 - 6 l^2 + 8 l - 1 = 0, whose root in (0, 0.5) is 0.139194...
    // (not 0.1382 = (5 - sqrt5) / 20, which is no eigenvalue of this L + D).
    let cubic = |l: f64| ((l - 6.0) * l + 8.0) * l - 1.0;
    let (mut lo, mut hi) = (0.0, 0.5);
    assert!(cubic(lo) < 0.0 && cubic(hi) > 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if cubic(mid) < 0.0 { lo = mid } else { hi = mid }
    }
    assert!(
        (min - lo).abs() < 1e-12,
        "det root {min} vs cubic root {lo}"
    );
    assert!((min - 0.139194).abs() < 1e-6, "smallest eigenvalue {min}");
    assert!(det_shifted(&m, (5.0 - 5f64.sqrt()) / 20.0).abs() > 1e-2);
    assert!((ev[0] - min).abs() < 1e-12, "{} vs {min}", ev[0]);
    assert!((g.lemma1_min_eigenvalue() - min).abs() < 1e-12);
    // The trace is the sum of the eigenvalues: 5 * 2 + 1.
    assert!((ev.iter().sum::<f64>() - 11.0).abs() < 1e-10);
}

#[test]
fn unreachable_uavs_are_listed_exactly() {
    type Case<'a> = (usize, &'a [[usize; 2]], &'a [usize], &'a [usize]);
    let cases: [Case; 4] = [
        (5, &[[1, 2], [3, 4]], &[1], &[3, 4, 5]),
        (6, &[[1, 2], [2, 3], [4, 5]], &[5], &[1, 2, 3, 6]),
        (5, &[[1, 2], [4, 5]], &[1, 4], &[3]),
        (3, &[], &[2], &[1, 3]),
    ];
    for (n, edges, leader, ids) in cases {
        assert_eq!(
            CommGraph::new(n, edges, leader),
            Err(GraphError::Unreachable { ids: ids.to_vec() }),
            "n {n}, edges {edges:?}, leader {leader:?}"
        );
    }
}

#[test]
fn other_graph_errors() {
    let ring = [[1, 2], [2, 3], [3, 1]];
    assert_eq!(CommGraph::new(0, &[], &[]), Err(GraphError::NoUavs));
    assert_eq!(CommGraph::new(3, &ring, &[]), Err(GraphError::NoLeaderLink));
    assert_eq!(
        CommGraph::new(3, &[[1, 2], [2, 1]], &[1]),
        Err(GraphError::DuplicateEdge { a: 2, b: 1 })
    );
    assert_eq!(
        CommGraph::new(3, &[[1, 2], [2, 2]], &[1]),
        Err(GraphError::SelfLoop { a: 2 })
    );
    assert_eq!(
        CommGraph::new(3, &[[1, 4]], &[1]),
        Err(GraphError::EdgeIdOutOfRange { a: 1, b: 4, n: 3 })
    );
    assert_eq!(
        CommGraph::new(3, &ring, &[4]),
        Err(GraphError::LeaderIdOutOfRange { id: 4, n: 3 })
    );
    assert_eq!(
        CommGraph::new(3, &ring, &[2, 2]),
        Err(GraphError::DuplicateLeader { id: 2 })
    );
    // A single UAV that sees the leader is a valid swarm: L + D = [1].
    let g = CommGraph::new(1, &[], &[1]).expect("valid");
    assert_eq!(g.lemma1_eigenvalues(), vec![1.0]);
}

/// Random graphs: whenever `CommGraph` accepts one, `L` is symmetric with zero row sums and
/// the degrees on the diagonal, `D` holds the leader links, and `L + D` is positive definite
/// (its smallest eigenvalue matches the inertia bisection); whenever it refuses one as
/// unreachable, the ids are exactly those with no path to a leader-linked UAV.
#[test]
fn random_graphs_laplacian_and_reachability() {
    let mut rng = StdRng::seed_from_u64(0x6a_f00d);
    let (mut accepted, mut refused) = (0, 0);
    for _ in 0..300 {
        let n = rng.random_range(1..=8usize);
        let mut edges = Vec::new();
        for a in 1..=n {
            for b in a + 1..=n {
                if rng.random_bool(0.3) {
                    edges.push(if rng.random_bool(0.5) { [a, b] } else { [b, a] });
                }
            }
        }
        let mut leader: Vec<usize> = (1..=n).filter(|_| rng.random_bool(0.25)).collect();
        if leader.is_empty() {
            leader.push(rng.random_range(1..=n));
        }
        // Reachability by repeated relaxation (not a graph search like the library's).
        let mut reached: Vec<bool> = (1..=n).map(|i| leader.contains(&i)).collect();
        for _ in 0..n {
            for &[a, b] in &edges {
                let r = reached[a - 1] || reached[b - 1];
                reached[a - 1] = r;
                reached[b - 1] = r;
            }
        }
        let unreachable: Vec<usize> = (1..=n).filter(|&i| !reached[i - 1]).collect();
        match CommGraph::new(n, &edges, &leader) {
            Ok(g) => {
                accepted += 1;
                assert!(
                    unreachable.is_empty(),
                    "accepted with {unreachable:?} unreachable"
                );
                let l = g.laplacian();
                let d = g.leader_matrix();
                assert_eq!(l.shape(), (n, n));
                for i in 0..n {
                    let degree = edges.iter().filter(|e| e.contains(&(i + 1))).count();
                    assert_eq!(l[(i, i)], degree as f64);
                    assert_eq!((0..n).map(|j| l[(i, j)]).sum::<f64>(), 0.0, "row {i}");
                    let di = if leader.contains(&(i + 1)) { 1.0 } else { 0.0 };
                    assert_eq!(d[(i, i)], di);
                    assert_eq!(g.leader_gain(i), di);
                    for j in 0..n {
                        assert_eq!(l[(i, j)], l[(j, i)]);
                        if i != j {
                            let linked = edges
                                .iter()
                                .any(|e| e == &[i + 1, j + 1] || e == &[j + 1, i + 1]);
                            assert_eq!(l[(i, j)], if linked { -1.0 } else { 0.0 });
                            assert_eq!(d[(i, j)], 0.0);
                        }
                    }
                }
                let m = l_plus_d(n, &edges, &leader);
                assert_eq!(eigenvalues_below(&m, 0.0), 0, "L + D not positive definite");
                let min = g.lemma1_min_eigenvalue();
                assert!(min > 0.0);
                assert!(is_kth_eigenvalue(&m, 0, min, 1e-9 * (1.0 + min)), "{min}");
            }
            Err(e) => {
                refused += 1;
                assert_eq!(e, GraphError::Unreachable { ids: unreachable });
            }
        }
    }
    assert!(
        accepted >= 50 && refused >= 50,
        "accepted {accepted}, refused {refused}"
    );
}

#[test]
fn the_consensus_delay_bound_is_pi_over_twice_the_largest_laplacian_eigenvalue() {
    // The n-ring's Laplacian eigenvalues are 2 - 2 cos(2 pi k / n): for 5 the largest is at
    // k = 2, 2 - 2 cos(4 pi / 5) = 3.618.
    let ring = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]];
    let g = CommGraph::new(5, &ring, &[1]).expect("valid");
    let lambda = 2.0 - 2.0 * (4.0 * std::f64::consts::PI / 5.0).cos();
    let bound = g.consensus_delay_bound();
    assert!((bound - std::f64::consts::PI / (2.0 * lambda)).abs() < 1e-12);
    assert!((bound - 0.434).abs() < 5e-4, "{bound}");
    // The complete graph of n: lambda_max = n.
    let complete: Vec<[usize; 2]> = (1..=4)
        .flat_map(|i| (i + 1..=4).map(move |j| [i, j]))
        .collect();
    let g = CommGraph::new(4, &complete, &[1]).expect("valid");
    assert!((g.consensus_delay_bound() - std::f64::consts::PI / 8.0).abs() < 1e-12);
    // One vehicle, no edge: nothing to destabilise.
    let g = CommGraph::new(1, &[], &[1]).expect("valid");
    assert!(g.consensus_delay_bound().is_infinite());
}
