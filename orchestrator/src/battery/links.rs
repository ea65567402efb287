//! The battery's link axis (`quadswarm battery --links`): every case also flies a `[links]`
//! section, of one of six classes, with its values drawn from the case's own stream of link
//! draws, so that the rest of the case (graph, swarm, path, disturbance) is the one the battery
//! without links flies, and the two tables can be compared case by case.
//!
//! Case `i` has class `(i div 10) mod 6` ([`LinkClass::ALL`]): any 60 consecutive cases hold
//! each graph, disturbance and link class combination once.

use std::fmt::Write as _;

use quadswarm::generate::GenerateSpec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{BatteryCase, CaseResult, DISTURBANCES, STEPS, below, disturbance_label, pick, table};

/// A delay-only case's delay (ms, whole): `0..=DELAY_MS`.
pub const DELAY_MS: u32 = 50;
/// A drop-only case's probability that a message is lost: `0..=DROP_MAX`, in hundredths.
pub const DROP_MAX: f64 = 0.3;
/// A switching case's dwell times (s): `[min, max]` both drawn in this range.
pub const DWELL: [f64; 2] = [1.0, 10.0];
/// A burst case's Gilbert-Elliott channel: the mean good stay and the mean burst (s), drawn in
/// these ranges; every message in a burst is lost.
pub const BURST_GOOD: [f64; 2] = [2.0, 20.0];
pub const BURST_BAD: [f64; 2] = [0.05, 1.0];
/// A path-loss case's half range (m): half the messages lost at this distance.
pub const HALF_RANGE: [f64; 2] = [5.0, 30.0];
/// A switching case switches until this long before the end (s), then every edge stays up:
/// the check window then judges how the swarm came back after its last rejoin.
pub const SETTLED_S: f64 = 30.0;
/// The delay bands of the tables (ms, `[low, high)`; the last includes its top).
pub const DELAY_BUCKETS: [[f64; 2]; 4] = [[0.0, 10.0], [10.0, 20.0], [20.0, 35.0], [35.0, 50.0]];
/// The drop bands of the tables.
pub const DROP_BUCKETS: [[f64; 2]; 3] = [[0.0, 0.1], [0.1, 0.2], [0.2, DROP_MAX]];
/// The bands of a switching case's shortest dwell (s).
pub const DWELL_BUCKETS: [[f64; 2]; 3] = [[1.0, 3.0], [3.0, 6.0], [6.0, 10.0]];

/// What a case's links do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkClass {
    /// Every neighbour and leader message late by the same delay.
    Delay,
    /// Messages lost at random.
    Drop,
    /// Messages lost in bursts (a Gilbert-Elliott channel per direction of every link).
    Bursts,
    /// Messages lost the more the farther apart (log-distance path loss).
    PathLoss,
    /// Seeded random switching of every edge (`missing = "drop"`, as `quadswarm new` writes).
    Switching,
    /// All three at once.
    All,
}

impl LinkClass {
    pub const ALL: [LinkClass; 6] = [
        Self::Delay,
        Self::Drop,
        Self::Bursts,
        Self::PathLoss,
        Self::Switching,
        Self::All,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Delay => "delay",
            Self::Drop => "drop",
            Self::Bursts => "bursts",
            Self::PathLoss => "path-loss",
            Self::Switching => "switching",
            Self::All => "all",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Self::Delay => "delay only",
            Self::Drop => "drops only",
            Self::Bursts => "bursts only",
            Self::PathLoss => "path loss only",
            Self::Switching => "switching only",
            Self::All => "delay, drops and switching",
        }
    }
}

/// The `[links]` of one case: what `quadswarm new --delay --drop --switching` is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseLinks {
    pub class: LinkClass,
    /// Delay of every neighbour and leader message (ms, whole).
    pub delay_ms: Option<f64>,
    /// Probability that a neighbour or leader message is lost.
    pub drop: Option<f64>,
    /// Random switching: each edge up and down for dwell times drawn in `[min, max]` s.
    pub switching: Option<[f64; 2]>,
    /// Bursts: the mean good stay and the mean burst (s).
    pub burst: Option<[f64; 2]>,
    /// Path loss: the half range (m).
    pub path_loss: Option<f64>,
}

