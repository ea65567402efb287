//! How each UAV comes back after switching cut it off from the leader: the verdict's measure of
//! a link outage, beside the check window's.
//!
//! A UAV with no path of up edges to the leader cannot track it: what is asked of it is to stay
//! bounded meanwhile (the divergence bounds), and after each rejoin to be back within the
//! tolerance within a stated time that grows with how long it was cut off:
//!
//! `bound = RECOVERY_BASE_S + cut x leader_rate / rejoin_rate`
//!
//! with `leader_rate` the fastest the leader moved (m/s) or turned its yaw (rad/s) during the
//! cut, and `rejoin_rate` the link failsafe's. A cut-off UAV holds where it last predicted the
//! leader, so it is off by at most about `cut x leader_rate` when it rejoins, which its
//! estimates then make up at `rejoin_rate`; the base covers the ramps, the braking and the
//! position loop settling. The check window judges each UAV only at the ticks it is neither cut
//! off nor within that time of a rejoin.

use quadswarm::links::CutOff;
use serde::Serialize;

/// The part of the bound that does not grow with the cut (s).
pub const RECOVERY_BASE_S: f64 = 5.0;

/// How long (s) a UAV may take to be back within the tolerance after a cut of `cut_s`.
pub fn recovery_bound(cut_s: f64, leader_rate: f64, rejoin_rate: f64) -> f64 {
    RECOVERY_BASE_S + cut_s * leader_rate / rejoin_rate
}

/// One rejoin, as the summary gives it (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RejoinRecord {
    /// When the path to the leader came back, and how long it had been gone.
    pub at_s: f64,
    pub cut_s: f64,
    /// The time it was given.
    pub bound_s: f64,
    /// How long after the rejoin its error was below the tolerance for good (until the run's end
    /// or the next cut); `None`: not by then.
    pub back_within_s: Option<f64>,
}

impl RejoinRecord {
    /// How much of its bound it used (infinite if never back).
    pub fn share_of_bound(&self) -> f64 {
        self.back_within_s
            .map_or(f64::INFINITY, |b| b / self.bound_s)
    }
}

/// Per UAV: its rejoins and how they went.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RejoinSummary {
    pub rejoins: u32,
    /// Back within the tolerance within the bound.
    pub met: u32,
    /// Not back within the bound, though the stretch to the next cut (or the end) was longer.
    pub missed: u32,
    /// Cut off again (or the run ended) before the bound, and not yet back: not judged.
    pub cut_short: u32,
    /// The judged rejoin that used the most of its bound.
    pub worst: Option<RejoinRecord>,
    /// The max error over the check window's ticks at which it was neither cut off nor
    /// within its bound of a rejoin (m), and how many such ticks there were.
    pub judged_window_max: f64,
    pub judged_window_ticks: u64,
}

#[derive(Debug, Clone, Copy)]
struct Open {
    at: u64,
    cut: u64,
    bound: u64,
    last_above: Option<u64>,
}

#[derive(Debug, Clone, Default)]
struct UavTrack {
    /// The UAV's cuts `(from, end)`, by start.
    cuts: Vec<(u64, u64)>,
    next: usize,
    rate_max: f64,
    open: Option<Open>,
    summary: RejoinSummary,
}

/// Follows every UAV's cuts and rejoins through a run.
#[derive(Debug, Clone, Default)]
pub struct RejoinTracker {
    uavs: Vec<UavTrack>,
    tolerance: f64,
    dt: f64,
    rejoin_rate: f64,
    /// The first tick of the check window.
    settle: u64,
}

impl RejoinTracker {
    pub fn new(
        uavs: usize,
        cuts: &[CutOff],
        tolerance: f64,
        dt: f64,
        rejoin_rate: f64,
        settle_tick: u64,
    ) -> Self {
        let mut tracks = vec![UavTrack::default(); uavs];
        for c in cuts {
            if let Some(t) = tracks.get_mut(c.uav) {
                t.cuts.push((c.from, c.from + c.ticks));
            }
        }
        for t in &mut tracks {
            t.cuts.sort_unstable();
        }
        Self {
            uavs: tracks,
            tolerance,
            dt,
            rejoin_rate,
            settle: settle_tick,
        }
    }

    /// Feeds UAV `i`'s error `e` at tick `k`, the leader moving or turning at `leader_rate`.
    pub fn observe(&mut self, k: u64, i: usize, e: f64, leader_rate: f64) {
        let (dt, rate, tol, settle) = (self.dt, self.rejoin_rate, self.tolerance, self.settle);
        let Some(u) = self.uavs.get_mut(i) else {
            return;
        };
        if let Some(&(from, end)) = u.cuts.get(u.next)
            && k >= end
        {
            u.next += 1;
            let cut = end - from;
            let bound = recovery_bound(cut as f64 * dt, u.rate_max, rate);
            u.open = Some(Open {
                at: end,
                cut,
                bound: (bound / dt).round() as u64,
                last_above: None,
            });
            u.rate_max = 0.0;
        }
        let in_cut = u.cuts.get(u.next).is_some_and(|&(from, _)| k >= from);
        if in_cut {
            if let Some(o) = u.open.take() {
                Self::close(&mut u.summary, o, k, dt);
            }
            u.rate_max = u.rate_max.max(leader_rate);
        } else if let Some(o) = u.open.as_mut()
            && e >= tol
        {
            o.last_above = Some(k);
        }
        let excused = in_cut || u.open.is_some_and(|o| k < o.at + o.bound);
        if k >= settle && !excused {
            u.summary.judged_window_max = u.summary.judged_window_max.max(e);
            u.summary.judged_window_ticks += 1;
        }
    }

