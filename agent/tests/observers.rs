//! The observers of issue 8's remedies, on signals whose answer is known in closed form.

use quadswarm_agent::{LeaderPositionObserver, RampDisturbanceObserver};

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
