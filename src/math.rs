//! Small functions of the paper that several crates use.

/// `x / sqrt(x^2 + delta^2)`: the smooth sign of the robust terms (11), (16), (34).
pub fn smooth_sign(x: f64, delta: f64) -> f64 {
    x / (x * x + delta * delta).sqrt()
}

/// d/dx of [`smooth_sign`]: `delta^2 / (x^2 + delta^2)^(3/2)`.
pub fn smooth_sign_dx(x: f64, delta: f64) -> f64 {
    let s = x * x + delta * delta;
    delta * delta / (s * s.sqrt())
}

/// d/d(delta) of [`smooth_sign`]: `-x delta / (x^2 + delta^2)^(3/2)`.
pub fn smooth_sign_ddelta(x: f64, delta: f64) -> f64 {
    let s = x * x + delta * delta;
    -x * delta / (s * s.sqrt())
}

/// `sgn` with `sgn(0) = 0` (docs/model.md §9.3).
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Euclidean norm of a 3-vector.
pub fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The formation tracking error `h_i - F_i - n` of section 2.
pub fn formation_error(h: [f64; 3], f: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    [h[0] - f[0] - n[0], h[1] - f[1] - n[1], h[2] - f[2] - n[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_sign_derivatives_match_finite_differences() {
        let h = 1e-6;
        for &(x, d) in &[(0.3, 0.1), (-2.0, 0.05), (0.0, 0.2), (1e-3, 1e-2)] {
            let fx = (smooth_sign(x + h, d) - smooth_sign(x - h, d)) / (2.0 * h);
            let fd = (smooth_sign(x, d + h) - smooth_sign(x, d - h)) / (2.0 * h);
            assert!((fx - smooth_sign_dx(x, d)).abs() < 1e-4 * (1.0 + fx.abs()));
            assert!((fd - smooth_sign_ddelta(x, d)).abs() < 1e-4 * (1.0 + fd.abs()));
        }
    }

    #[test]
    fn sgn_of_zero_is_zero() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(2.0), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
    }
}
