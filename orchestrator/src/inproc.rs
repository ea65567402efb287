//! The whole swarm in one process, tick by tick, in the order the processes use
//! (docs/model.md §9.1): plants report, the leader publishes, agents share, agents command,
//! plants integrate. Each agent reads what the run's wiring gives it, as over a transport.

use anyhow::{Context, Result, bail};
use quadswarm::Scenario;
use quadswarm::fault::{Fault, FaultKind};
use quadswarm::messages::{
    Command, ControllerTelemetry, PlantState, Reference, SharedData, Traffic,
};
use quadswarm::safety::TrafficRadar;
use quadswarm::wiring::{ProcessId, Wiring};
use quadswarm_agent::{Agent, AgentConfig, AgentError, AgentInputs};
use quadswarm_leader::VirtualLeader;
use quadswarm_plant::QuadrotorPlant;
use rayon::prelude::*;

use crate::runtime::{FrameBuffers, SwarmRuntime};

/// The swarm size from which `run --inproc` steps the UAVs on every core unless told
/// otherwise: below it a tick's math (about 1 us per UAV) is too short to share out, since
/// handing half a tick to another core costs a few microseconds (BENCHMARKS.md, "In process
/// on every core").
pub const EVERY_CORE_FROM_UAVS: usize = 24;

/// The cores `run --inproc` uses for `uavs` UAVs when `--cores` is not given.
pub fn default_cores(uavs: usize) -> usize {
    if uavs >= EVERY_CORE_FROM_UAVS {
        std::thread::available_parallelism().map_or(1, usize::from)
    } else {
        1
    }
}

/// Runs `f` with the swarms it ticks stepped on `cores` threads: a pool of that many, with
/// `f` on one of them, so that a tick's parallel steps start without waking a thread from
/// outside the pool. With `cores` 1, `f` runs on this thread and the ticks are serial.
pub fn on_cores<R: Send>(cores: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    if cores <= 1 {
        return Ok(f());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cores)
        .thread_name(|i| format!("inproc-{i}"))
        .build()
        .with_context(|| format!("cannot start {cores} threads for the in-process swarm"))?;
    Ok(pool.install(f))
}

pub struct InProcessSwarm {
    plants: Vec<QuadrotorPlant>,
    agents: Vec<Agent>,
    leader: VirtualLeader,
    dt: f64,
    /// Per agent (0-based), the agents whose shared data it reads (0-based) and whether it
    /// reads the reference, from the wiring.
    inputs: Vec<(Vec<usize>, bool)>,
    /// NaN faults (tests), per UAV: of the plant's state, of the agent's estimates.
    nan_faults: Vec<(Option<Fault>, Option<Fault>)>,
    /// Step the UAVs of a tick in parallel (on the rayon pool the caller runs in, see
    /// [`on_cores`]).
    parallel: bool,
    /// Per agent, its step's error this tick.
    errors: Vec<Option<AgentError>>,
    /// With the safety layer: what each vehicle senses, built from the tick before's states
    /// as the leader's process builds it.
    radar: Option<TrafficRadar>,
    traffic: Vec<Traffic>,
}

/// The state of one UAV's roles at the start of a tick, handed to both phases of the tick.
struct Uav<'a> {
    plant: &'a mut QuadrotorPlant,
    agent: &'a mut Agent,
}

impl InProcessSwarm {
    pub fn new(s: &Scenario) -> Self {
        let n = s.uavs();
        let wiring = Wiring::new(&s.graph);
        let inputs = (1..=n)
            .map(|i| {
                let neighbours = wiring.neighbours(i).map(|j| j - 1).collect();
                (neighbours, wiring.sees_leader(i))
            })
            .collect();
        Self {
            inputs,
            plants: (0..n)
                .map(|i| QuadrotorPlant::from_scenario(s, i))
                .collect(),
            agents: (0..n)
                .map(|i| Agent::new(AgentConfig::from_scenario(s, i)))
                .collect(),
            leader: VirtualLeader::new(s),
            dt: s.dt(),
            nan_faults: vec![(None, None); n],
            parallel: false,
            errors: vec![None; n],
            radar: TrafficRadar::of(s),
            traffic: vec![Traffic::default(); n],
        }
    }

    /// Steps the UAVs of each tick in parallel, on the threads of the rayon pool that
    /// [`tick`](SwarmRuntime::tick) is called in (run it inside [`on_cores`]). The results
    /// are the same bits: each UAV's steps read only the tick's inputs, as in series.
    pub fn in_parallel(mut self, parallel: bool) -> Self {
        self.parallel = parallel;
        self
    }

