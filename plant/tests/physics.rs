//! Physics of the vehicle (docs/model.md §2, §4, §7, §9) against closed-form solutions.
//!
//! Vehicle: the paper-example parameters of `configs/paper5*.toml`. Where an exact solution
//! exists (free fall, drag decay), RK4 with `dt = 0.01` reproduces it far below the asserted
//! `1e-9`: the decay rates are `d_z / m = 0.004 /s`, `d_psi / J_z = 0.257 /s`,
//! `d_phi / J_x = 0.412 /s`, so the RK4 truncation per step is `(k dt)^5 / 120 < 1e-13`
//! relative, and what is left is rounding (`~1e-16` per step).

mod common;

use quadswarm::config::{DisturbanceKind, MixerKind, VehicleParams};
use quadswarm::messages::Command;
use quadswarm::scenario::Disturbance;
use quadswarm_plant::{Mixer, QuadrotorPlant, RigidBodyState};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const G: f64 = 9.8;

fn params() -> VehicleParams {
    common::vehicle(MixerKind::Clamp)
}

fn plant_with(initial: RigidBodyState, kind: DisturbanceKind) -> QuadrotorPlant {
    QuadrotorPlant::new(1, params(), G, Disturbance::new(kind), initial)
}

fn plant(initial: RigidBodyState) -> QuadrotorPlant {
    plant_with(initial, DisturbanceKind::None)
}

fn cmd(thrust: f64, torque: [f64; 3]) -> Command {
    Command {
        thrust,
        torque,
        ..Command::default()
    }
}

fn hover() -> Command {
    cmd(G, [0.0; 3])
}

/// Runs `steps` ticks of `dt` with a constant command; returns the plant.
fn run(mut p: QuadrotorPlant, c: &Command, dt: f64, steps: usize) -> QuadrotorPlant {
    for k in 0..steps {
        let out = p.step(c, k as f64 * dt, dt);
        assert!(!out.saturated, "unexpected saturation at tick {k}");
    }
    p
}

fn rel_err(x: f64, exact: f64) -> f64 {
    (x - exact).abs() / exact.abs()
}

#[test]
fn exact_hover_stays_put() {
    let h0 = [1.0, -2.0, 3.0];
    let p = plant(RigidBodyState {
        position: h0,
        ..Default::default()
    });
    let (dt, steps) = (0.01, 1000); // 10 s
    let p = run(p, &hover(), dt, steps);
    let s = p.state();
    for (x, x0) in s.position.iter().zip(h0) {
        assert!((x - x0).abs() < 1e-9, "position {:?}", s.position);
    }
    for v in s.velocity {
        assert!(v.abs() < 1e-10, "velocity {:?}", s.velocity);
    }
    // Equal rotors: no torque, no imbalance, the attitude does not move at all.
    assert_eq!(s.attitude, [0.0; 3]);
    assert_eq!(s.body_rates, [0.0; 3]);
    let r = p.report();
    assert_eq!(r.tick, steps as u64);
    assert_eq!(r.saturated_ticks, 0);
    // Each rotor carries a quarter of the weight: b W^2 = m g / 4.
    let w = (2.5 * G / (4.0 * 1.29e-5)).sqrt();
    for wk in r.rotor_speeds {
        assert!((wk - w).abs() < 1e-9 * w, "rotor speed {wk} vs {w}");
    }
    assert_eq!(r.rotor_imbalance(), 0.0);
}

