//! Finite-difference checks of every analytic partial derivative in `quadswarm_agent::laws`.
//!
//! Central differences `(f(x + h) - f(x - h)) / 2h` with `h = 1e-6 max(1, |x|)`.
//! Truncation error: `h^2 f''' / 6`. The stiffest term is the smooth sign
//! `s(chi) = chi / sqrt(chi^2 + delta^2)`, `|s'''| <= 3 / delta^3`, entered through
//! `chi = w h_i + ...` with weight `w <= 5`, against a derivative `|s'| w = w / delta` at
//! the same point: relative error `<= h^2 w^2 / (2 delta^2) = 1e-12 * 25 / 2e-4 ~ 1.3e-7`
//! for `delta >= 0.01`. Rounding: `~1e-16 |f| / h = 1e-10 |f|`. Tolerance:
//! `1e-5 max(|analytic|, |fd|) + 1e-7 (1 + |f|)`, far below any real slip (a sign, a factor).

use quadswarm_agent::laws::{
    AlphaArgs, AlphaPartials, BetaArgs, BetaPartials, kinematic_coupling,
    kinematic_coupling_jacobian,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const REL_TOL: f64 = 1e-5;
const POINTS: usize = 400;

fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// Central difference of `f` at `x`.
fn central(x: f64, f: impl Fn(f64) -> f64) -> f64 {
    let h = step(x);
    // The exact step actually taken (x + h and x - h are rounded).
    let (xp, xm) = (x + h, x - h);
    (f(xp) - f(xm)) / (xp - xm)
}

/// `Err` with a description if `fd` and `analytic` disagree.
fn close(what: &str, fd: f64, analytic: f64, f0: f64) -> Result<(), String> {
    let tol = REL_TOL * analytic.abs().max(fd.abs()) + 1e-7 * (1.0 + f0.abs());
    if (fd - analytic).abs() <= tol && fd.is_finite() && analytic.is_finite() {
        Ok(())
    } else {
        Err(format!(
            "{what}: finite difference {fd:e}, analytic {analytic:e} (tol {tol:e})"
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// alpha

/// An owned version of `AlphaArgs` so that single arguments can be perturbed.
#[derive(Debug, Clone)]
struct AlphaPoint {
    h_i: f64,
    f_i: f64,
    f_i_dot: f64,
    neighbours: Vec<(f64, f64)>,
    d_i: f64,
    n: f64,
    leader_velocity: f64,
    k_h: f64,
    mu_h: f64,
    delta: f64,
    consensus_scale: f64,
    tracking: f64,
    n_hat: f64,
}

impl AlphaPoint {
    fn args(&self) -> AlphaArgs<'_> {
        AlphaArgs {
            h_i: self.h_i,
            f_i: self.f_i,
            f_i_dot: self.f_i_dot,
            neighbours: &self.neighbours,
            d_i: self.d_i,
            n: self.n,
            leader_velocity: self.leader_velocity,
            k_h: self.k_h,
            mu_h: self.mu_h,
            delta: self.delta,
            consensus_scale: self.consensus_scale,
            tracking: self.tracking,
            n_hat: self.n_hat,
        }
    }

    fn alpha(&self) -> f64 {
        self.args().alpha()
    }

    fn weight(&self) -> f64 {
        self.neighbours.len() as f64 + self.d_i
    }

    /// `d chi / d h_i`: the scaled consensus weight plus the tracking weight.
    fn own_weight(&self) -> f64 {
        self.consensus_scale * self.weight() + self.tracking
    }

    /// `d alpha / d x` by central differences, `x` selected and set by `set`.
    fn fd(&self, get: impl Fn(&Self) -> f64, set: impl Fn(&mut Self, f64)) -> f64 {
        central(get(self), |x| {
            let mut p = self.clone();
            set(&mut p, x);
            p.alpha()
        })
    }
}

/// A random point; one in three has `chi` set to a value within a few `delta` of zero (or
/// exactly zero), where the smooth sign is steepest.
fn random_alpha_point(rng: &mut StdRng) -> AlphaPoint {
    let k = rng.random_range(0..=4usize);
    let neighbours = (0..k)
        .map(|_| (rng.random_range(-5.0..5.0), rng.random_range(-1.5..1.5)))
        .collect();
    let mut p = AlphaPoint {
        h_i: rng.random_range(-5.0..5.0),
        f_i: rng.random_range(-1.5..1.5),
        f_i_dot: rng.random_range(-1.0..1.0),
        neighbours,
        d_i: if rng.random_bool(0.5) { 1.0 } else { 0.0 },
        n: rng.random_range(-5.0..5.0),
        leader_velocity: rng.random_range(-1.0..1.0),
        k_h: rng.random_range(0.1..3.0),
        mu_h: rng.random_range(0.0..2.0),
        delta: rng.random_range(0.01..0.2),
        consensus_scale: 1.0,
        tracking: 0.0,
        n_hat: rng.random_range(-5.0..5.0),
    };
    // Half as printed, half with the normalised-consensus remedy; half with the tracking term
    // of the leader-position observer remedy.
    if p.weight() > 0.0 && rng.random_bool(0.5) {
        p.consensus_scale = 1.0 / p.weight();
    }
    if rng.random_bool(0.5) {
        p.tracking = rng.random_range(0.2..2.0);
    }
    let w = p.own_weight();
    if w > 0.0 && rng.random_bool(1.0 / 3.0) {
        // chi = c (W (h_i - f_i) - sum (h_j - f_j) - d_i n) + k (h_i - f_i - n_hat), with
        // c the consensus scale, W the weight, k the tracking: solve for h_i.
        let target = match rng.random_range(0..4) {
            0 => 0.0,
            _ => rng.random_range(-3.0..3.0) * p.delta,
        };
        let s: f64 = p.neighbours.iter().map(|&(hj, fj)| hj - fj).sum();
        let rest = p.consensus_scale * (s + p.d_i * p.n) + p.tracking * p.n_hat;
        p.h_i = p.f_i + (target + rest) / w;
    }
    p
}

/// Checks every field of `partials` against finite differences of `alpha` at `p`.
fn check_alpha(p: &AlphaPoint, d: &AlphaPartials) -> Result<(), String> {
    let a0 = p.alpha();
    let w = p.own_weight();
    let fd_hi = p.fd(|p| p.h_i, |p, x| p.h_i = x);
    close("h_i", fd_hi, d.h_i, a0)?;
    if w > 0.0 {
        // d alpha / d h_i = (d alpha / d chi) (d chi / d h_i), d chi / d h_i = c (|N_i| + d_i)
        // + k.
        close("chi (via h_i / weight)", fd_hi / w, d.chi, a0)?;
    }
    close("n_hat", p.fd(|p| p.n_hat, |p, x| p.n_hat = x), d.n_hat, a0)?;
    close("f_i", p.fd(|p| p.f_i, |p, x| p.f_i = x), d.f_i, a0)?;
    close(
        "f_i_dot",
        p.fd(|p| p.f_i_dot, |p, x| p.f_i_dot = x),
        d.f_i_dot,
        a0,
    )?;
    close("n", p.fd(|p| p.n, |p, x| p.n = x), d.n, a0)?;
    close(
        "leader_velocity",
        p.fd(|p| p.leader_velocity, |p, x| p.leader_velocity = x),
        d.leader_velocity,
        a0,
    )?;
    close("mu_h", p.fd(|p| p.mu_h, |p, x| p.mu_h = x), d.mu_h, a0)?;
    close("delta", p.fd(|p| p.delta, |p, x| p.delta = x), d.delta, a0)?;
    for j in 0..p.neighbours.len() {
        let fd_hj = p.fd(|p| p.neighbours[j].0, |p, x| p.neighbours[j].0 = x);
        close(&format!("h_j (neighbour {j})"), fd_hj, d.h_j, a0)?;
        let fd_fj = p.fd(|p| p.neighbours[j].1, |p, x| p.neighbours[j].1 = x);
        close(&format!("f_j (neighbour {j})"), fd_fj, d.f_j, a0)?;
    }
    Ok(())
}

#[test]
fn alpha_partials_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(0x5eed_a1fa);
    let (mut near_zero, mut leaders, mut isolated) = (0, 0, 0);
    let (mut normalised, mut tracking) = (0, 0);
    for k in 0..POINTS {
        let p = random_alpha_point(&mut rng);
        let chi = p.args().chi();
        near_zero += usize::from(chi.abs() < 3.0 * p.delta);
        leaders += usize::from(p.d_i > 0.0);
        isolated += usize::from(p.own_weight() == 0.0);
        normalised += usize::from(p.consensus_scale != 1.0);
        tracking += usize::from(p.tracking > 0.0);
        if let Err(e) = check_alpha(&p, &p.args().partials()) {
            panic!("point {k}: {e}\n{p:?}");
        }
    }
    // The sample covers the steep region of the smooth sign and both kinds of UAV.
    assert!(
        near_zero >= POINTS / 5,
        "only {near_zero} points near chi = 0"
    );
    assert!(
        (POINTS / 3..=2 * POINTS / 3).contains(&leaders),
        "{leaders} leaders"
    );
    assert!(
        isolated >= 10,
        "only {isolated} points with no neighbour, d_i = 0 and no tracking"
    );
    assert!(
        normalised >= POINTS / 3,
        "only {normalised} normalised points"
    );
    assert!(
        tracking >= POINTS / 3,
        "only {tracking} points with tracking"
    );
}

/// `chi` (8) and the closed form of `d alpha / d chi` at `chi = 0`: `-k_h - mu_h / delta`
/// (the smooth sign has slope `1 / delta` there). This also covers the points where no
/// finite difference can see `d alpha / d chi` (no neighbour and `d_i = 0`).
#[test]
fn alpha_chi_and_its_slope_at_zero() {
    let nb = [(1.0, 0.5), (-2.0, 0.25)];
    let a = AlphaArgs {
        h_i: 0.75,
        f_i: 0.5,
        f_i_dot: 0.0,
        neighbours: &nb,
        d_i: 1.0,
        n: 3.0,
        leader_velocity: 0.0,
        k_h: 1.5,
        mu_h: 0.4,
        delta: 0.05,
        consensus_scale: 1.0,
        tracking: 0.0,
        n_hat: 0.0,
    };
    // (0.25 - 0.5) + (0.25 + 2.25) + (0.25 - 3) = -0.25 + 2.5 - 2.75 = -0.5
    assert!((a.chi() + 0.5).abs() < 1e-15, "chi = {}", a.chi());
    // Normalised by |N_i| + d_i = 3, plus 2 (h_i - f_i - n_hat) = 2 (0.25 - 1) = -1.5.
    let remedied = AlphaArgs {
        consensus_scale: 1.0 / 3.0,
        tracking: 2.0,
        n_hat: 1.0,
        ..a.clone()
    };
    let expected = -0.5 / 3.0 - 1.5;
    assert!(
        (remedied.chi() - expected).abs() < 1e-15,
        "{}",
        remedied.chi()
    );

    let none: [(f64, f64); 0] = [];
    let lonely = AlphaArgs {
        neighbours: &none,
        d_i: 0.0,
        ..a.clone()
    };
    assert_eq!(lonely.chi(), 0.0);
    let d = lonely.partials();
    let expected = -1.5 - 0.4 / 0.05;
    assert!((d.chi - expected).abs() < 1e-12, "{} vs {expected}", d.chi);
    assert_eq!(d.h_i, 0.0);
    assert_eq!(d.mu_h, 0.0);
    assert_eq!(d.delta, 0.0);
}

/// The check can fail: plausible slips in the partials (swapped `h_i`/`h_j`, a lost sign or
/// neighbour weight) are rejected at almost every random point.
#[test]
fn alpha_check_rejects_wrong_partials() {
    type Mutation = fn(&AlphaPartials) -> AlphaPartials;
    type Visible = fn(&AlphaPoint) -> bool;
    // Each slip, and where it is visible at all: a neighbour partial needs a neighbour, the
    // weight factor is invisible at weight 1, the smooth-sign partials vanish at chi = 0.
    let has_neighbour: Visible = |p| !p.neighbours.is_empty();
    let chi_off_zero: Visible = |p| p.mu_h > 1e-2 && p.args().chi().abs() > 1e-3 * p.delta;
    let mutations: [(&str, Visible, Mutation); 8] = [
        (
            "h_i <- h_j",
            |_| true,
            |d| AlphaPartials {
                h_i: d.h_j,
                ..d.clone()
            },
        ),
        ("h_j <- -h_j", has_neighbour, |d| AlphaPartials {
            h_j: -d.h_j,
            ..d.clone()
        }),
        (
            "h_i without the weight",
            |p| p.own_weight() != 1.0,
            |d| AlphaPartials {
                h_i: d.chi,
                ..d.clone()
            },
        ),
        ("f_j <- h_j", has_neighbour, |d| AlphaPartials {
            f_j: d.h_j,
            ..d.clone()
        }),
        ("delta <- -delta", chi_off_zero, |d| AlphaPartials {
            delta: -d.delta,
            ..d.clone()
        }),
        ("mu_h <- -mu_h", chi_off_zero, |d| AlphaPartials {
            mu_h: -d.mu_h,
            ..d.clone()
        }),
        (
            "n_hat <- -n_hat",
            |p| p.tracking > 0.0,
            |d| AlphaPartials {
                n_hat: -d.n_hat,
                ..d.clone()
            },
        ),
        (
            "h_j without the consensus scale",
            |p| !p.neighbours.is_empty() && p.consensus_scale != 1.0,
            |d| AlphaPartials {
                h_j: -d.chi,
                ..d.clone()
            },
        ),
    ];
    let mut rng = StdRng::seed_from_u64(0xbad_a1fa);
    let points: Vec<AlphaPoint> = (0..300).map(|_| random_alpha_point(&mut rng)).collect();
    for (name, visible, mutate) in mutations {
        let mut applicable = 0;
        for (k, p) in points.iter().filter(|p| visible(p)).enumerate() {
            applicable += 1;
            let bad = mutate(&p.args().partials());
            assert!(
                check_alpha(p, &bad).is_err(),
                "{name}: not rejected at point {k}: {p:?}"
            );
        }
        assert!(applicable >= 50, "{name}: only {applicable} points");
    }

    // And concretely: at a UAV with one neighbour and a leader link, d alpha / d h_i is
    // -2 times d alpha / d h_j, so exchanging them cannot go unnoticed.
    let p = AlphaPoint {
        h_i: 0.3,
        f_i: 0.1,
        f_i_dot: 0.0,
        neighbours: vec![(0.2, -0.1)],
        d_i: 1.0,
        n: 0.05,
        leader_velocity: 0.0,
        k_h: 1.0,
        mu_h: 0.5,
        delta: 0.1,
        consensus_scale: 1.0,
        tracking: 0.0,
        n_hat: 0.0,
    };
    let d = p.args().partials();
    let fd_hi = p.fd(|p| p.h_i, |p, x| p.h_i = x);
    assert!(close("h_i vs h_j", fd_hi, d.h_j, p.alpha()).is_err());
    assert!((fd_hi + 2.0 * d.h_j).abs() < 1e-6 * fd_hi.abs());
}

// ---------------------------------------------------------------------------------------------
// beta

fn random_beta_point(rng: &mut StdRng) -> BetaArgs {
    let m = [
        rng.random_range(-1.2..1.2),
        rng.random_range(-1.2..1.2),
        rng.random_range(-4.0..4.0),
    ];
    let delta = rng.random_range(0.01..0.2);
    // Half the references put eps within a few delta of zero (or exactly zero).
    let reference = std::array::from_fn(|l| match rng.random_range(0..6) {
        0 => m[l],
        1 | 2 => m[l] - rng.random_range(-3.0..3.0) * delta,
        _ => m[l] + rng.random_range(-1.0..1.0),
    });
    BetaArgs {
        m,
        n: std::array::from_fn(|_| rng.random_range(-3.0..3.0)),
        reference,
        feedforward: std::array::from_fn(|_| rng.random_range(-1.0..1.0)),
        k_m: rng.random_range(0.1..3.0),
        mu_m: std::array::from_fn(|_| rng.random_range(0.0..2.0)),
        delta,
    }
}

fn fd_beta(
    b: &BetaArgs,
    l: usize,
    get: impl Fn(&BetaArgs) -> f64,
    set: impl Fn(&mut BetaArgs, f64),
) -> f64 {
    central(get(b), |x| {
        let mut p = b.clone();
        set(&mut p, x);
        p.beta()[l]
    })
}

fn check_beta(b: &BetaArgs, l: usize, d: &BetaPartials) -> Result<(), String> {
    let b0 = b.beta()[l];
    for k in 0..3 {
        let fd = fd_beta(b, l, |b| b.m[k], |b, x| b.m[k] = x);
        close(&format!("beta_{l} / m_{k}"), fd, d.m[k], b0)?;
    }
    let fd = fd_beta(b, l, |b| b.reference[l], |b, x| b.reference[l] = x);
    close(&format!("beta_{l} / reference_{l}"), fd, d.reference, b0)?;
    let fd = fd_beta(b, l, |b| b.mu_m[l], |b, x| b.mu_m[l] = x);
    close(&format!("beta_{l} / mu_m_{l}"), fd, d.mu_m, b0)?;
    let fd = fd_beta(b, l, |b| b.delta, |b, x| b.delta = x);
    close(&format!("beta_{l} / delta"), fd, d.delta, b0)?;
    // beta_l does not depend on the other axes' references or mu_m.
    for k in (0..3).filter(|&k| k != l) {
        let fd = fd_beta(b, l, |b| b.reference[k], |b, x| b.reference[k] = x);
        close(&format!("beta_{l} / reference_{k}"), fd, 0.0, b0)?;
        let fd = fd_beta(b, l, |b| b.mu_m[k], |b, x| b.mu_m[k] = x);
        close(&format!("beta_{l} / mu_m_{k}"), fd, 0.0, b0)?;
    }
    Ok(())
}

#[test]
fn beta_partials_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(0x5eed_be7a);
    let mut near_zero = 0;
    for k in 0..POINTS {
        let b = random_beta_point(&mut rng);
        for (l, eps) in b.eps().into_iter().enumerate() {
            near_zero += usize::from(eps.abs() < 3.0 * b.delta);
            if let Err(e) = check_beta(&b, l, &b.partials(l)) {
                panic!("point {k}, axis {l}: {e}\n{b:?}");
            }
        }
    }
    assert!(near_zero >= POINTS, "only {near_zero} axes near eps = 0");
}

/// The check can fail: a transposed coupling Jacobian, a lost sign of the reference partial,
/// a row shifted by one column, or a missing coupling term is rejected at every point.
#[test]
fn beta_check_rejects_wrong_partials() {
    let mut rng = StdRng::seed_from_u64(0xbad_be7a);
    let points: Vec<BetaArgs> = (0..100).map(|_| random_beta_point(&mut rng)).collect();
    let mut tally = [(0usize, 0usize); 4];
    for b in &points {
        let jf = kinematic_coupling_jacobian(b.m, b.n);
        for (l, row) in jf.iter().enumerate() {
            let good = b.partials(l);
            // Replace the coupling row -jf[l][.] by the column -jf[.][l].
            let mut transposed = good.clone();
            for (k, (t, other)) in transposed.m.iter_mut().zip(&jf).enumerate() {
                *t += row[k] - other[l];
            }
            let negated_ref = BetaPartials {
                reference: -good.reference,
                ..good.clone()
            };
            let mut shifted = good.clone();
            shifted.m.rotate_left(1);
            let without_coupling = BetaPartials {
                m: std::array::from_fn(|k| good.m[k] + row[k]),
                ..good.clone()
            };
            for (t, bad) in
                tally
                    .iter_mut()
                    .zip([transposed, negated_ref, shifted, without_coupling])
            {
                if bad != good {
                    t.0 += 1;
                    t.1 += usize::from(check_beta(b, l, &bad).is_err());
                }
            }
        }
    }
    for (name, (applicable, rejected)) in [
        "transposed",
        "negated reference",
        "shifted row",
        "no coupling",
    ]
    .iter()
    .zip(tally)
    {
        assert!(applicable >= 100, "{name}: only {applicable} cases");
        assert_eq!(
            rejected, applicable,
            "{name}: rejected at only {rejected} of {applicable}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// kinematic coupling f(m, n) of (29)

#[test]
fn kinematic_coupling_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(0x5eed_c0de);
    for point in 0..POINTS {
        let m: [f64; 3] = [
            rng.random_range(-1.2..1.2),
            rng.random_range(-1.2..1.2),
            rng.random_range(-4.0..4.0),
        ];
        let n: [f64; 3] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let j = kinematic_coupling_jacobian(m, n);
        let f0 = kinematic_coupling(m, n);
        for k in 0..3 {
            for l in 0..3 {
                let fd = central(m[k], |x| {
                    let mut mm = m;
                    mm[k] = x;
                    kinematic_coupling(mm, n)[l]
                });
                if let Err(e) = close(&format!("d f_{l} / d m_{k}"), fd, j[l][k], f0[l]) {
                    panic!("point {point}: {e}, m = {m:?}, n = {n:?}");
                }
            }
        }
    }
}

/// `f` of (29) against the Euler kinematics (23) it is defined from: `m' = n + f`, i.e.
/// `phi' = p + T S q + T C r`, `theta' = C q - S r`, `psi' = (S q + C r) / C_theta`, evaluated
/// at angles with known sines and cosines.
#[test]
fn kinematic_coupling_is_euler_kinematics_minus_rates() {
    // phi = pi/6 (S = 1/2, C = sqrt3/2), theta = pi/4 (T = 1, C = 1/sqrt2).
    let m = [
        std::f64::consts::FRAC_PI_6,
        std::f64::consts::FRAC_PI_4,
        2.0,
    ];
    let n = [0.7, 0.2, -0.4];
    let (s, c) = (0.5, 3f64.sqrt() / 2.0);
    let ct = 1.0 / 2f64.sqrt();
    let rates = [
        n[0] + s * n[1] + c * n[2],
        c * n[1] - s * n[2],
        (s * n[1] + c * n[2]) / ct,
    ];
    let f = kinematic_coupling(m, n);
    for l in 0..3 {
        assert!(
            (n[l] + f[l] - rates[l]).abs() < 1e-14,
            "axis {l}: {} vs {}",
            n[l] + f[l],
            rates[l]
        );
    }
    // Level attitude: no coupling at all.
    assert_eq!(kinematic_coupling([0.0, 0.0, 1.3], n), [0.0; 3]);
}