impl CaseLinks {
    /// The links of case `index` of the battery of `seed`.
    pub fn draw(seed: u64, index: usize) -> Self {
        let class = LinkClass::ALL[(index / 10) % LinkClass::ALL.len()];
        let mut rng = link_rng(seed, index);
        // Every value is drawn in every class, so the draws do not depend on the class.
        let delay_ms = below(&mut rng, u64::from(DELAY_MS) + 1) as f64;
        let per = f64::from(STEPS);
        let drop = below(&mut rng, (DROP_MAX * per).round() as u64 + 1) as f64 / per;
        let dwell = |rng: &mut ChaCha8Rng| {
            let (lo, hi) = ((DWELL[0] * per) as u64, (DWELL[1] * per) as u64);
            (lo + below(rng, hi - lo + 1)) as f64 / per
        };
        let (a, b) = (dwell(&mut rng), dwell(&mut rng));
        let switching = [a.min(b), a.max(b)];
        let mut within = |[lo, hi]: [f64; 2]| {
            let (lo, hi) = ((lo * per).round() as u64, (hi * per).round() as u64);
            (lo + below(&mut rng, hi - lo + 1)) as f64 / per
        };
        let burst = [within(BURST_GOOD), within(BURST_BAD)];
        let half_range = within(HALF_RANGE);
        let is = |c: &[LinkClass]| c.contains(&class);
        use LinkClass::*;
        Self {
            class,
            delay_ms: is(&[Delay, All]).then_some(delay_ms),
            drop: is(&[Drop, All]).then_some(drop),
            switching: is(&[Switching, All]).then_some(switching),
            burst: is(&[Bursts]).then_some(burst),
            path_loss: is(&[PathLoss]).then_some(half_range),
        }
    }

    /// Asks the generator for these links.
    pub fn apply(&self, spec: &mut GenerateSpec) {
        spec.delay_ms = self.delay_ms;
        spec.drop = self.drop;
        spec.switching = self.switching;
        spec.switching_until = self
            .switching
            .map(|_| spec.duration - SETTLED_S)
            .filter(|&t| t > 0.0);
        spec.burst = self.burst;
        spec.path_loss = self.path_loss;
    }

    fn delay_bucket(&self) -> Option<usize> {
        self.delay_ms.map(|d| super::bucket(&DELAY_BUCKETS, d))
    }

    fn drop_bucket(&self) -> Option<usize> {
        self.drop.map(|p| super::bucket(&DROP_BUCKETS, p))
    }

    fn dwell_bucket(&self) -> Option<usize> {
        self.switching
            .map(|[lo, _]| super::bucket(&DWELL_BUCKETS, lo))
    }
}

/// The stream of link draws of case `index`: the case's own stream under a second key, so the
/// link draws leave the case's other draws as they are without links.
fn link_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..13].copy_from_slice(b"links");
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(index as u64);
    rng
}

/// What the header says of the link axis.
pub fn header() -> String {
    format!(
        "Link axis (`--links`): every case also flies a `[links]` section of one class, in \
         turn: a delay of 0-{DELAY_MS} ms on every neighbour and leader message; drops of \
         0-{}% of them; seeded random switching of every edge, each up and down for dwell \
         times in [min, max] drawn in {}-{} s (the union of the graphs is the case's graph, \
         connected), with `missing = \"drop\"`, until {SETTLED_S} s before the end, when every \
         edge comes up for good; bursts of loss on every link, a Gilbert-Elliott channel of \
         mean good stay {}-{} s and mean burst {}-{} s; path loss of half range {}-{} m; or \
         delay, drops and switching at once.\n\n",
        DROP_MAX * 100.0,
        DWELL[0],
        DWELL[1],
        BURST_GOOD[0],
        BURST_GOOD[1],
        BURST_BAD[0],
        BURST_BAD[1],
        HALF_RANGE[0],
        HALF_RANGE[1],
    )
}

