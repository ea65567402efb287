//! The observers of the remedies, on signals whose answer is known in closed form.

use quadswarm_agent::{LeaderMotionObserver, LeaderPositionObserver, RampDisturbanceObserver};

const DT: f64 = 1e-3;

/// `y' = known + w` with a ramp `w = a + b t`: the ramp observer recovers `w` and `w' = b`
/// (the ramp is in its model), and starts from zero. Exactly but for the tick: over a step `y`
/// moves by `w` at the step's midpoint, so `w_hat` leads by `b dt / 2 <= 2e-4`.
#[test]
fn the_ramp_observer_recovers_a_ramp_and_its_rate() {
    let (a, b) = ([0.3, -0.2, 0.05], [0.1, 0.4, -0.25]);
    let mut obs = RampDisturbanceObserver::new(20.0);
    let mut y = [1.0, -2.0, 0.5];
    let known = [0.7, -0.3, 1.1];
    assert_eq!(
        obs.estimate(y),
        ([0.0; 3], [0.0; 3]),
        "zero before the first step"
    );
    for k in 0..4000 {
        let t = k as f64 * DT;
        obs.euler_step(y, known, DT);
        // Exact integral of known + w over the step (the observer sees only y).
        for l in 0..3 {
            let t1 = t + DT;
            y[l] += known[l] * DT + a[l] * DT + b[l] * (t1 * t1 - t * t) / 2.0;
        }
    }
    let t = 4000.0 * DT;
    let (w, rate) = obs.estimate(y);
    for l in 0..3 {
        let truth = a[l] + b[l] * t;
        assert!(
            (w[l] - truth).abs() < 3e-4,
            "axis {l}: w_hat {} vs {truth}",
            w[l]
        );
        assert!(
            (rate[l] - b[l]).abs() < 1e-3,
            "axis {l}: rate {} vs {}",
            rate[l],
            b[l]
        );
    }
}

/// A sinusoid is outside the ramp model: the estimation error is `w` through
/// `s^2 (s + 3 omega) / (s + omega)^3` (from the three error equations). For the paper's
/// `w_h = 0.125 sin 2t` and omega = 20 that is 0.125 * 4 * |60 + 2i| / |20 + 2i|^3 = 3.7 mm/s
/// once settled; the simulated worst error must match it within 5 %.
#[test]
fn the_ramp_observer_lags_a_sinusoid_as_its_transfer_function_says() {
    let omega: f64 = 20.0;
    let mut obs = RampDisturbanceObserver::new(omega);
    let w = |t: f64| 0.125 * (2.0 * t).sin();
    let mut y = [0.0; 3];
    let mut worst: f64 = 0.0;
    for k in 0..10_000 {
        let t = k as f64 * DT;
        if t > 5.0 {
            worst = worst.max((obs.estimate(y).0[0] - w(t)).abs());
        }
        obs.euler_step(y, [0.0; 3], DT);
        let t1 = t + DT;
        y[0] += 0.0625 * ((2.0 * t).cos() - (2.0 * t1).cos());
    }
    let modulus = |re: f64, im: f64| (re * re + im * im).sqrt();
    let expected = 0.125 * 4.0 * modulus(3.0 * omega, 2.0) / modulus(omega, 2.0).powi(3);
    assert!(
        (worst - expected).abs() < 0.05 * expected,
        "worst error {worst}, transfer function {expected}"
    );
}

/// A path 1-2-3-4-5 with UAV 1 pinned to a leader moving at constant velocity, every agent
/// knowing that velocity: the estimates converge to `n(t)` at the rate of the slowest mode of
/// the normalised grounded Laplacian, and not before.
#[test]
fn the_leader_position_observer_converges_on_a_path() {
    let n = |t: f64| [2.0 + 0.5 * t, -1.0, 3.0 - 0.2 * t];
    let nu = [0.5, 0.0, -0.2];
    let gain = 20.0;
    let mut agents = [LeaderPositionObserver::new(gain); 5];
    let starts: Vec<[f64; 3]> = (0..5).map(|i| [i as f64, -(i as f64), 0.5]).collect();
    let mut error_at = Vec::new();
    for k in 0..=10_000 {
        let t = k as f64 * DT;
        let shared: Vec<[f64; 3]> = agents
            .iter()
            .zip(&starts)
            .map(|(a, s)| a.value(*s))
            .collect();
        let mut rates = Vec::new();
        for i in 0..5_usize {
            let neighbours: Vec<[f64; 3]> = [i.wrapping_sub(1), i + 1]
                .into_iter()
                .filter(|&j| j < 5)
                .map(|j| shared[j])
                .collect();
            let leader = (i == 0).then(|| (n(t), nu));
            let (_, rate) = agents[i].estimate(starts[i], leader, &neighbours, nu);
            rates.push(rate);
        }
        let worst = (1..5)
            .flat_map(|i| (0..3).map(move |l| (i, l)))
            .map(|(i, l)| (agents[i].value(starts[i])[l] - n(t)[l]).abs())
            .fold(0.0, f64::max);
        if k % 1000 == 0 {
            error_at.push(worst);
        }
        for (a, r) in agents.iter_mut().zip(rates) {
            a.euler_step(r, DT);
        }
    }
    // Starts several metres off; the slowest mode of the four followers' normalised
    // grounded Laplacian is 1 - cos(pi / 8) = 0.076, so the error falls as exp(-1.5 t):
    // below a millimetre after 10 s (5 m e^-15 = 1.5e-6 m), and falling at every second.
    assert!(error_at[0] > 1.0, "{error_at:?}");
    assert!(error_at.windows(2).all(|w| w[1] < w[0]), "{error_at:?}");
    assert!(*error_at.last().unwrap() < 1e-3, "{error_at:?}");
}

