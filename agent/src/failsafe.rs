//! The link failsafe (remedy `link_failsafe`): what a UAV does when its radio no longer brings
//! it news of the leader, and how it comes back.
//!
//! A vehicle knows only what it hears, so being cut off is measured, not told: every message
//! carries the age of its sender's freshest leader information (`SharedData::leader_age`), and
//! a UAV's own age is the smallest of what reached it this tick (0 if the leader's reference
//! did). In a group with no path to the leader every age grows by one a tick, and past
//! `hold_after` the group counts itself cut off. Then:
//!
//! - **Cut off**: the observers brake the leader's predicted motion to rest (a hold about where
//!   it was last predicted), instead of extrapolating its acceleration and jerk for seconds.
//! - **Rejoining** (fresh news again, estimates not yet caught up): every correction of an
//!   observer is limited in rate, the formation term (8) takes no neighbour and no leader (the
//!   UAV flies its own estimate of the leader, moving at the limited rate), and the adaptive laws
//!   hold, so that neither a jump of the estimates nor the error of the outage reaches the
//!   attitude loop or winds up an estimate.
//! - A UAV that is fresh and settled leaves out of its observers and of (8) every neighbour that
//!   is not: a stale estimate, or the position of a vehicle still catching up, would pull the
//!   settled part of the swarm toward it.

use quadswarm::config::LinkFailsafe;
use quadswarm::messages::{Reference, SharedData};
use serde::{Deserialize, Serialize};

/// What the observers do this tick: as without the failsafe ([`ObserverMode::TRACK`]), or, while
/// cut off or rejoining, each level's consensus correction limited and its predicted motion
/// braked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverMode {
    /// The decay rate (1/s) of each level, the position or yaw first, then each rate: the
    /// position or yaw itself never decays, every rate above it does while cut off.
    pub brake: [f64; 4],
    /// The largest correction of each level, in the same order; `None`: unlimited.
    pub limits: Option<[f64; 4]>,
}

impl ObserverMode {
    pub const TRACK: ObserverMode = ObserverMode {
        brake: [0.0; 4],
        limits: None,
    };

    /// The same mode for an observer whose first level is `skip` derivatives above the
    /// position's (the leader-motion observer's first level is the velocity).
    pub fn from_level(self, skip: usize) -> Self {
        let shift = |x: [f64; 4], past: f64| -> [f64; 4] {
            std::array::from_fn(|k| x.get(k + skip).map_or(past, |&v| v))
        };
        Self {
            brake: shift(self.brake, self.brake[3]),
            limits: self.limits.map(|l| shift(l, f64::MAX)),
        }
    }

    /// `correction`, limited to the level's bound; the flag says it was.
    pub fn limit(&self, level: usize, correction: f64) -> (f64, bool) {
        match self.limits {
            Some(limits) => {
                let l = limits[level];
                let c = correction.clamp(-l, l);
                (c, c != correction)
            }
            None => (correction, false),
        }
    }

    /// Whether the leader's values are approached at a limited rate rather than pinned to.
    pub fn approaches(&self) -> bool {
        self.limits.is_some()
    }

    /// The decay rate of a level.
    pub fn brake_rate(&self, level: usize) -> f64 {
        self.brake[level]
    }
}

/// The slew limit on the commanded acceleration `u_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandSlew {
    /// No failsafe: the command is the law's.
    Off,
    /// The failsafe is on but does not act: the command is the law's, kept as the start of a
    /// limit to come, and a limit still binding goes on until the law's command is reached.
    Track,
    /// The failsafe acts: the command moves toward the law's at most this fast (m/s^3).
    Limit(f64),
}

/// Where a UAV stands with the leader's information this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Standing {
    Fresh,
    CutOff,
    Rejoining,
}