    /// The agents, UAV `i + 1` at `i` (for tests that look inside them).
    #[cfg(test)]
    pub(crate) fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// With injected faults: only NaN faults mean anything in one process, and they act at
    /// the same tick as in the process runtime.
    pub fn with_faults(s: &Scenario, faults: &[(ProcessId, Fault)]) -> Result<Self> {
        let mut swarm = Self::new(s);
        for &(id, f) in faults {
            let slot = match id {
                ProcessId::Plant(i) if i <= s.uavs() => &mut swarm.nan_faults[i - 1].0,
                ProcessId::Agent(i) if i <= s.uavs() => &mut swarm.nan_faults[i - 1].1,
                _ => bail!("--inject {f} for {id}: no such UAV process in this scenario"),
            };
            if f.kind != FaultKind::Nan {
                bail!("--inject {f} for {id}: only nan faults exist in process");
            }
            *slot = Some(f);
        }
        Ok(swarm)
    }
}

/// The first phase of a tick for one UAV: faults due, the plant's report, the agent's shared
/// data (docs/model.md §9.1: plants report, agents share).
fn report_and_share(
    uav: Uav<'_>,
    faults: (Option<Fault>, Option<Fault>),
    tick: u64,
    state: &mut PlantState,
    shared: &mut SharedData,
) {
    if Fault::nan_at(faults.0, tick) {
        uav.plant.inject_nan();
    }
    if Fault::nan_at(faults.1, tick) {
        uav.agent.inject_nan();
    }
    *state = uav.plant.report();
    *shared = uav.agent.shared_data(state);
}

/// What the second phase of a tick reads, the same for every UAV.
struct TickInputs<'a> {
    shared: &'a [SharedData],
    /// Per UAV, what it senses (only with the safety layer).
    traffic: Option<&'a [Traffic]>,
    reference: &'a Reference,
    t: f64,
    dt: f64,
}

/// The second phase of a tick for one UAV: the agent commands from its own state, its
/// neighbours' shared data and (if it sees the leader) the reference; the plant integrates.
#[allow(clippy::too_many_arguments)]
fn command_and_integrate(
    uav: Uav<'_>,
    (neighbours, sees_leader): &(Vec<usize>, bool),
    tick: &TickInputs<'_>,
    state: &PlantState,
    buf: &mut Vec<SharedData>,
    command: &mut Command,
    telemetry: &mut ControllerTelemetry,
    error: &mut Option<AgentError>,
) {
    buf.clear();
    buf.extend(neighbours.iter().map(|&j| tick.shared[j]));
    let leader = sees_leader.then_some(tick.reference);
    let traffic = tick.traffic.map(|t| &t[state.uav as usize - 1]);
    match uav.agent.step(&AgentInputs {
        own: state,
        neighbours: buf,
        leader,
        traffic,
    }) {
        Ok(o) => {
            *command = o.command;
            *telemetry = o.telemetry;
            *error = None;
        }
        Err(e) => *error = Some(e),
    }
    uav.plant.step(command, tick.t, tick.dt);
}

/// Below this many UAVs a parallel phase is not split further: each piece of work handed to
/// another thread should outweigh the hand-over.
const MIN_UAVS_PER_JOB: usize = 8;