/// Ticks the leader-motion observers of a graph one step, as the runtimes do: every agent's
/// shared estimates are read before any of them steps; agent 0 sees the leader.
fn step_motion_observers<const N: usize>(
    agents: &mut [LeaderMotionObserver<N>],
    neighbours: &[Vec<usize>],
    leader: ([f64; N], [f64; N]),
) {
    let shared: Vec<_> = agents.iter().map(LeaderMotionObserver::shared).collect();
    for (i, agent) in agents.iter_mut().enumerate() {
        let seen = (i == 0).then_some(leader);
        let rates = agent.estimate(seen, neighbours[i].iter().map(|&j| shared[j]), DT);
        agent.euler_step(&rates, DT);
    }
}

/// One follower beside the leader-linked agent, the leader's snap `S` constant (`n'''` a ramp,
/// which the leader-linked agent has only as the backward difference of `n''`): the follower's
/// estimates lag by the discrete closed forms (one tick of delay in the shared data, explicit
/// Euler) `e_j = S (1/c + 3 dt / 2)` and `e_a = S (1/c^2 + 2 dt / c + dt^2)`, which tend to the
/// continuous `S / c` and `S / c^2` as `dt -> 0`. A constant jerk (`S = 0`) is tracked exactly.
#[test]
fn the_leader_motion_observer_lags_a_constant_snap_by_its_closed_form() {
    let c = 500.0;
    let (v0, a0, j0, snap) = (
        [0.4, -1.0, 0.1],
        [0.2, 0.3, -0.1],
        [0.5, -0.8, 0.25],
        [0.3, 0.0, -0.6],
    );
    let n_dot = |t: f64| {
        std::array::from_fn(|l| v0[l] + a0[l] * t + j0[l] * t * t / 2.0 + snap[l] * t * t * t / 6.0)
    };
    let n_ddot = |t: f64| std::array::from_fn(|l| a0[l] + j0[l] * t + snap[l] * t * t / 2.0);
    let mut agents = [LeaderMotionObserver::<3>::new(c); 2];
    let graph = [vec![1], vec![0]];
    let ticks = 2000;
    for k in 0..ticks {
        let t = k as f64 * DT;
        step_motion_observers(&mut agents, &graph, (n_dot(t), n_ddot(t)));
    }
    let t = ticks as f64 * DT;
    let ndd: [f64; 3] = n_ddot(t);
    for l in 0..3 {
        let s = snap[l];
        let e_j = s * (1.0 / c + 1.5 * DT);
        let e_a = s * (1.0 / (c * c) + 2.0 * DT / c + DT * DT);
        let jerk = j0[l] + s * t;
        let (got_j, got_a) = (jerk - agents[1].jerk[l], ndd[l] - agents[1].acceleration[l]);
        assert!(
            (got_j - e_j).abs() < 1e-10,
            "axis {l}: jerk lag {got_j}, closed form {e_j}"
        );
        assert!(
            (got_a - e_a).abs() < 1e-10,
            "axis {l}: acceleration lag {got_a}, closed form {e_a}"
        );
    }
}

/// A leader of constant acceleration (and a yaw of constant rate) on a path 1-2-3-4-5 pinned at
/// UAV 1: every follower's estimate becomes exact, however deep, and stays so; a sign
/// estimator would still be chattering by `eps2 dt` per tick.
#[test]
fn the_leader_motion_observer_is_exact_for_a_constant_acceleration_on_a_path() {
    let graph: Vec<Vec<usize>> = vec![vec![1], vec![0, 2], vec![1, 3], vec![2, 4], vec![3]];
    let mut motion = [LeaderMotionObserver::<3>::new(500.0); 5];
    let mut yaw = [LeaderMotionObserver::<1>::new(500.0); 5];
    let (v0, a) = ([1.0, -0.5, 0.2], [0.8, 0.3, 0.0]);
    let (psi0, rate) = (0.3, 0.9);
    let ticks = 20_000;
    for k in 0..ticks {
        let t = k as f64 * DT;
        let n_dot = std::array::from_fn(|l| v0[l] + a[l] * t);
        step_motion_observers(&mut motion, &graph, (n_dot, a));
        step_motion_observers(&mut yaw, &graph, ([psi0 + rate * t], [rate]));
    }
    let t = ticks as f64 * DT;
    for (i, (m, y)) in motion.iter().zip(&yaw).enumerate().skip(1) {
        for l in 0..3 {
            assert!(
                (m.acceleration[l] - a[l]).abs() < 1e-9,
                "UAV {}: {m:?}",
                i + 1
            );
            // The pinned agent shares n' predicted by Euler along n'': exact here.
            assert!(
                (m.velocity[l] - (v0[l] + a[l] * t)).abs() < 1e-9,
                "UAV {}: {m:?}",
                i + 1
            );
        }
        assert!(
            (y.velocity[0] - (psi0 + rate * t)).abs() < 1e-9,
            "UAV {}: {y:?}",
            i + 1
        );
        assert!(
            (y.acceleration[0] - rate).abs() < 1e-9,
            "UAV {}: {y:?}",
            i + 1
        );
    }
}