/// The link tables: by class and disturbance, each class by graph and disturbance, and each
/// single-model class by the size of its model (the delay also by the leader's speed, since a
/// delay costs a lag of the moving formation).
pub fn tables(results: &[CaseResult]) -> String {
    let class_of = |c: &BatteryCase| c.links.map(|l| l.class);
    let band = |[lo, hi]: [f64; 2], unit: &str| format!("{lo}-{hi}{unit}");
    let mut by_class = Vec::new();
    for class in LinkClass::ALL {
        for d in DISTURBANCES {
            by_class.push((
                format!("{}, {}", class.describe(), disturbance_label(d)),
                pick(results, |c| {
                    class_of(c) == Some(class) && c.disturbance == d
                }),
            ));
        }
    }
    let mut md = table("By link class", "links", &by_class);
    for class in LinkClass::ALL {
        let rows = super::by_graph(results, |c| class_of(c) == Some(class));
        md.push_str(&table(
            &format!("Links: {}, by graph", class.describe()),
            "class",
            &rows,
        ));
    }
    let only = |class: LinkClass| move |c: &BatteryCase| class_of(c) == Some(class);
    let delay_rows: Vec<_> = DISTURBANCES
        .iter()
        .flat_map(|&d| (0..DELAY_BUCKETS.len()).map(move |k| (k, d)))
        .map(|(k, d)| {
            (
                format!(
                    "{}, {}",
                    band(DELAY_BUCKETS[k], " ms"),
                    disturbance_label(d)
                ),
                pick(results, |c| {
                    only(LinkClass::Delay)(c)
                        && c.disturbance == d
                        && c.links.and_then(|l| l.delay_bucket()) == Some(k)
                }),
            )
        })
        .collect();
    md.push_str(&table("Delay only, by delay", "delay", &delay_rows));
    // The lag a delay costs grows with the leader's speed: delay bands against slow and fast.
    let speed_rows: Vec<_> = (0..DELAY_BUCKETS.len())
        .flat_map(|k| [false, true].map(move |fast| (k, fast)))
        .map(|(k, fast)| {
            let label = if fast { ">= 1 m/s" } else { "< 1 m/s or none" };
            (
                format!("{}, leader {label}", band(DELAY_BUCKETS[k], " ms")),
                pick(results, |c| {
                    only(LinkClass::Delay)(c)
                        && c.links.and_then(|l| l.delay_bucket()) == Some(k)
                        && c.speed.is_some_and(|v| v >= 1.0) == fast
                }),
            )
        })
        .collect();
    md.push_str(&table(
        "Delay only, by delay and leader speed",
        "delay, leader speed",
        &speed_rows,
    ));
    let drop_rows: Vec<_> = DISTURBANCES
        .iter()
        .flat_map(|&d| (0..DROP_BUCKETS.len()).map(move |k| (k, d)))
        .map(|(k, d)| {
            let [lo, hi] = DROP_BUCKETS[k].map(|p| p * 100.0);
            (
                format!("{}, {}", band([lo, hi], " %"), disturbance_label(d)),
                pick(results, |c| {
                    only(LinkClass::Drop)(c)
                        && c.disturbance == d
                        && c.links.and_then(|l| l.drop_bucket()) == Some(k)
                }),
            )
        })
        .collect();
    md.push_str(&table("Drops only, by drop rate", "drops", &drop_rows));
    let dwell_rows: Vec<_> = DISTURBANCES
        .iter()
        .flat_map(|&d| (0..DWELL_BUCKETS.len()).map(move |k| (k, d)))
        .map(|(k, d)| {
            (
                format!("{}, {}", band(DWELL_BUCKETS[k], " s"), disturbance_label(d)),
                pick(results, |c| {
                    only(LinkClass::Switching)(c)
                        && c.disturbance == d
                        && c.links.and_then(|l| l.dwell_bucket()) == Some(k)
                }),
            )
        })
        .collect();
    md.push_str(&table(
        "Switching only, by shortest dwell",
        "shortest dwell",
        &dwell_rows,
    ));
    // Why switching fails: a UAV cut off from everyone who hears the leader flies on its own
    // estimate of the leader's motion until an edge returns.
    let cut_rows: Vec<_> = std::iter::once(None)
        .chain((0..CUT_OFF_BUCKETS.len()).map(Some))
        .map(|k| {
            let label = k.map_or_else(
                || "never".to_string(),
                |k| match CUT_OFF_BUCKETS[k] {
                    [lo, hi] if hi.is_finite() => format!("{lo}-{hi} s"),
                    [lo, _] => format!(">= {lo} s"),
                },
            );
            (
                label,
                pick(results, |c| {
                    c.links.is_some_and(|l| l.switching.is_some())
                        && cut_off_bucket(results, c) == k
                }),
            )
        })
        .collect();
    md.push_str(&table(
        "Switching (alone or with the rest), by the longest time a UAV is cut off from the leader",
        "longest cut-off",
        &cut_rows,
    ));
    let _ = writeln!(md);
    md
}