#[test]
fn free_fall_with_linear_drag() {
    let z0 = 100.0;
    let mut p = plant(RigidBodyState {
        position: [0.0, 0.0, z0],
        ..Default::default()
    });
    let (m, dz) = (2.5, 0.01);
    let k = dz / m;
    let dt = 0.01;
    for step in 1..=500 {
        let out = p.step(&cmd(0.0, [0.0; 3]), (step - 1) as f64 * dt, dt);
        assert_eq!(out.rotor_speeds, [0.0; 4]);
        assert_eq!(out.thrust, 0.0);
        assert!(!out.saturated, "U_s = 0 is exactly the rotors' lower limit");
        if step % 50 == 0 {
            let t = step as f64 * dt;
            let s = p.state();
            // v(t) = -(g m / d_z)(1 - exp(-d_z t / m)) = (g / k) expm1(-k t).
            let v = (G / k) * (-k * t).exp_m1();
            // z(t) - z0 = -(g / k)(t - (1 - exp(-k t)) / k) = -(g / k^2)(k t + expm1(-k t)).
            let dzt = -(G / (k * k)) * (k * t + (-k * t).exp_m1());
            assert!(
                rel_err(s.velocity[2], v) < 1e-9,
                "t {t}: vz {} vs {v}",
                s.velocity[2]
            );
            assert!(
                rel_err(s.position[2] - z0, dzt) < 1e-9,
                "t {t}: z - z0 {} vs {dzt}",
                s.position[2] - z0
            );
            // Drag is visible: without it v would be -g t.
            assert!((v + G * t).abs() > 1e-4 * G * t);
            assert_eq!(s.position[0], 0.0);
            assert_eq!(s.position[1], 0.0);
            assert_eq!(s.attitude, [0.0; 3]);
        }
    }
}

#[test]
fn horizontal_velocity_decays_by_drag() {
    let (vx0, vy0) = (2.0, -1.5);
    let p = plant(RigidBodyState {
        velocity: [vx0, vy0, 0.0],
        ..Default::default()
    });
    let (dt, steps) = (0.01, 1000);
    let p = run(p, &hover(), dt, steps);
    let t = dt * steps as f64;
    let k = 0.01 / 2.5;
    let s = p.state();
    let decay = (-k * t).exp();
    assert!(
        rel_err(s.velocity[0], vx0 * decay) < 1e-9,
        "vx {}",
        s.velocity[0]
    );
    assert!(
        rel_err(s.velocity[1], vy0 * decay) < 1e-9,
        "vy {}",
        s.velocity[1]
    );
    // x(t) = vx0 (1 - exp(-k t)) / k.
    let travel = -(-k * t).exp_m1() / k;
    assert!(rel_err(s.position[0], vx0 * travel) < 1e-9);
    assert!(rel_err(s.position[1], vy0 * travel) < 1e-9);
    assert!(s.velocity[2].abs() < 1e-10 && s.position[2].abs() < 1e-9);
    assert_eq!(s.attitude, [0.0; 3], "the vehicle stays level");
}

#[test]
fn yaw_rate_decays_by_rotational_drag() {
    let r0 = 1.5;
    let p = plant(RigidBodyState {
        body_rates: [0.0, 0.0, r0],
        ..Default::default()
    });
    // Zero yaw command: W1^2 + W3^2 = W2^2 + W4^2, so no yaw torque and O = 0.
    let (dt, steps) = (0.01, 500);
    let p = run(p, &hover(), dt, steps);
    let t = dt * steps as f64;
    let k = 0.012 / 0.0467;
    let s = p.state();
    assert!(
        rel_err(s.body_rates[2], r0 * (-k * t).exp()) < 1e-9,
        "r {}",
        s.body_rates[2]
    );
    // psi' = r at zero roll and pitch: psi(t) = r0 (1 - exp(-k t)) / k.
    let psi = -r0 * (-k * t).exp_m1() / k;
    assert!(
        rel_err(s.attitude[2], psi) < 1e-9,
        "psi {} vs {psi}",
        s.attitude[2]
    );
    assert_eq!(&s.body_rates[..2], &[0.0, 0.0]);
    assert_eq!(&s.attitude[..2], &[0.0, 0.0]);
    // Yawing about the thrust axis does not move the vehicle.
    assert!(s.position.iter().chain(&s.velocity).all(|x| x.abs() < 1e-9));
}

#[test]
fn roll_rate_decays_by_rotational_drag() {
    let p0 = 0.3;
    let p = plant(RigidBodyState {
        body_rates: [p0, 0.0, 0.0],
        ..Default::default()
    });
    let (dt, steps) = (0.01, 500);
    let p = run(p, &hover(), dt, steps);
    let t = dt * steps as f64;
    let k = 0.012 / 0.0291;
    let s = p.state();
    assert!(rel_err(s.body_rates[0], p0 * (-k * t).exp()) < 1e-9);
    let phi = -p0 * (-k * t).exp_m1() / k;
    assert!(
        rel_err(s.attitude[0], phi) < 1e-9,
        "phi {} vs {phi}",
        s.attitude[0]
    );
    assert_eq!(&s.body_rates[1..], &[0.0, 0.0]);
    assert_eq!(&s.attitude[1..], &[0.0, 0.0]);
}

