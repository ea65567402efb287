//! Reading a run's output folder for the figures, and the geometry helpers the figures share:
//! splitting series at missing values, downsampling, axis ranges.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::ops::Range;
use std::path::Path;

use anyhow::{Context, Result, bail};

pub use crate::columns::{LEADING, PER_UAV, q};

/// What the figures need from a run's output folder.
pub struct RunData {
    /// `summary.json`'s `"scenario"`, else the folder's name.
    pub scenario: String,
    /// One line about the outcome, from `summary.json` (empty without it).
    pub status: String,
    /// The check's tolerance on the formation error (m), if the summary has it.
    pub tolerance: Option<f64>,
    /// The check's window `[start, end]` (s), if the summary has it.
    pub window: Option<(f64, f64)>,
    /// Number of UAVs, from the CSV header.
    pub uavs: usize,
    /// Time (s), one entry per CSV row.
    pub t: Vec<f64>,
    /// The leader's `n(t)`: x, y, z.
    pub leader: [Vec<f64>; 3],
    /// `per_uav[i - 1][k]`: quantity `PER_UAV[k]` of UAV `i`.
    per_uav: Vec<Vec<Vec<f64>>>,
}

impl RunData {
    /// Reads `timeseries.csv` and (if present) `summary.json` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            bail!(
                "the run output folder {} does not exist or is not a folder",
                dir.display()
            );
        }
        let (scenario, status, tolerance, window) = read_summary(dir)?;
        let csv_path = dir.join("timeseries.csv");
        let file =
            File::open(&csv_path).with_context(|| format!("cannot open {}", csv_path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(BufReader::with_capacity(1 << 20, file));
        let header = reader
            .headers()
            .with_context(|| format!("cannot read the header of {}", csv_path.display()))?
            .clone();
        if header.is_empty() || header.iter().all(str::is_empty) {
            bail!("{} is empty: no header line", csv_path.display());
        }
        let index: HashMap<&str, usize> = header.iter().enumerate().map(|(k, h)| (h, k)).collect();
        let column = |name: &str| -> Result<usize> {
            index.get(name).copied().with_context(|| {
                format!(
                    "{}: the header has no column `{name}` (expected `t,nx,ny,nz`, then \
                     `x_i,y_i,...,W4_i` for each UAV i)",
                    csv_path.display()
                )
            })
        };
        let mut uavs = 0;
        while index.contains_key(format!("x_{}", uavs + 1).as_str()) {
            uavs += 1;
        }
        if uavs == 0 {
            bail!(
                "{}: the header names no UAV (no column `x_1`)",
                csv_path.display()
            );
        }
        // Slot s of `wanted` receives CSV column wanted[s]: t, nx, ny, nz, then UAV-major.
        let mut wanted = LEADING
            .iter()
            .map(|c| column(c))
            .collect::<Result<Vec<_>>>()?;
        for i in 1..=uavs {
            for c in &PER_UAV {
                wanted.push(column(&format!("{}_{i}", c.name))?);
            }
        }
        let mut slots: Vec<Vec<f64>> = vec![Vec::new(); wanted.len()];
        let mut record = csv::StringRecord::new();
        loop {
            match reader.read_record(&mut record) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    return Err(e).with_context(|| format!("{} is malformed", csv_path.display()));
                }
            }
            let line = record.position().map_or(0, |p| p.line());
            for (slot, &col) in slots.iter_mut().zip(&wanted) {
                let text = record.get(col).unwrap_or("");
                let value: f64 = text.parse().with_context(|| {
                    format!(
                        "{}: line {line}, column `{}`: `{text}` is not a number",
                        csv_path.display(),
                        &header[col]
                    )
                })?;
                slot.push(value);
            }
        }
        if slots[0].is_empty() {
            bail!(
                "{} has a header but no data rows: nothing to plot",
                csv_path.display()
            );
        }
        let mut slots = slots.into_iter();
        let mut next = || slots.next().unwrap_or_default();
        let t = next();
        let leader = [next(), next(), next()];
        let per_uav = (0..uavs)
            .map(|_| (0..PER_UAV.len()).map(|_| next()).collect())
            .collect();
        let scenario = scenario.unwrap_or_else(|| {
            dir.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".to_owned())
        });
        Ok(Self {
            scenario,
            status,
            tolerance,
            window,
            uavs,
            t,
            leader,
            per_uav,
        })
    }

    /// Quantity `k` (an index of [`PER_UAV`], see [`q`]) of UAV `i` (1-based).
    pub fn uav(&self, i: usize, k: usize) -> &[f64] {
        &self.per_uav[i - 1][k]
    }
}

type SummaryInfo = (Option<String>, String, Option<f64>, Option<(f64, f64)>);

/// The scenario name, a one-line outcome, the tolerance and the window; all optional.
fn read_summary(dir: &Path) -> Result<SummaryInfo> {
    let path = dir.join("summary.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok((None, String::new(), None, None));
        }
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    let scenario = json["scenario"].as_str().map(str::to_owned);
    let mut status = String::new();
    if let Some(outcome) = json["outcome"].as_str() {
        status.push_str(&outcome.replace('_', " "));
    }
    if let Some(t) = json["simulated_time"].as_f64() {
        status.push_str(&format!(" after {} s", fmt_num(t)));
    }
    let d = &json["divergence"];
    if let (Some(uav), Some(t)) = (d["uav"].as_u64(), d["t"].as_f64()) {
        status.push_str(&format!(": UAV {uav} at t = {} s", fmt_num(t)));
        if let (Some(signal), Some(bound)) = (d["signal"].as_str(), d["bound"].as_f64()) {
            status.push_str(&format!(", {signal} crossed {}", fmt_num(bound)));
        }
    }
    let tolerance = json["tolerance"]
        .as_f64()
        .filter(|v| v.is_finite() && *v > 0.0);
    let window = match (json["window"][0].as_f64(), json["window"][1].as_f64()) {
        (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a < b => Some((a, b)),
        _ => None,
    };
    Ok((scenario, status.trim().to_owned(), tolerance, window))
}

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

    #[test]
    fn numbers_format_compactly() {
        assert_eq!(fmt_num(2.443), "2.443");
        assert_eq!(fmt_num(120.0), "120");
        assert_eq!(fmt_num(0.05), "0.05");
        assert_eq!(fmt_num(1.5e-5), "1.5e-5");
    }
}
