//! The battery's safety axis (`quadswarm battery --safety`): every case starts up to
//! [`OFFSET_MAX`] m off its slot, half of them from the slot across the formation (so that the
//! straight paths cross in the middle), on the battery's paths (agile leaders among them),
//! and flies twice: without the safety layer (`remedies.safety_filter` off) and with it. The
//! tables put the two side by side: collisions, deadlocks, divergences and formation errors.
//!
//! Case `i` crosses when `(i div 10)` is odd: any 20 consecutive cases hold every graph and
//! disturbance with and without crossing. Its offset is drawn from its own stream under a third key, so the
//! rest of the case is the battery's case `i`.

use std::fmt::Write as _;

use quadswarm::config::SafetyFilter;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{
    BatteryCase, CaseResult, ClassStats, DISTURBANCES, SPEED_BUCKETS, STEPS, below,
    disturbance_label, pick,
};

/// The largest start offset (m) of the safety axis.
pub const OFFSET_MAX: f64 = 30.0;
/// The offset bands of its tables (m, `[low, high)`; the last includes its top).
pub const OFFSET_BUCKETS: [[f64; 2]; 3] = [[0.0, 10.0], [10.0, 20.0], [20.0, OFFSET_MAX]];
/// With the layer, a class's median window max may be at most this many times the median
/// without it.
pub const MEDIAN_RATIO_TARGET: f64 = 1.5;

/// What the safety axis does to one case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseSafety {
    /// Starts from the slot across the formation (`new --crossing`).
    pub crossing: bool,
    /// Flies the safety layer.
    pub layer: bool,
}

impl CaseSafety {
    /// Case `index` of the battery of `seed` with the safety axis, flown `layer` on or off:
    /// the battery's case, its offset drawn again up to [`OFFSET_MAX`].
    pub fn draw(seed: u64, index: usize, layer: bool) -> BatteryCase {
        let mut rng = safety_rng(seed, index);
        let per = f64::from(STEPS);
        let offset = below(&mut rng, (OFFSET_MAX * per) as u64 + 1) as f64 / per;
        BatteryCase {
            offset,
            safety: Some(Self {
                crossing: (index / 10) % 2 == 1,
                layer,
            }),
            ..BatteryCase::draw(seed, index)
        }
    }

    /// The case's remedies: the layer off, or on (the controller's own settings, else the
    /// recommended ones).
    pub fn apply(&self, filter: &mut Option<SafetyFilter>) {
        *filter = if self.layer {
            Some(filter.unwrap_or(SafetyFilter::RECOMMENDED))
        } else {
            None
        };
    }

    /// `-crossing-layer`, `-nolayer`: the end of the case's name.
    pub fn suffix(&self) -> String {
        format!(
            "{}-{}",
            if self.crossing { "-crossing" } else { "" },
            if self.layer { "layer" } else { "nolayer" }
        )
    }
}

fn safety_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..14].copy_from_slice(b"safety");
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(index as u64);
    rng
}

/// What the header says of the safety axis.
pub fn header() -> String {
    format!(
        "Safety axis (`--safety`): every case starts 0-{OFFSET_MAX} m off its slot, in every \
         other group of ten from the slot across the formation (`new --crossing`: the \
         straight paths cross in the middle), and flies twice, without the safety layer and \
         with it (`remedies.safety_filter`). Collided: two collision envelopes overlapped at \
         some tick (the case then misses its target). Deadlocked: a UAV ended outside its \
         target with another within {} of touching (held short of its slot).\n\n",
        crate::monitor::DEADLOCK_SEPARATION
    )
}

/// The safety targets: no collision with the layer, medians within [`MEDIAN_RATIO_TARGET`],
/// no divergence the layer brings.
pub fn targets(results: &[CaseResult]) -> String {
    let (without, with) = halves(results.iter().collect());
    let met = |ok: bool| if ok { "met" } else { "**not met**" };
    let collided = with.iter().filter(|r| r.collided).count();
    let before = without.iter().filter(|r| r.collided).count();
    let new_divergence = with
        .iter()
        .filter(|r| r.outcome == crate::monitor::Outcome::Diverged)
        .filter(|r| {
            !without.iter().any(|w| {
                w.case.index == r.case.index && w.outcome == crate::monitor::Outcome::Diverged
            })
        })
        .count();
    let median = |rs: &[&CaseResult]| ClassStats::of(rs.iter().copied()).window_max.map(|w| w[1]);
    let mut text = String::from("## Safety targets\n\n");
    let _ = writeln!(
        text,
        "- with the layer, no two envelopes overlap: {} ({collided} of {} collided; {before} \
         without it)",
        met(collided == 0),
        with.len()
    );
    let _ = writeln!(
        text,
        "- the layer brings no divergence: {} ({new_divergence} cases diverged with it only)",
        met(new_divergence == 0)
    );
    for d in DISTURBANCES {
        fn of<'a>(
            rs: &[&'a CaseResult],
            d: quadswarm::config::DisturbanceKind,
        ) -> Vec<&'a CaseResult> {
            rs.iter()
                .copied()
                .filter(|r| r.case.disturbance == d)
                .collect()
        }
        let (a, b) = (median(&of(&without, d)), median(&of(&with, d)));
        if let (Some(a), Some(b)) = (a, b) {
            let _ = writeln!(
                text,
                "- {}: median window max with the layer within {MEDIAN_RATIO_TARGET}x of \
                 without: {} ({b:.4} m against {a:.4} m, {:.2}x)",
                disturbance_label(d),
                met(b <= MEDIAN_RATIO_TARGET * a),
                b / a
            );
        }
    }
    text.push('\n');
    text
}