impl SwarmRuntime for InProcessSwarm {
    fn mode(&self) -> &'static str {
        "inproc"
    }

    fn tick(&mut self, tick: u64, out: &mut FrameBuffers) -> Result<()> {
        let n = self.plants.len();
        out.states.resize(n, PlantState::default());
        out.shared.resize(n, SharedData::default());
        out.commands.resize(n, Command::default());
        out.telemetry.resize(n, ControllerTelemetry::default());
        if self.parallel {
            (
                self.plants.par_iter_mut(),
                self.agents.par_iter_mut(),
                self.nan_faults.par_iter(),
                out.states.par_iter_mut(),
                out.shared.par_iter_mut(),
            )
                .into_par_iter()
                .with_min_len(MIN_UAVS_PER_JOB)
                .for_each(|(plant, agent, &f, state, shared)| {
                    report_and_share(Uav { plant, agent }, f, tick, state, shared)
                });
        } else {
            let uavs = self.plants.iter_mut().zip(self.agents.iter_mut());
            for (((plant, agent), &f), (state, shared)) in uavs
                .zip(&self.nan_faults)
                .zip(out.states.iter_mut().zip(out.shared.iter_mut()))
            {
                report_and_share(Uav { plant, agent }, f, tick, state, shared);
            }
        }
        out.reference = self.leader.reference(tick);
        if let Some(radar) = &mut self.radar {
            radar.picture(tick, &mut self.traffic);
            for (i, st) in out.states.iter().enumerate() {
                radar.track(i, st.position, st.velocity);
            }
        }
        let inputs = TickInputs {
            shared: &out.shared,
            traffic: self.radar.is_some().then_some(self.traffic.as_slice()),
            reference: &out.reference,
            t: tick as f64 * self.dt,
            dt: self.dt,
        };
        if self.parallel {
            (
                self.plants.par_iter_mut(),
                self.agents.par_iter_mut(),
                self.inputs.par_iter(),
                out.states.par_iter(),
                out.commands.par_iter_mut(),
                out.telemetry.par_iter_mut(),
                self.errors.par_iter_mut(),
            )
                .into_par_iter()
                .with_min_len(MIN_UAVS_PER_JOB)
                .for_each_init(
                    Vec::new,
                    |buf, (plant, agent, wiring, state, c, tel, e)| {
                        command_and_integrate(
                            Uav { plant, agent },
                            wiring,
                            &inputs,
                            state,
                            buf,
                            c,
                            tel,
                            e,
                        )
                    },
                );
        } else {
            let mut buf = Vec::new();
            let uavs = self.plants.iter_mut().zip(self.agents.iter_mut());
            let per_uav = self.inputs.iter().zip(&out.states).zip(
                out.commands
                    .iter_mut()
                    .zip(out.telemetry.iter_mut())
                    .zip(self.errors.iter_mut()),
            );
            for ((plant, agent), ((wiring, state), ((c, tel), e))) in uavs.zip(per_uav) {
                command_and_integrate(
                    Uav { plant, agent },
                    wiring,
                    &inputs,
                    state,
                    &mut buf,
                    c,
                    tel,
                    e,
                );
            }
        }
        // The first agent's error, whichever thread met it.
        if let Some(e) = self.errors.iter_mut().find_map(Option::take) {
            return Err(e.into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::links::LinkTracker;

    /// What `/links` of run.mcap says each receiver holds (the link tracker's state) is what the agents' own link receivers hold, tick
    /// by tick, on a run whose links delay (randomly), drop, switch and reach only so far.
    #[test]
    fn the_recorded_link_state_is_what_the_agents_received() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5-calm.toml");
        let text = std::fs::read_to_string(&path).expect("paper5-calm");
        let links = "[links]\nseed = 4\ndelay = { min = 0, max = 30 }\ndrop = 0.2\n\
                     range = 6.0\nmissing = \"drop\"\nswitching = { dwell = [0.2, 1.0] }\n\
                     leader = { delay = { min = 5, max = 15 }, drop = 0.3 }\n";
        let text = format!("{text}\n{links}");
        let sets = ["duration=4".to_owned(), "check.settle_time=3".to_owned()];
        let text = quadswarm::config::overrides::apply(&text, &path, &sets).expect("--set");
        let s = Scenario::from_toml(&text, &path).expect("a scenario");
        let mut swarm = InProcessSwarm::new(&s);
        let mut out = FrameBuffers::default();
        let mut tracker = LinkTracker::new(s.link_models().expect("links"), &s.graph);
        let (mut checked, mut down, mut old) = (0, 0, 0);
        for k in 0..s.ticks {
            swarm.tick(k, &mut out).expect("a tick");
            let positions: Vec<[f64; 3]> = out.states.iter().map(|st| st.position).collect();
            let state = tracker.step(k, &positions, out.reference.n).clone();
            for (agent_index, agent) in swarm.agents().iter().enumerate() {
                let rx = agent.link_receiver().expect("a link receiver");
                let (neighbours, leader) = rx.newest_received();
                for (j, newest) in neighbours {
                    let l = tracker
                        .links()
                        .iter()
                        .position(|l| l.to == agent_index && l.from == j)
                        .expect("the link");
                    assert_eq!(
                        state.age[l],
                        newest.map(|n| k - n),
                        "tick {k}: {j} -> {agent_index}"
                    );
                    checked += 1;
                    old += usize::from(state.age[l].is_some_and(|a| a > 30));
                }
                if let Some(l) = tracker
                    .leader_links()
                    .iter()
                    .position(|&i| i == agent_index)
                {
                    assert_eq!(
                        state.leader_age[l],
                        leader.map(|n| k - n),
                        "tick {k}: leader"
                    );
                }
            }
            down += state.up.iter().filter(|u| !**u).count();
        }
        assert!(
            checked > 10_000 && down > 1000 && old > 100,
            "{checked} {down} {old}"
        );
    }
}