    fn close(s: &mut RejoinSummary, o: Open, end: u64, dt: f64) {
        let stretch = end - o.at;
        let back = match o.last_above {
            None => Some(0),
            Some(a) if a + 1 < end => Some(a + 1 - o.at),
            Some(_) => None,
        };
        let record = RejoinRecord {
            at_s: o.at as f64 * dt,
            cut_s: o.cut as f64 * dt,
            bound_s: o.bound as f64 * dt,
            back_within_s: back.map(|b| b as f64 * dt),
        };
        s.rejoins += 1;
        if back.is_some_and(|b| b <= o.bound) {
            s.met += 1;
        } else if stretch < o.bound {
            s.cut_short += 1;
            return;
        } else {
            s.missed += 1;
        }
        if s.worst
            .is_none_or(|w| record.share_of_bound() > w.share_of_bound())
        {
            s.worst = Some(record);
        }
    }

    /// Every UAV's summary, the run having reached `ticks_run`.
    pub fn finish(mut self, ticks_run: u64) -> Vec<RejoinSummary> {
        let dt = self.dt;
        self.uavs
            .iter_mut()
            .map(|u| {
                if let Some(o) = u.open.take() {
                    Self::close(&mut u.summary, o, ticks_run, dt);
                }
                std::mem::take(&mut u.summary)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.01;

    /// A UAV cut off over ticks 100..300 (2 s) of a leader at 1 m/s, rejoin rate 1 m/s: its
    /// bound is 5 + 2 = 7 s, 700 ticks.
    fn tracker() -> RejoinTracker {
        let cut = CutOff {
            uav: 0,
            from: 100,
            ticks: 200,
        };
        RejoinTracker::new(1, &[cut], 0.05, DT, 1.0, 0)
    }

    fn run(errors: impl Fn(u64) -> f64, ticks: u64) -> RejoinSummary {
        let mut t = tracker();
        for k in 0..ticks {
            t.observe(k, 0, errors(k), 1.0);
        }
        t.finish(ticks).remove(0)
    }

    #[test]
    fn a_rejoin_back_within_its_bound_is_met_and_the_ticks_it_was_given_are_not_judged() {
        // 2 m off through the cut, back under the tolerance 3 s after the rejoin at tick 300.
        let s = run(|k| if (100..600).contains(&k) { 2.0 } else { 0.01 }, 2000);
        assert_eq!((s.rejoins, s.met, s.missed, s.cut_short), (1, 1, 0, 0));
        let w = s.worst.expect("judged");
        assert!((w.bound_s - 7.0).abs() < 1e-9, "{w:?}");
        assert!((w.back_within_s.expect("back") - 3.0).abs() < 1e-9, "{w:?}");
        assert_eq!((w.at_s, w.cut_s), (3.0, 2.0));
        // Judged: before the cut and after the bound, 100 + 1000 ticks, all at 0.01 m.
        assert_eq!(s.judged_window_ticks, 1100);
        assert_eq!(s.judged_window_max, 0.01);
    }

    #[test]
    fn a_rejoin_still_off_past_its_bound_is_missed_and_judged() {
        let s = run(|k| if k >= 100 { 2.0 } else { 0.01 }, 2000);
        assert_eq!((s.rejoins, s.met, s.missed), (1, 0, 1));
        assert_eq!(s.worst.and_then(|w| w.back_within_s), None);
        assert_eq!(s.judged_window_max, 2.0);
    }

    #[test]
    fn a_run_that_ends_before_the_bound_leaves_the_rejoin_unjudged() {
        let s = run(|k| if k >= 100 { 2.0 } else { 0.01 }, 500);
        assert_eq!((s.rejoins, s.met, s.missed, s.cut_short), (1, 0, 0, 1));
        assert_eq!(s.worst, None);
        assert_eq!(s.judged_window_ticks, 100);
    }

    #[test]
    fn the_bound_grows_with_the_cut_and_the_leaders_rate() {
        assert_eq!(recovery_bound(0.0, 3.0, 1.0), RECOVERY_BASE_S);
        assert_eq!(recovery_bound(4.0, 0.5, 1.0), RECOVERY_BASE_S + 2.0);
        assert_eq!(recovery_bound(4.0, 0.5, 2.0), RECOVERY_BASE_S + 1.0);
    }
}