/// The results without the layer and with it.
fn halves(results: Vec<&CaseResult>) -> (Vec<&CaseResult>, Vec<&CaseResult>) {
    results
        .into_iter()
        .partition(|r| r.case.safety.is_some_and(|s| !s.layer))
}

/// The safety tables: by graph and disturbance, by crossing, by offset and by leader speed,
/// each row the same cases without and with the layer.
pub fn tables(results: &[CaseResult]) -> String {
    let crossing = |c: &BatteryCase| c.safety.is_some_and(|s| s.crossing);
    let mut md = String::new();
    let rows = super::by_graph(results, |_| true);
    md.push_str(&table("Safety, by graph and disturbance", "class", &rows));
    let rows: Vec<_> = [false, true]
        .into_iter()
        .flat_map(|x| DISTURBANCES.map(move |d| (x, d)))
        .map(|(x, d)| {
            let label = if x { "crossing" } else { "own slot" };
            (
                format!("{label}, {}", disturbance_label(d)),
                pick(results, |c| crossing(c) == x && c.disturbance == d),
            )
        })
        .collect();
    md.push_str(&table(
        "Safety, starting across the formation or not",
        "start",
        &rows,
    ));
    let rows: Vec<_> = OFFSET_BUCKETS
        .iter()
        .map(|&[lo, hi]| {
            let last = hi >= OFFSET_MAX;
            (
                format!("{lo}-{hi} m"),
                pick(results, |c| c.offset >= lo && (c.offset < hi || last)),
            )
        })
        .collect();
    md.push_str(&table("Safety, by start offset", "offset", &rows));
    let rows: Vec<_> = std::iter::once((
        "hover, polynomial".to_string(),
        pick(results, |c| c.speed.is_none()),
    ))
    .chain(SPEED_BUCKETS.iter().enumerate().map(|(k, [lo, hi])| {
        (
            format!("{lo}-{hi} m/s"),
            pick(results, |c| c.speed_bucket() == Some(k)),
        )
    }))
    .collect();
    md.push_str(&table("Safety, by leader speed", "leader", &rows));
    let all = vec![("all".to_string(), results.iter().collect())];
    md.push_str(&table("Safety, all cases", "cases", &all));
    md
}

fn table(title: &str, what: &str, rows: &[(String, Vec<&CaseResult>)]) -> String {
    let mut text = format!(
        "## {title}\n\n\
         | {what} | cases | collided without | collided with | deadlocked with | diverged \
         without | diverged with | within target without | within target with | median \
         window max without (m) | with (m) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for (label, rs) in rows {
        let (without, with) = halves(rs.clone());
        let (a, b) = (
            ClassStats::of(without.iter().copied()),
            ClassStats::of(with.iter().copied()),
        );
        let median = |s: &ClassStats| {
            s.window_max
                .map_or("-".to_string(), |w| super::metres(w[1]))
        };
        let _ = writeln!(
            text,
            "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            a.cases,
            a.collided,
            b.collided,
            b.deadlocked,
            a.diverged,
            b.diverged,
            a.within_target,
            b.within_target,
            median(&a),
            median(&b)
        );
    }
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_axis_keeps_the_case_and_draws_offsets_to_thirty_metres() {
        let mut crossing = 0;
        let mut far = 0.0_f64;
        for i in 0..100 {
            let plain = BatteryCase::draw(4, i);
            let a = CaseSafety::draw(4, i, false);
            let b = CaseSafety::draw(4, i, true);
            assert_eq!(
                BatteryCase {
                    offset: plain.offset,
                    safety: None,
                    ..a.clone()
                },
                plain
            );
            assert_eq!(a.offset, b.offset);
            assert!((0.0..=OFFSET_MAX).contains(&a.offset));
            far = far.max(a.offset);
            crossing += usize::from(a.safety.expect("safety").crossing);
        }
        assert_eq!(crossing, 50);
        assert!(far > 25.0, "{far}");
    }

    #[test]
    fn the_layer_is_on_or_off_as_the_case_asks() {
        let on = CaseSafety {
            crossing: false,
            layer: true,
        };
        let mut f = None;
        on.apply(&mut f);
        assert_eq!(f, Some(SafetyFilter::RECOMMENDED));
        CaseSafety { layer: false, ..on }.apply(&mut f);
        assert_eq!(f, None);
    }
}
