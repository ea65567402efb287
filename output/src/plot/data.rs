//! Reading a run's output folder for the figures: `timeseries.csv` by the column table, and the
//! outcome from `summary.json`. A CSV written before the swarm's columns ([`SWARM`]) is still
//! read: those columns are then NaN, and the figures drawn from them are left out.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::decimate::{Columns, Decimator};
use super::draw::fmt_num;
pub use crate::columns::{LEADING, PER_UAV, SWARM, q};

/// What the figures need from a run: the outcome, and its rows reduced to bounded size by
/// [`Decimator`] (the whole run while it has at most [`super::decimate::BUCKETS`] rows).
pub struct RunData {
    /// `summary.json`'s `"scenario"`, else the folder's name.
    pub scenario: String,
    /// One line about the outcome, from `summary.json` (empty without it).
    pub status: String,
    /// The check's tolerance on the formation error (m), if the summary has it.
    pub tolerance: Option<f64>,
    /// The check's window `[start, end]` (s), if the summary has it.
    pub window: Option<(f64, f64)>,
    /// Number of UAVs.
    pub uavs: usize,
    /// For values against time: per bucket of rows, each column's minimum and maximum in time
    /// order, so every peak is drawn.
    pub lines: Series,
    /// For paths and snapshots: whole rows (the first of each bucket, and the last row).
    pub rows: Series,
    /// The simulated time the run covered (`summary.json`'s `simulated_time`), which may lie
    /// past the last kept tick.
    pub simulated_time: Option<f64>,
    /// The closest approach over every tick, recorded or not (`summary.json`'s `safety`).
    pub least: Option<Least>,
}

/// The least normalised separation of two envelopes over a run, its pair and time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Least {
    pub separation: f64,
    pub pair: [u64; 2],
    pub t: f64,
}

/// Columns of a run laid out as `timeseries.csv` is: `t`, the leader's `n`, then every UAV's.
pub struct Series {
    /// Time (s).
    pub t: Vec<f64>,
    /// The leader's `n(t)`: x, y, z.
    pub leader: [Vec<f64>; 3],
    /// `per_uav[i - 1][k]`: quantity `PER_UAV[k]` of UAV `i`.
    per_uav: Vec<Vec<Vec<f64>>>,
    /// The closest pair's normalised separation (`closest_separation`); its pair's columns
    /// are for readers of the file, no figure draws them.
    pub closest: Vec<f64>,
}

impl Series {
    /// Splits `columns` (in the order of [`crate::columns::header`]) into time, leader and UAVs.
    fn from_columns(uavs: usize, columns: Columns) -> Self {
        let mut columns = columns.into_iter();
        let mut next = || columns.next().unwrap_or_default();
        let t = next();
        let leader = [next(), next(), next()];
        let per_uav = (0..uavs)
            .map(|_| (0..PER_UAV.len()).map(|_| next()).collect())
            .collect();
        let closest = next();
        Self {
            t,
            leader,
            per_uav,
            closest,
        }
    }