/// One agent's failsafe state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkFailsafeState {
    settings: LinkFailsafe,
    /// `hold_after` in ticks.
    hold_after: u64,
    /// The age (ticks) of this agent's freshest leader information as of the next tick: what its
    /// next message carries. Every agent starts with the mission's reference, fresh.
    next_age: u64,
    /// Cut off at some tick and not yet caught up.
    catching_up: bool,
    standing: Standing,
    /// Ticks since the standing last changed: the brake and the rejoin limits ramp in over
    /// `brake`, so that no rate of an observer, and so no command, steps.
    in_standing: u64,
    /// Ticks of `brake`.
    ramp: u64,
    /// Ticks since the observers last took anything with news fresher than this agent's own:
    /// they brake the predicted motion from the first silent tick, ramped in over `brake`, so
    /// that no silence, however short of `hold_after`, extrapolates a held acceleration and jerk
    /// for long. Fresh news the observers leave out (a neighbour still catching up, to a settled
    /// agent) is silence too: nothing corrects the prediction.
    silent: u64,
    /// Whether this tick brought news fresher than the agent's own.
    news: bool,
}

impl LinkFailsafeState {
    pub fn new(settings: LinkFailsafe, dt: f64) -> Self {
        Self {
            settings,
            hold_after: (settings.hold_after / dt).round() as u64,
            next_age: 0,
            catching_up: false,
            standing: Standing::Fresh,
            in_standing: 0,
            ramp: ((settings.brake / dt).round() as u64).max(1),
            silent: 0,
            news: false,
        }
    }

    /// What this agent's next message carries: its leader age and whether it is catching up.
    pub fn shared(&self) -> (u64, bool) {
        (self.next_age, self.catching_up)
    }

    pub fn standing(&self) -> Standing {
        self.standing
    }

    /// The age at tick `k` of what a message of tick `m.tick` said.
    fn age_of(m: &SharedData, k: u64) -> u64 {
        m.leader_age.saturating_add(k.saturating_sub(m.tick))
    }

    fn is_fresh(&self, age: u64) -> bool {
        age <= self.hold_after
    }

    /// Updates the standing for tick `k` from what the links delivered.
    pub fn update(&mut self, k: u64, leader: Option<&Reference>, neighbours: &[SharedData]) {
        let heard = neighbours.iter().map(|m| Self::age_of(m, k));
        let from_leader = leader.map(|r| k.saturating_sub(r.tick));
        let age = heard
            .chain(from_leader)
            .min()
            .map_or(self.next_age, |a| a.min(self.next_age));
        self.news = age < self.next_age;
        self.next_age = age.saturating_add(1);
        let was = self.standing;
        self.standing = if !self.is_fresh(age) {
            self.catching_up = true;
            Standing::CutOff
        } else if self.catching_up {
            Standing::Rejoining
        } else {
            Standing::Fresh
        };
        self.in_standing = if self.standing == was {
            self.in_standing.saturating_add(1)
        } else {
            1
        };
    }

    /// After [`Self::update`] and [`Self::observed`] of the tick: whether the observers take
    /// anything this tick (the leader's reference, or a neighbour's message). Without fresh news
    /// among it, the tick is silent.
    pub fn heard(&mut self, observers_fed: bool) {
        self.silent = if self.news && observers_fed {
            0
        } else {
            self.silent.saturating_add(1)
        };
    }

    /// After the observers' step: a rejoining agent whose corrections all fit their limits has
    /// caught up.
    pub fn corrections_limited(&mut self, limited: bool) {
        if self.standing == Standing::Rejoining && !limited {
            self.catching_up = false;
        }
    }

    /// The observers' mode this tick.
    pub fn observer_mode(&self) -> ObserverMode {
        let s = &self.settings;
        let ramp = (self.in_standing as f64 / self.ramp as f64).min(1.0);
        let limits = Some(std::array::from_fn(|level| {
            ramp * s.rejoin_limit(level as i32)
        }));
        let braking = |ramp: f64| -> [f64; 4] {
            std::array::from_fn(|level| if level == 0 { 0.0 } else { ramp / s.brake })
        };
        let silence = braking((self.silent as f64 / self.ramp as f64).min(1.0));
        match self.standing {
            Standing::Fresh if self.silent == 0 => ObserverMode::TRACK,
            Standing::Fresh => ObserverMode {
                brake: silence,
                limits: None,
            },
            Standing::CutOff => {
                let cut_off = braking(ramp);
                ObserverMode {
                    brake: std::array::from_fn(|level| cut_off[level].max(silence[level])),
                    limits,
                }
            }
            Standing::Rejoining => ObserverMode {
                brake: silence,
                limits,
            },
        }
    }