/// Third column of `R = Rz(psi) Ry(theta) Rx(phi)`, by multiplying the three elementary
/// rotations (not from the closed form of docs/model.md §2).
fn thrust_axis(phi: f64, theta: f64, psi: f64) -> [f64; 3] {
    type M = [[f64; 3]; 3];
    let mul = |a: M, b: M| -> M {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    };
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]];
    let ry = [[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]];
    let rz = [[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]];
    let r = mul(rz, mul(ry, rx));
    [r[0][2], r[1][2], r[2][2]]
}

/// A vehicle held at a fixed tilt (zero rates, zero torque) accelerates along its thrust axis
/// `R e3` (2): `v' = U_s R e3 - g e3 - (d / m) v`, solved exactly per axis.
#[test]
fn tilted_thrust_follows_zyx_rotation() {
    let att = [0.2, -0.35, 2.1];
    let us = 11.0;
    let p = plant(RigidBodyState {
        attitude: att,
        ..Default::default()
    });
    let (dt, steps) = (0.01, 300);
    let p = run(p, &cmd(us, [0.0; 3]), dt, steps);
    let t = dt * steps as f64;
    let k = 0.01 / 2.5;
    let e = thrust_axis(att[0], att[1], att[2]);
    let s = p.state();
    assert_eq!(s.attitude, att);
    for (l, e) in e.iter().enumerate() {
        let a = us * e - if l == 2 { G } else { 0.0 };
        let v = -a * (-k * t).exp_m1() / k;
        assert!(
            rel_err(s.velocity[l], v) < 1e-9,
            "axis {l}: {} vs {v}",
            s.velocity[l]
        );
    }
    // The sign conventions at a glance: positive roll tips the thrust towards -y, positive
    // pitch towards +x (at zero yaw).
    let roll = thrust_axis(0.1, 0.0, 0.0);
    let pitch = thrust_axis(0.0, 0.1, 0.0);
    assert!(roll[1] < 0.0 && pitch[0] > 0.0);
    for (a, e, axis, sign) in [
        ([0.1, 0.0, 0.0], roll, 1, -1.0),
        ([0.0, 0.1, 0.0], pitch, 0, 1.0),
    ] {
        let p = plant(RigidBodyState {
            attitude: a,
            ..Default::default()
        });
        let p = run(p, &hover(), 0.01, 10);
        let v = p.state().velocity[axis];
        assert!(sign * v > 0.0, "attitude {a:?}: v[{axis}] = {v}");
        assert!(rel_err(v, G * e[axis] * 0.1) < 1e-3);
    }
}

/// (28): from rest, a positive `U_p` gives a positive roll rate `p`, `U_q` a positive `q`,
/// `U_r` a positive `r`; and §7: `U_p > 0` means `W4 > W2`, `U_q > 0` means `W3 > W1`,
/// `U_r > 0` means `W1^2 + W3^2 > W2^2 + W4^2`.
#[test]
fn torque_sign_conventions() {
    let u = 0.5;
    let dt = 0.01;
    for axis in 0..3 {
        let mut torque = [0.0; 3];
        torque[axis] = u;
        let mut p = plant(RigidBodyState::default());
        let out = p.step(&cmd(G, torque), 0.0, dt);
        assert!(!out.saturated);
        let w = out.rotor_speeds;
        match axis {
            0 => assert!(w[3] > w[1] && w[0] == w[2], "{w:?}"),
            1 => assert!(w[2] > w[0] && w[1] == w[3], "{w:?}"),
            _ => assert!(
                w[0] * w[0] + w[2] * w[2] > w[1] * w[1] + w[3] * w[3],
                "{w:?}"
            ),
        }
        let rates = p.state().body_rates;
        // From rest, over one tick: rate ~ U dt (drag and coupling are second order).
        assert!(rates[axis] > 0.0, "axis {axis}: rates {rates:?}");
        assert!(
            rel_err(rates[axis], u * dt) < 1e-2,
            "axis {axis}: rates {rates:?}"
        );
        for (k, r) in rates.iter().enumerate().filter(|&(k, _)| k != axis) {
            assert!(r.abs() < 1e-6 * u * dt, "axis {axis}: rate {k} = {r}");
        }
        // And the angle follows with the same sign.
        assert!(p.state().attitude[axis] > 0.0);
    }
}