    /// Quantity `k` (an index of [`PER_UAV`], see [`q`]) of UAV `i` (1-based).
    pub fn uav(&self, i: usize, k: usize) -> &[f64] {
        &self.per_uav[i - 1][k]
    }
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
        let csv_path = dir.join("timeseries.csv");
        let file = match File::open(&csv_path) {
            Ok(f) => f,
            // A run with `--outputs` but no `csv`: say so, rather than only "not found".
            Err(e)
                if e.kind() == std::io::ErrorKind::NotFound
                    && dir.join("summary.json").is_file() =>
            {
                bail!(
                    "{} has no timeseries.csv to draw from: the run left it out (`--outputs` \
                     without csv); run it again with `--outputs csv,plots`",
                    dir.display()
                );
            }
            Err(e) => {
                return Err(e).with_context(|| format!("cannot open {}", csv_path.display()));
            }
        };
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
        // Slot s of `wanted` receives CSV column wanted[s]: t, nx, ny, nz, then UAV-major,
        // then the swarm's (NaN in a file from before them).
        let mut wanted = LEADING
            .iter()
            .map(|c| column(c).map(Some))
            .collect::<Result<Vec<_>>>()?;
        for i in 1..=uavs {
            for c in &PER_UAV {
                wanted.push(Some(column(&format!("{}_{i}", c.name))?));
            }
        }
        wanted.extend(SWARM.iter().map(|c| index.get(c.name).copied()));
        let mut rows = Decimator::new(wanted.len());
        let mut values = vec![0.0; wanted.len()];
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
            for (value, &col) in values.iter_mut().zip(&wanted) {
                let Some(col) = col else {
                    *value = f64::NAN;
                    continue;
                };
                let text = record.get(col).unwrap_or("");
                *value = text.parse().with_context(|| {
                    format!(
                        "{}: line {line}, column `{}`: `{text}` is not a number",
                        csv_path.display(),
                        &header[col]
                    )
                })?;
            }
            rows.push(&values);
        }
        if rows.rows() == 0 {
            bail!(
                "{} has a header but no data rows: nothing to plot",
                csv_path.display()
            );
        }
        Self::from_rows(dir, uavs, &rows)
    }

    /// The time axis of the figures: from the first kept tick to the end of the run.
    pub fn time_axis(&self) -> std::ops::Range<f64> {
        let t = &self.lines.t;
        match (t.first(), t.last(), self.simulated_time) {
            (Some(&a), Some(&b), Some(end)) if end.is_finite() && end > a => a..end.max(b),
            _ => super::draw::time_range(t),
        }
    }

    /// The figures' data of the run in `dir` from its rows (in the order of [`crate::columns::header`]),
    /// with the outcome read from `dir/summary.json` if it is there.
    pub fn from_rows(dir: &Path, uavs: usize, rows: &Decimator) -> Result<Self> {
        let info = read_summary(dir)?;
        let (lines, instants) = rows.finish();
        let lines = Series::from_columns(uavs, lines);
        let scenario = info
            .as_ref()
            .and_then(|i| i.scenario.clone())
            .unwrap_or_else(|| {
                dir.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "run".to_owned())
            });
        Ok(Self {
            scenario,
            status: info
                .as_ref()
                .map_or(String::new(), |i| status(i, &lines, uavs)),
            tolerance: info.as_ref().and_then(|i| i.tolerance),
            window: info.as_ref().and_then(|i| i.window),
            simulated_time: info
                .as_ref()
                .and_then(|i| i.json["simulated_time"].as_f64()),
            least: info.as_ref().and_then(|i| least(&i.json)),
            uavs,
            lines,
            rows: Series::from_columns(uavs, instants),
        })
    }
}

/// What the figures take from `summary.json`: the scenario's name, the check, and the JSON
/// itself for the status line.
struct SummaryInfo {
    scenario: Option<String>,
    tolerance: Option<f64>,
    window: Option<(f64, f64)>,
    json: serde_json::Value,
}