    /// What the position loop does with its command this tick.
    pub fn slew(&self) -> CommandSlew {
        match self.standing {
            Standing::Fresh => CommandSlew::Track,
            _ => CommandSlew::Limit(self.settings.slew),
        }
    }

    /// Whether `m` comes from the settled swarm: fresh news, and not catching up itself.
    fn settled(&self, m: &SharedData, k: u64) -> bool {
        self.is_fresh(Self::age_of(m, k)) && m.catching_up == 0
    }

    /// The neighbours' messages of `delivered` whose estimates the observers take this tick,
    /// into `out`. Settled and fresh agents take the settled ones. A rejoining one takes them
    /// too where it hears any, else the fresh ones still catching up (news relayed by those
    /// ahead of it): never a mean of both, which it would settle on and then leave with a jump
    /// when it counts itself caught up. A cut-off agent takes every one, all as stale as it.
    pub fn observed(&self, k: u64, delivered: &[SharedData], out: &mut Vec<SharedData>) {
        out.clear();
        match self.standing {
            Standing::CutOff => out.extend_from_slice(delivered),
            Standing::Fresh => out.extend(delivered.iter().filter(|m| self.settled(m, k))),
            Standing::Rejoining => {
                out.extend(delivered.iter().filter(|m| self.settled(m, k)));
                if out.is_empty() {
                    out.extend(
                        delivered
                            .iter()
                            .filter(|m| self.is_fresh(Self::age_of(m, k))),
                    );
                }
            }
        }
    }

    /// Whether the formation term (8) takes neighbour `m`'s position this tick.
    pub fn relates_to(&self, m: &SharedData, k: u64) -> bool {
        match self.standing {
            Standing::CutOff => true,
            Standing::Rejoining => false,
            Standing::Fresh => self.settled(m, k),
        }
    }

    /// Whether the law's terms of the leader (d_i in (8), the feed-forward of (11)) take the
    /// leader's reference: not while rejoining, when the estimate moves toward it instead.
    pub fn uses_leader(&self) -> bool {
        self.standing != Standing::Rejoining
    }