/// The allocation equations of docs/model.md §7, written out in the test.
fn allocation(w2: &[f64; 4]) -> [f64; 4] {
    let p = params();
    let (b, d, l) = (p.thrust_coefficient, p.drag_coefficient, p.arm_length);
    let [jx, jy, jz] = p.inertia;
    [
        b * (w2[0] + w2[1] + w2[2] + w2[3]) / p.mass,
        l * b * (w2[3] - w2[1]) / jx,
        l * b * (w2[2] - w2[0]) / jy,
        d * (w2[0] - w2[1] + w2[2] - w2[3]) / jz,
    ]
}

#[test]
fn mixer_round_trip_inside_limits() {
    let mixer = Mixer::new(&params());
    let w2_max = 1200.0f64 * 1200.0;
    let mut rng = StdRng::seed_from_u64(0x0317_0003);
    let mut tested = 0;
    while tested < 1000 {
        let c = cmd(
            rng.random_range(1.0..29.0),
            [
                rng.random_range(-40.0..40.0),
                rng.random_range(-40.0..40.0),
                rng.random_range(-4.0..4.0),
            ],
        );
        let w2 = mixer.squared_speeds(&c);
        if w2.iter().any(|&x| !(0.0..=w2_max).contains(&x)) {
            continue;
        }
        tested += 1;
        // Rounding: W^2 <= 1.44e6 has ulp ~2e-10; the factors b / m, l b / J, d / J are
        // below 1e-4, so every force is reproduced to ~1e-13.
        let (thrust, torque) = mixer.forces(&w2);
        let back = [thrust, torque[0], torque[1], torque[2]];
        let eq = allocation(&w2);
        for k in 0..4 {
            assert!((back[k] - c.values()[k]).abs() < 1e-10, "{c:?}: {back:?}");
            assert!(
                (eq[k] - c.values()[k]).abs() < 1e-10,
                "{c:?}: §7 gives {eq:?}"
            );
        }
        let out = mixer.mix(&c);
        assert!(!out.saturated, "{c:?}");
        assert!((out.thrust - c.thrust).abs() < 1e-10);
        for (u, uc) in out.torque.iter().zip(c.torque) {
            assert!((u - uc).abs() < 1e-10);
        }
        for (w, w2) in out.rotor_speeds.iter().zip(w2) {
            assert!((w * w - w2).abs() < 1e-6);
        }
        let w = out.rotor_speeds;
        assert_eq!(out.imbalance, w[0] - w[1] + w[2] - w[3]);
    }
}

#[test]
fn mixer_saturates_and_clamps() {
    let p = params();
    let mixer = Mixer::new(&p);
    let w_max = p.rotor_speed_max;
    // Full throttle: 4 b W_max^2 / m = 29.72 m/s^2 < 40.
    let out = mixer.mix(&cmd(40.0, [0.0; 3]));
    assert!(out.saturated);
    assert_eq!(out.rotor_speeds, [w_max; 4]);
    let full = 4.0 * p.thrust_coefficient * w_max * w_max / p.mass;
    assert!((out.thrust - full).abs() < 1e-12 * full && full < 40.0);
    assert!(out.torque.iter().all(|x| x.abs() < 1e-12));

    // Negative thrust: every rotor stops.
    let out = mixer.mix(&cmd(-3.0, [0.0; 3]));
    assert!(out.saturated);
    assert_eq!(out.rotor_speeds, [0.0; 4]);
    assert_eq!(out.thrust, 0.0);

    // A roll torque beyond what hover thrust allows: W2 clamps at 0, the torque that is
    // produced keeps its sign but falls short.
    let out = mixer.mix(&cmd(G, [100.0, 0.0, 0.0]));
    assert!(out.saturated);
    assert_eq!(out.rotor_speeds[1], 0.0);
    assert!(
        out.torque[0] > 0.0 && out.torque[0] < 100.0,
        "{:?}",
        out.torque
    );
    let w2 = out.rotor_speeds.map(|w| w * w);
    let eq = allocation(&w2);
    assert!((eq[0] - out.thrust).abs() < 1e-10 && (eq[1] - out.torque[0]).abs() < 1e-10);
    assert!(w2.iter().all(|&x| (0.0..=w_max * w_max).contains(&x)));

    // Just inside: no saturation flag.
    assert!(!mixer.mix(&cmd(0.99 * full, [0.0; 3])).saturated);
}