/// The bands of the longest cut-off (s, `[low, high)`).
pub const CUT_OFF_BUCKETS: [[f64; 2]; 4] =
    [[0.0, 1.0], [1.0, 3.0], [3.0, 10.0], [10.0, f64::INFINITY]];

/// Which of [`CUT_OFF_BUCKETS`] the case's longest cut-off falls in (`None`: never cut off).
fn cut_off_bucket(results: &[CaseResult], case: &BatteryCase) -> Option<usize> {
    let r = results.iter().find(|r| r.case.index == case.index)?;
    r.graph
        .longest_cut_off
        .map(|s| super::bucket(&CUT_OFF_BUCKETS, s))
}

/// The CSV columns of a case's links (empty without `--links`).
pub fn csv_cells(links: Option<&CaseLinks>) -> [String; 8] {
    let Some(l) = links else {
        return Default::default();
    };
    let opt = |x: Option<f64>| x.map_or_else(String::new, |v| v.to_string());
    [
        l.class.name().to_string(),
        opt(l.delay_ms),
        opt(l.drop),
        opt(l.switching.map(|s| s[0])),
        opt(l.switching.map(|s| s[1])),
        opt(l.burst.map(|b| b[0])),
        opt(l.burst.map(|b| b[1])),
        opt(l.path_loss),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixty_consecutive_cases_hold_every_graph_disturbance_and_link_class_once() {
        for start in [0, 60, 17] {
            let mut seen = std::collections::BTreeSet::new();
            for i in start..start + 60 {
                let c = BatteryCase::draw_with_links(5, i);
                let class = c.links.expect("links").class;
                seen.insert((c.graph as usize, c.disturbance as usize, class as usize));
            }
            assert_eq!(seen.len(), 60, "from case {start}");
        }
    }

    #[test]
    fn link_values_are_drawn_within_their_ranges_and_leave_the_case_as_it_was() {
        let mut delays = std::collections::BTreeSet::new();
        let mut drops = [f64::INFINITY, 0.0_f64];
        let mut dwells = [f64::INFINITY, 0.0_f64];
        for i in 0..400 {
            let with = BatteryCase::draw_with_links(2, i);
            let without = BatteryCase::draw(2, i);
            assert_eq!(
                BatteryCase {
                    links: None,
                    ..with.clone()
                },
                without
            );
            let l = with.links.expect("links");
            let has = (
                l.delay_ms.is_some(),
                l.drop.is_some(),
                l.switching.is_some(),
                l.burst.is_some(),
                l.path_loss.is_some(),
            );
            let expected = match l.class {
                LinkClass::Delay => (true, false, false, false, false),
                LinkClass::Drop => (false, true, false, false, false),
                LinkClass::Bursts => (false, false, false, true, false),
                LinkClass::PathLoss => (false, false, false, false, true),
                LinkClass::Switching => (false, false, true, false, false),
                LinkClass::All => (true, true, true, false, false),
            };
            if let Some([good, bad]) = l.burst {
                assert!((BURST_GOOD[0]..=BURST_GOOD[1]).contains(&good), "{good}");
                assert!((BURST_BAD[0]..=BURST_BAD[1]).contains(&bad), "{bad}");
            }
            if let Some(m) = l.path_loss {
                assert!((HALF_RANGE[0]..=HALF_RANGE[1]).contains(&m), "{m}");
            }
            assert_eq!(has, expected, "{l:?}");
            if let Some(d) = l.delay_ms {
                assert!(d.fract() == 0.0 && (0.0..=f64::from(DELAY_MS)).contains(&d));
                delays.insert(d as u32);
            }
            if let Some(p) = l.drop {
                assert!((0.0..=DROP_MAX).contains(&p), "{p}");
                drops = [drops[0].min(p), drops[1].max(p)];
            }
            if let Some([lo, hi]) = l.switching {
                assert!(DWELL[0] <= lo && lo <= hi && hi <= DWELL[1], "{lo} {hi}");
                dwells = [dwells[0].min(lo), dwells[1].max(hi)];
            }
        }
        assert!(delays.contains(&0) || delays.contains(&1), "{delays:?}");
        assert!(delays.iter().any(|&d| d >= 48), "{delays:?}");
        assert!(drops[0] <= 0.01 && drops[1] >= 0.29, "{drops:?}");
        assert!(dwells[0] < 1.2 && dwells[1] > 9.8, "{dwells:?}");
    }
}