    /// Whether the adaptive laws hold this tick.
    pub fn holds_adaptation(&self) -> bool {
        self.standing != Standing::Fresh
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LeaderMotionObserver;

    const DT: f64 = 0.001;
    /// The recommended settings with a hold after 1 s (1000 ticks), for round numbers.
    const SETTINGS: LinkFailsafe = LinkFailsafe {
        hold_after: 1.0,
        ..LinkFailsafe::RECOMMENDED
    };

    fn message(tick: u64, leader_age: u64, catching_up: bool) -> SharedData {
        SharedData {
            tick,
            leader_age,
            catching_up: u64::from(catching_up),
            ..Default::default()
        }
    }

    #[test]
    fn silence_ages_the_leaders_news_until_the_agent_counts_itself_cut_off_then_rejoins() {
        let mut fs = LinkFailsafeState::new(SETTINGS, DT);
        // Every agent starts with the mission's reference; after 10 silent ticks its news is 10
        // ticks old, and a neighbour's two ticks from the leader is fresher.
        for k in 0..10 {
            fs.update(k, None, &[]);
        }
        fs.update(10, None, &[message(10, 2, false)]);
        assert_eq!((fs.standing(), fs.shared()), (Standing::Fresh, (3, false)));
        // Nothing for the hold time: still fresh at 1 s, cut off past it.
        for k in 11..=1008 {
            fs.update(k, None, &[]);
        }
        assert_eq!(
            (fs.standing(), fs.shared()),
            (Standing::Fresh, (1001, false))
        );
        fs.update(1009, None, &[]);
        assert_eq!(
            (fs.standing(), fs.shared()),
            (Standing::CutOff, (1002, true))
        );
        // A late message of a cut-off neighbour says nothing fresher.
        fs.update(1011, None, &[message(1000, 2000, true)]);
        assert_eq!(fs.standing(), Standing::CutOff);
        // A settled neighbour returns: rejoining, until the corrections fit their limits
        // with it in view.
        fs.update(1012, None, &[message(1012, 1, false)]);
        assert_eq!(
            (fs.standing(), fs.shared()),
            (Standing::Rejoining, (2, true))
        );
        fs.corrections_limited(true);
        fs.update(1013, None, &[message(1013, 1, false)]);
        assert_eq!(fs.standing(), Standing::Rejoining);
        fs.corrections_limited(false);
        fs.update(
            1014,
            Some(&Reference {
                tick: 1014,
                ..Default::default()
            }),
            &[],
        );
        assert_eq!((fs.standing(), fs.shared()), (Standing::Fresh, (1, false)));
    }

    #[test]
    fn a_rejoining_agent_follows_the_settled_swarm_not_a_mean_with_those_still_catching_up() {
        let mut fs = LinkFailsafeState::new(SETTINGS, DT);
        for k in 0..=1001 {
            fs.update(k, None, &[]);
        }
        assert_eq!(fs.standing(), Standing::CutOff);
        let settled = message(1002, 0, false);
        let behind = message(1002, 5, true);
        let stale = message(1002, 5000, true);
        let mut out = Vec::new();
        fs.observed(1002, &[stale, behind, settled], &mut out);
        assert_eq!(out.len(), 3, "cut off: every neighbour, all as stale as it");
        fs.update(1002, None, &[stale, behind, settled]);
        assert_eq!(fs.standing(), Standing::Rejoining);
        fs.observed(1002, &[stale, behind, settled], &mut out);
        assert_eq!(out, vec![settled]);
        fs.observed(1002, &[stale, behind], &mut out);
        assert_eq!(
            out,
            vec![behind],
            "without a settled one, news relayed from ahead"
        );
        assert!(!fs.relates_to(&settled, 1002) && !fs.uses_leader() && fs.holds_adaptation());
    }

    #[test]
    fn cut_off_the_predicted_motion_brakes_to_rest_within_a_bounded_distance() {
        // A leader on a circle of radius 2 at 1 m/s as last estimated: v, a = v^2 / r, j = v^3 / r^2.
        let mut o = LeaderMotionObserver::<3>::new(400.0);
        o.velocity = [1.0, 0.0, 0.0];
        o.acceleration = [0.0, 0.5, 0.0];
        o.jerk = [-0.25, 0.0, 0.0];
        let s = LinkFailsafe::RECOMMENDED;
        let mode = ObserverMode {
            brake: [0.0, 1.0 / s.brake, 1.0 / s.brake, 1.0 / s.brake],
            limits: None,
        }
        .from_level(1);
        let (mut travelled, mut k) = ([0.0f64; 3], 0);
        while k < 20_000 {
            let (rates, _) = o.estimate_in(mode, None, std::iter::empty(), DT);
            for (x, v) in travelled.iter_mut().zip(o.velocity) {
                *x += DT * v;
            }
            o.euler_step(&rates, DT);
            k += 1;
        }
        // The triple pole at -1/brake: at rest after 20 s, having gone a bounded way, about
        // v brake + a brake^2 + j brake^3 (0.5, 0.125 and -0.03 m here).
        let speed = o.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(speed < 1e-9, "still moving at {speed} m/s");
        assert!(
            (travelled[0] - (0.5 - 0.25 * 0.125)).abs() < 1e-2,
            "{travelled:?}"
        );
        assert!((travelled[1] - 0.5 * 0.25).abs() < 1e-2, "{travelled:?}");
        // Without the brake the same estimate runs away as a cubic.
        let mut free = LeaderMotionObserver::<3>::new(400.0);
        free.velocity = [1.0, 0.0, 0.0];
        free.acceleration = [0.0, 0.5, 0.0];
        free.jerk = [-0.25, 0.0, 0.0];
        for _ in 0..20_000 {
            let rates = free.estimate(None, std::iter::empty(), DT);
            free.euler_step(&rates, DT);
        }
        assert!(free.velocity[0].abs() > 40.0, "{:?}", free.velocity);
    }

    #[test]
    fn rejoining_every_correction_is_limited_and_the_limit_ramps_in() {
        let s = SETTINGS;
        let mut fs = LinkFailsafeState::new(s, DT);
        for k in 0..=1001 {
            fs.update(k, None, &[]);
        }
        let settled = message(1002, 0, false);
        fs.update(1002, None, &[settled]);
        let mode = fs.observer_mode();
        let limits = mode.limits.expect("limited");
        // One tick into the ramp of 500: 1/500 of rejoin_rate / brake^level.
        for (level, l) in limits.iter().enumerate() {
            let full = s.rejoin_rate / s.brake.powi(level as i32);
            assert!((l - full / 500.0).abs() < 1e-12, "level {level}: {l}");
        }
        // A yaw 3 rad behind the settled neighbour's is corrected at no more than the limit.
        let mut yaw = LeaderMotionObserver::<1>::new(400.0);
        let (rates, limited) =
            yaw.estimate_in(mode, None, std::iter::once(([3.0], [0.0], [0.0])), DT);
        assert!(limited);
        assert!((rates.velocity[0] - limits[0]).abs() < 1e-12, "{rates:?}");
    }

    #[test]
    fn a_silence_short_of_the_hold_brakes_the_prediction_from_its_first_tick() {
        let s = LinkFailsafe::RECOMMENDED;
        let mut fs = LinkFailsafeState::new(s, DT);
        for k in 0..10 {
            fs.update(k, None, &[message(k, 1, false)]);
            fs.heard(true);
        }
        assert_eq!(fs.observer_mode(), ObserverMode::TRACK);
        // The estimate of a lemniscate's crossing: its jerk 2.5 m/s^3, held through a silence
        // of 1.9 s, short of the hold at 2 s.
        let mut o = LeaderMotionObserver::<3>::new(400.0);
        o.velocity = [1.8, 0.0, 0.0];
        o.jerk = [0.0, 2.5, 0.0];
        let mut free = o;
        let silence = 1900;
        for k in 10..10 + silence {
            // Fresh news, but only from a neighbour still catching up, which a settled agent's
            // observers leave out: as silent as no message at all.
            if k % 2 == 0 {
                fs.update(k, None, &[]);
            } else {
                let behind = message(k, 1, true);
                fs.update(k, None, &[behind]);
                let mut out = Vec::new();
                fs.observed(k, &[behind], &mut out);
                assert!(out.is_empty());
            }
            fs.heard(false);
            assert_eq!(fs.standing(), Standing::Fresh);
            let mode = fs.observer_mode();
            if k == 10 {
                // One tick in: one tick of the ramp over `brake`.
                let first = 1.0 / (s.brake / DT) / s.brake;
                assert_eq!(mode.brake, [0.0, first, first, first]);
                assert_eq!(mode.limits, None);
            }
            let (rates, _) = o.estimate_in(mode.from_level(1), None, std::iter::empty(), DT);
            o.euler_step(&rates, DT);
            let rates = free.estimate(None, std::iter::empty(), DT);
            free.euler_step(&rates, DT);
        }
        // Held, the jerk alone makes the cross-track velocity j t^2 / 2 = 4.5 m/s; braked, it
        // stays a fraction of that, and the speed along the track decays.
        assert!((free.velocity[1] - 2.5 * 1.9 * 1.9 / 2.0).abs() < 1e-2);
        assert!(o.velocity[1].abs() < 1.0, "{:?}", o.velocity);
        assert!(
            o.velocity[0] < 1.8 && o.velocity[0] > 0.0,
            "{:?}",
            o.velocity
        );
        // News again: tracking as before, at once.
        fs.update(10 + silence, None, &[message(10 + silence, 1, false)]);
        fs.heard(true);
        assert_eq!(fs.observer_mode(), ObserverMode::TRACK);
    }
}