#[test]
fn saturated_ticks_counts_saturated_steps() {
    let mut p = plant(RigidBodyState {
        position: [0.0, 0.0, 50.0],
        ..Default::default()
    });
    let dt = 0.01;
    let sequence = [
        (hover(), false),
        (cmd(40.0, [0.0; 3]), true),
        (cmd(-1.0, [0.0; 3]), true),
        (hover(), false),
        (cmd(G, [0.0, -100.0, 0.0]), true),
        (hover(), false),
    ];
    let mut expected = 0;
    for (k, (c, sat)) in sequence.iter().enumerate() {
        let out = p.step(c, k as f64 * dt, dt);
        assert_eq!(out.saturated, *sat, "tick {k}");
        expected += u32::from(*sat);
        let r = p.report();
        assert_eq!(r.saturated_ticks, expected, "tick {k}");
        assert_eq!(r.tick, k as u64 + 1);
        assert_eq!(
            r.rotor_speeds, out.rotor_speeds,
            "the report carries the applied speeds"
        );
    }
    assert_eq!(expected, 3);
}

fn busy_initial() -> RigidBodyState {
    RigidBodyState {
        position: [0.5, -0.3, 2.0],
        velocity: [0.4, 0.2, -0.1],
        attitude: [0.3, -0.2, 0.5],
        body_rates: [1.0, -0.8, 0.6],
    }
}

/// A command that makes attitude and position evolve nonlinearly (gyroscopic and Coriolis
/// coupling, rotating thrust axis) without saturating any rotor.
fn busy_run(dt: f64, kind: DisturbanceKind) -> RigidBodyState {
    let initial = busy_initial();
    let c = cmd(11.0, [1.5, -1.2, 0.8]);
    let steps = (1.0 / dt).round() as usize;
    run(plant_with(initial, kind), &c, dt, steps)
        .state()
        .to_owned()
}

fn max_diff(a: &RigidBodyState, b: &RigidBodyState) -> f64 {
    let fa = [a.position, a.velocity, a.attitude, a.body_rates];
    let fb = [b.position, b.velocity, b.attitude, b.body_rates];
    fa.as_flattened()
        .iter()
        .zip(fb.as_flattened())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Classic RK4 is fourth order: halving dt divides the error by 2^4 = 16.
fn assert_fourth_order(kind: DisturbanceKind) {
    let reference = busy_run(1e-4, kind);
    let e1 = max_diff(&busy_run(0.01, kind), &reference);
    let e2 = max_diff(&busy_run(0.005, kind), &reference);
    let ratio = e1 / e2;
    // The reference's own error is (1e-4 / 5e-3)^4 ~ 2e-7 of e2: negligible. And the errors
    // must stand well above rounding (~1e-13 over 10^4 steps) for the ratio to mean anything.
    assert!(
        e2 > 1e-11,
        "{kind:?}: errors {e1:e}, {e2:e} too small to measure the order"
    );
    assert!(
        (12.0..20.0).contains(&ratio),
        "{kind:?}: e(0.01) = {e1:e}, e(0.005) = {e2:e}, ratio {ratio}"
    );
    // The motion is not trivial: the attitude has changed by a large fraction of a radian.
    let turned = max_diff(&reference, &busy_initial());
    assert!(turned > 0.5, "state moved by only {turned}");
}

#[test]
fn rk4_is_fourth_order() {
    assert_fourth_order(DisturbanceKind::None);
}

/// With time-varying disturbances RK4 stays fourth order only if they are evaluated at the
/// stage times `t, t + dt/2, t + dt/2, t + dt` (docs/model.md §9.1); evaluating them at `t` only
/// would make the method first order (ratio ~2).
#[test]
fn rk4_is_fourth_order_with_disturbances() {
    assert_fourth_order(DisturbanceKind::Paper);
}
