//! Series made drawable: split where a value is missing, downsampled so that peaks survive,
//! clipped to a band.

use std::ops::Range;

/// A line in data coordinates, split where a value is missing (NaN, inf, or <= 0 on a log
/// axis); points without a neighbour are kept apart so they can be drawn as markers.
#[derive(Default, Clone)]
pub struct Polyline {
    pub segments: Vec<Vec<(f64, f64)>>,
    pub isolated: Vec<(f64, f64)>,
}

impl Polyline {
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.segments
            .iter()
            .flatten()
            .chain(&self.isolated)
            .copied()
    }
}

/// Maximal runs of consecutive indices `k < len` with `ok(k)`.
fn runs(len: usize, ok: impl Fn(usize) -> bool) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for k in 0..len {
        match (ok(k), start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..len);
    }
    out
}

/// Shares `max_points` between the runs in proportion to their lengths (at least 4 each).
fn budgets(runs: &[Range<usize>], max_points: usize) -> Vec<usize> {
    let total: usize = runs.iter().map(|r| r.len()).sum::<usize>().max(1);
    runs.iter()
        .map(|r| (max_points * r.len() / total).max(4))
        .collect()
}

/// Indices of `range` that keep each bucket's minimum and maximum of `y` (so peaks survive),
/// plus the first and the last index.
fn minmax_indices(y: &[f64], range: Range<usize>, budget: usize) -> Vec<usize> {
    let n = range.len();
    if n <= budget {
        return range.collect();
    }
    let buckets = (budget / 2).max(1);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    out.push(range.start);
    for b in 0..buckets {
        let lo = range.start + b * n / buckets;
        let hi = range.start + (b + 1) * n / buckets;
        if lo >= hi {
            continue;
        }
        let (mut imin, mut imax) = (lo, lo);
        for k in lo..hi {
            if y[k] < y[imin] {
                imin = k;
            }
            if y[k] > y[imax] {
                imax = k;
            }
        }
        out.push(imin.min(imax));
        out.push(imin.max(imax));
    }
    out.push(range.end - 1);
    out.dedup();
    out
}

/// Every `stride`-th index of `range`, and the last one.
fn stride_indices(range: Range<usize>, budget: usize) -> Vec<usize> {
    let n = range.len();
    let stride = n.div_ceil(budget.max(2)).max(1);
    let mut out: Vec<usize> = range.clone().step_by(stride).collect();
    if out.last() != Some(&(range.end - 1)) {
        out.push(range.end - 1);
    }
    out
}

/// `y` against `x`, at most about `max_points` points (min/max per bucket), skipping values
/// that are not finite (or not positive, if `log`).
pub fn time_polyline(x: &[f64], y: &[f64], log: bool, max_points: usize) -> Polyline {
    let len = x.len().min(y.len());
    let ok = |k: usize| x[k].is_finite() && y[k].is_finite() && (!log || y[k] > 0.0);
    let runs = runs(len, ok);
    let budgets = budgets(&runs, max_points);
    let mut line = Polyline::default();
    for (run, budget) in runs.into_iter().zip(budgets) {
        if run.len() == 1 {
            line.isolated.push((x[run.start], y[run.start]));
        } else {
            let idx = minmax_indices(y, run, budget);
            line.segments
                .push(idx.into_iter().map(|k| (x[k], y[k])).collect());
        }
    }
    line
}

/// A path through `(a, b, c)`, at most about `max_points` points, split at non-finite values.
pub fn path3(a: &[f64], b: &[f64], c: &[f64], max_points: usize) -> Vec<Vec<(f64, f64, f64)>> {
    let len = a.len().min(b.len()).min(c.len());
    let ok = |k: usize| a[k].is_finite() && b[k].is_finite() && c[k].is_finite();
    let runs = runs(len, ok);
    let budgets = budgets(&runs, max_points);
    runs.into_iter()
        .zip(budgets)
        .map(|(run, budget)| {
            stride_indices(run, budget)
                .into_iter()
                .map(|k| (a[k], b[k], c[k]))
                .collect()
        })
        .collect()
}

/// The parts of `seg` with `lo <= y <= hi`, with the crossing points interpolated.
pub fn clip_y(seg: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| p.1 >= lo && p.1 <= hi;
    let cross = |a: (f64, f64), b: (f64, f64), y: f64| {
        let u = (y - a.1) / (b.1 - a.1);
        (a.0 + u * (b.0 - a.0), y)
    };
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (k, &p) in seg.iter().enumerate() {
        if k > 0 {
            let a = seg[k - 1];
            // Where the piece a-p enters and leaves the band (in order along the piece).
            let mut hits: Vec<(f64, f64)> = [lo, hi]
                .into_iter()
                .filter(|&y| (a.1 - y) * (p.1 - y) < 0.0)
                .map(|y| cross(a, p, y))
                .collect();
            if p.1 < a.1 {
                hits.reverse();
            }
            for h in hits {
                if cur.is_empty() {
                    cur.push(h);
                } else {
                    cur.push(h);
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
        if inside(&p) {
            cur.push(p);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out.retain(|s| s.len() > 1);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::draw::extent;

    #[test]
    fn polyline_splits_at_missing_values_and_downsamples() {
        let x: Vec<f64> = (0..10_000).map(f64::from).collect();
        let mut y: Vec<f64> = x.iter().map(|v| (v / 100.0).sin()).collect();
        y[5000] = f64::NAN;
        y[7000] = f64::INFINITY;
        y[7002] = f64::NAN;
        let line = time_polyline(&x, &y, false, 1000);
        assert_eq!(line.segments.len(), 3);
        assert_eq!(line.isolated, vec![(7001.0, y[7001])]);
        let n: usize = line.segments.iter().map(Vec::len).sum();
        assert!(n <= 1100, "{n} points");
        // The peaks survive.
        let (lo, hi) = extent(line.points().map(|p| p.1)).unwrap();
        assert!(lo < -0.9999 && hi > 0.9999);
    }

    #[test]
    fn log_polyline_skips_non_positive_values() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 0.0, 2.0, 3.0];
        let line = time_polyline(&x, &y, true, 100);
        assert_eq!(line.isolated, vec![(0.0, 1.0)]);
        assert_eq!(line.segments, vec![vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn clipping_keeps_the_inside_parts() {
        let seg = [(0.0, 0.0), (1.0, 10.0), (2.0, 0.0), (3.0, 0.5)];
        let parts = clip_y(&seg, -1.0, 1.0);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], vec![(0.0, 0.0), (0.1, 1.0)]);
        assert_eq!(parts[1], vec![(1.9, 1.0), (2.0, 0.0), (3.0, 0.5)]);
        // Through the band from above to below in one piece.
        let parts = clip_y(&[(0.0, 2.0), (4.0, -2.0)], -1.0, 1.0);
        assert_eq!(parts, vec![vec![(1.0, 1.0), (3.0, -1.0)]]);
    }
}