/// `dir/summary.json`, if there is one.
fn read_summary(dir: &Path) -> Result<Option<SummaryInfo>> {
    let path = dir.join("summary.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    let tolerance = json["tolerance"]
        .as_f64()
        .filter(|v| v.is_finite() && *v > 0.0);
    let window = match (json["window"][0].as_f64(), json["window"][1].as_f64()) {
        (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a < b => Some((a, b)),
        _ => None,
    };
    Ok(Some(SummaryInfo {
        scenario: json["scenario"].as_str().map(str::to_owned),
        tolerance,
        window,
        json,
    }))
}

/// `summary.json`'s closest approach, if it has one (`null` for one UAV).
fn least(json: &serde_json::Value) -> Option<Least> {
    let s = &json["safety"];
    Some(Least {
        separation: s["min_separation"].as_f64()?,
        pair: [
            s["min_separation_pair"][0].as_u64()?,
            s["min_separation_pair"][1].as_u64()?,
        ],
        t: s["min_separation_t"].as_f64()?,
    })
}

/// A second half of the check window whose largest error is above this share of the first
/// half's is not decaying any more: a bounded oscillation, not a convergence still under way.
pub const STILL_DECAYING: f64 = 0.5;

/// The one line under each figure's title: what happened, in numbers the reader can check
/// against the figures.
///
/// - converged, still decaying: the largest error over the window;
/// - converged, not decaying: the band the errors oscillate in over the window's second half
///   (its largest error above [`STILL_DECAYING`] of the first half's);
/// - not converged: the largest error over the window, which UAV, against the tolerance;
/// - diverged: which UAV, when, and what crossed which bound;
/// - collision: which two envelopes overlapped first and when, and the deepest overlap;
/// - incomplete: when it stopped.
fn status(info: &SummaryInfo, lines: &Series, uavs: usize) -> String {
    let json = &info.json;
    let tol = info
        .tolerance
        .map_or(String::new(), |t| format!(" (tolerance {} m)", fmt_num(t)));
    let per_uav = |key: &str| -> Vec<(u64, f64)> {
        json["uavs"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|u| Some((u["uav"].as_u64()?, u[key].as_f64()?)))
                    .collect()
            })
            .unwrap_or_default()
    };
    let worst = |key: &str| per_uav(key).into_iter().max_by(|a, b| a.1.total_cmp(&b.1));
    let window = info.window.map_or(String::new(), |(a, b)| {
        format!(" over [{}, {}] s", fmt_num(a), fmt_num(b))
    });
    match json["outcome"].as_str() {
        Some("converged") => {
            let (first, second) = (
                worst("window_first_half_max"),
                worst("window_second_half_max"),
            );
            let Some((_, max)) = worst("window_max") else {
                return "converged".to_owned();
            };
            match (first, second, info.window) {
                (Some((_, f)), Some((_, s)), Some((a, b))) if s > STILL_DECAYING * f => {
                    let mid = 0.5 * (a + b);
                    let lo = (1..=uavs)
                        .flat_map(|i| {
                            lines
                                .t
                                .iter()
                                .zip(lines.uav(i, q::E))
                                .filter(|(t, _)| **t >= mid && **t <= b)
                                .map(|(_, e)| *e)
                        })
                        .filter(|e| e.is_finite())
                        .fold(f64::INFINITY, f64::min);
                    let lo = if lo.is_finite() { lo } else { 0.0 };
                    format!(
                        "converged to a bounded oscillation: e_i between {} and {} m over [{}, {}] s{tol}",
                        fmt_num(lo),
                        fmt_num(s),
                        fmt_num(mid),
                        fmt_num(b)
                    )
                }
                _ => format!(
                    "converged: every e_i at most {} m{window}, still decaying{tol}",
                    fmt_num(max)
                ),
            }
        }
        Some("not_converged") => match worst("window_max") {
            Some((uav, max)) => format!(
                "not converged: e_{uav} reaches {} m{window}{tol}",
                fmt_num(max)
            ),
            None => "not converged".to_owned(),
        },
        Some("diverged") => {
            let d = &json["divergence"];
            let mut s = "diverged".to_owned();
            if let (Some(uav), Some(t)) = (d["uav"].as_u64(), d["t"].as_f64()) {
                s.push_str(&format!(" at t = {} s: UAV {uav}", fmt_num(t)));
                if let (Some(signal), Some(bound)) = (d["signal"].as_str(), d["bound"].as_f64()) {
                    s.push_str(&format!(", {signal} crossed {}", fmt_num(bound)));
                }
            }
            s
        }
        Some("collision") => {
            let sf = &json["safety"];
            let at = |c: &serde_json::Value| -> Option<String> {
                Some(format!(
                    "UAVs {} and {} at t = {} s",
                    c["pair"][0].as_u64()?,
                    c["pair"][1].as_u64()?,
                    fmt_num(c["t"].as_f64()?)
                ))
            };
            let deepest = &sf["deepest_collision"];
            match (
                at(&sf["first_collision"]),
                at(deepest),
                deepest["depth"].as_f64(),
            ) {
                (Some(first), Some(deepest), Some(depth)) => format!(
                    "collision: first {first}; the deepest {deepest}, {} m deep",
                    fmt_num(depth)
                ),
                _ => "collision".to_owned(),
            }
        }
        Some("incomplete") => match json["simulated_time"].as_f64() {
            Some(t) => format!("incomplete: the run stopped at t = {} s", fmt_num(t)),
            None => "incomplete".to_owned(),
        },
        Some(other) => other.replace('_', " "),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// One UAV whose error over `[0, 10]` s is `e(t)`, sampled every 0.1 s.
    fn lines(e: impl Fn(f64) -> f64) -> Series {
        let t: Vec<f64> = (0..=100).map(|k| k as f64 * 0.1).collect();
        let mut columns: Columns = vec![Vec::new(); crate::columns::width(1)];
        for &t in &t {
            columns[0].push(t);
            for (k, col) in columns.iter_mut().enumerate().skip(1) {
                col.push(if k == LEADING.len() + q::E { e(t) } else { 0.0 });
            }
        }
        Series::from_columns(1, columns)
    }

    fn info(json: serde_json::Value) -> SummaryInfo {
        SummaryInfo {
            scenario: None,
            tolerance: Some(0.2),
            window: Some((4.0, 10.0)),
            json,
        }
    }

    fn converged(first: f64, second: f64) -> serde_json::Value {
        json!({"outcome": "converged", "uavs": [{"uav": 1, "window_max": first.max(second),
            "window_first_half_max": first, "window_second_half_max": second}]})
    }

    #[test]
    fn a_steady_oscillation_is_not_called_a_convergence_under_way() {
        // 0.003 ... 0.14 m, as steady in the second half of the window as in the first.
        let osc = |t: f64| 0.0715 + 0.0685 * (3.0 * t).sin();
        let s = status(&info(converged(0.14, 0.14)), &lines(osc), 1);
        assert!(s.starts_with("converged to a bounded oscillation"), "{s}");
        assert!(
            s.contains("between 0.003") && s.contains("and 0.14 m over [7, 10] s"),
            "{s}"
        );
        assert!(s.contains("tolerance 0.2 m"), "{s}");
        // Halving over the window: still decaying.
        let s = status(&info(converged(0.1, 0.04)), &lines(|t| (-t).exp()), 1);
        assert_eq!(
            s,
            "converged: every e_i at most 0.1 m over [4, 10] s, still decaying (tolerance 0.2 m)"
        );
    }

    #[test]
    fn failures_say_what_failed_and_when() {
        let flat = lines(|_| 1.0);
        let s = json!({"outcome": "not_converged", "uavs": [
            {"uav": 1, "window_max": 0.5}, {"uav": 2, "window_max": 0.7}]});
        assert_eq!(
            status(&info(s), &flat, 1),
            "not converged: e_2 reaches 0.7 m over [4, 10] s (tolerance 0.2 m)"
        );
        let d = json!({"outcome": "diverged", "divergence":
            {"uav": 3, "t": 2.443, "signal": "formation error", "bound": 50.0}});
        assert_eq!(
            status(&info(d), &flat, 1),
            "diverged at t = 2.443 s: UAV 3, formation error crossed 50"
        );
        let c = json!({"outcome": "collision", "safety": {
            "first_collision": {"pair": [1, 2], "t": 0.605, "depth": 1e-4},
            "deepest_collision": {"pair": [2, 4], "t": 1.074, "depth": 0.77}}});
        assert_eq!(
            status(&info(c), &flat, 1),
            "collision: first UAVs 1 and 2 at t = 0.605 s; the deepest UAVs 2 and 4 at \
             t = 1.074 s, 0.77 m deep"
        );
        let i = json!({"outcome": "incomplete", "simulated_time": 1.5});
        assert_eq!(
            status(&info(i), &flat, 1),
            "incomplete: the run stopped at t = 1.5 s"
        );
    }
}
