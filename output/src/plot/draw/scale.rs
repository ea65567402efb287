//! Numbers for axes: data extents, linear and log ranges, round steps, and label text.

use std::ops::Range;

/// A number for a label: at most 4 significant digits, no trailing zeros.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_owned();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        // 1.50e-3 -> 1.5e-3
        return match s.split_once('e') {
            Some((m, e)) => {
                let m = m.trim_end_matches('0').trim_end_matches('.');
                format!("{m}e{e}")
            }
            None => s,
        };
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// Finite minimum and maximum of `values`, if any.
pub fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A linear axis range around `extent` with a margin of `pad` of its width; a single value
/// gets a range around it, no value gets `0..1`.
pub fn linear_range(extent: Option<(f64, f64)>, pad: f64) -> Range<f64> {
    let Some((lo, hi)) = extent else {
        return 0.0..1.0;
    };
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * scale || hi - lo < 1e-300 {
        let half = if scale > 0.0 { 0.05 * scale } else { 0.5 };
        return (lo - half)..(hi + half);
    }
    let m = (hi - lo) * pad;
    let (a, b) = (lo - m, hi + m);
    if a.is_finite() && b.is_finite() {
        a..b
    } else {
        lo..hi
    }
}

/// A log axis range in whole decades around the positive `extent`.
pub fn log_range(lo: f64, hi: f64) -> Range<f64> {
    let mut a = lo.log10().floor();
    let mut b = hi.log10().ceil();
    if b <= a {
        a -= 1.0;
        b += 1.0;
    }
    10f64.powf(a)..10f64.powf(b)
}

/// Whether `y` values spanning the positive `extent` call for a log axis: more than two decades.
pub fn wants_log(positive: Option<(f64, f64)>) -> bool {
    matches!(positive, Some((lo, hi)) if lo > 0.0 && hi / lo > 100.0)
}

/// The smallest of 1, 2, 2.5, 5 times a power of ten that is at least `x` (> 0).
pub fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    let nice = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .find(|&n| n >= m * (1.0 - 1e-9))
        .unwrap_or(10.0);
    nice * p
}

/// At most `max` rows for snapshots: the first row, the rows nearest to the multiples of a round
/// time step (1, 2, 2.5 or 5 times a power of ten), and the last row.
pub fn snapshot_rows(t: &[f64], max: usize) -> Vec<usize> {
    let rows = t.len();
    if rows == 0 || max == 0 {
        return Vec::new();
    }
    let ordered = t.iter().all(|v| v.is_finite()) && t.windows(2).all(|w| w[1] >= w[0]);
    let (t0, t1) = (t[0], t[rows - 1]);
    if max == 1 || rows == 1 {
        return vec![0];
    }
    let mut out = Vec::with_capacity(max);
    if !ordered || t1 <= t0 {
        // Evenly by index.
        let n = max.min(rows);
        out.extend((0..n).map(|k| k * (rows - 1) / (n - 1)));
    } else {
        let step = nice_ceil((t1 - t0) / (max - 1) as f64);
        let mut k = 0.0;
        while t0 + k * step <= t1 - 0.5 * step && out.len() + 1 < max {
            let target = t0 + k * step;
            let i = t.partition_point(|&v| v < target).min(rows - 1);
            let i = if i > 0 && (target - t[i - 1]) <= (t[i] - target) {
                i - 1
            } else {
                i
            };
            out.push(i);
            k += 1.0;
        }
        out.push(rows - 1);
    }
    out.dedup();
    out
}

/// The `[lo, hi]` that the bulk of `values` lies in, if a few outliers (1 % of the values)
/// would squash it: the 0.5 % and 99.5 % quantiles widened by half their distance, when the
/// full range is more than ten times wider than that.
pub fn robust_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.len() < 50 {
        return None;
    }
    let n = v.len();
    let (lo_k, hi_k) = (n / 200, n - 1 - n / 200);
    let (lo_full, hi_full) = extent(v.iter().copied())?;
    let lo = *v.select_nth_unstable_by(lo_k, f64::total_cmp).1;
    let hi = *v.select_nth_unstable_by(hi_k, f64::total_cmp).1;
    let w = hi - lo;
    if w <= 0.0 {
        return None;
    }
    let (a, b) = ((lo - 0.5 * w).max(lo_full), (hi + 0.5 * w).min(hi_full));
    ((hi_full - lo_full) > 10.0 * (b - a)).then_some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_sensible_for_degenerate_data() {
        assert_eq!(linear_range(None, 0.05), 0.0..1.0);
        let r = linear_range(Some((0.0, 0.0)), 0.05);
        assert!(r.start < 0.0 && r.end > 0.0);
        let r = linear_range(Some((9.8, 9.8)), 0.05);
        assert!(r.start < 9.8 && r.end > 9.8);
        assert_eq!(log_range(0.002, 3.7), 1e-3..10.0);
        let r = log_range(1.0, 1.0);
        assert!(r.start < 1.0 && r.end > 1.0);
        assert!(wants_log(Some((0.001, 1.0))));
        assert!(!wants_log(Some((1.0, 50.0))));
    }

    #[test]
    fn snapshots_fall_on_round_times() {
        let t: Vec<f64> = (0..12_000).map(|k| f64::from(k) * 0.01).collect();
        assert_eq!(
            snapshot_rows(&t, 6),
            vec![0, 2500, 5000, 7500, 10_000, 11_999]
        );
        let t: Vec<f64> = (0..245).map(|k| f64::from(k) * 0.01).collect();
        assert_eq!(snapshot_rows(&t, 6), vec![0, 50, 100, 150, 200, 244]);
        assert_eq!(snapshot_rows(&[0.0], 6), vec![0]);
        assert_eq!(snapshot_rows(&[0.0, 0.01, 0.02], 6), vec![0, 1, 2]);
        assert_eq!(snapshot_rows(&[1.0, f64::NAN, 0.5], 6), vec![0, 1, 2]);
        assert!(snapshot_rows(&[], 6).is_empty());
    }

    #[test]
    fn robust_range_ignores_brief_spikes_only() {
        let mut v: Vec<f64> = (0..1000).map(|k| (f64::from(k) / 10.0).sin()).collect();
        assert_eq!(robust_range(v.iter().copied()), None);
        v[3] = 900.0;
        v[4] = -700.0;
        let (lo, hi) = robust_range(v.iter().copied()).unwrap();
        assert!(
            lo < -0.99 && lo > -3.0 && hi > 0.99 && hi < 3.0,
            "{lo} {hi}"
        );
        // A divergence that fills a good part of the run is not an outlier.
        let growth: Vec<f64> = (0..1000).map(|k| f64::from(k).powi(3)).collect();
        assert_eq!(robust_range(growth), None);
    }

    #[test]
    fn numbers_format_compactly() {
        assert_eq!(fmt_num(2.443), "2.443");
        assert_eq!(fmt_num(120.0), "120");
        assert_eq!(fmt_num(0.05), "0.05");
        assert_eq!(fmt_num(1.5e-5), "1.5e-5");
    }
}
