//! Cost of one controller tick, [`Agent::step`], with realistic inputs.
//!
//! A tick of the swarm is compared with what its parts cost: this is the compute part of an
//! agent's tick (the transport part is `quadswarm_runtime::iceoryx::pingpong`). The inputs
//! come from a short closed-loop run of the scenario (plants, agents and the leader stepped
//! together as the in-process runtime does), so the controller works on a flying swarm, not
//! on the initial state; each measured step starts from a clone of the same agent, so every
//! iteration does the same work.
//!
//! `cargo bench -p quadswarm-agent --bench step` (add `-- --quick` for a short run).

use std::hint::black_box;
use std::path::Path;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use quadswarm::Scenario;
use quadswarm::messages::{PlantState, Reference, SharedData};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};
use quadswarm_leader::VirtualLeader;
use quadswarm_plant::QuadrotorPlant;

/// Ticks flown before the snapshot: 0.5 s at dt = 1 ms, long enough for the observers and
/// adaptive estimates to be away from their initial values.
const WARMUP_TICKS: u64 = 500;

/// One agent just before its step at some tick, with exactly that tick's inputs.
struct Snapshot {
    agent: Agent,
    own: PlantState,
    neighbours: Vec<SharedData>,
    leader: Option<Reference>,
}

impl Snapshot {
    fn inputs(&self) -> AgentInputs<'_> {
        AgentInputs {
            own: &self.own,
            neighbours: &self.neighbours,
            leader: self.leader.as_ref(),
            traffic: None,
        }
    }
}

fn load(file: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Flies the whole swarm of `s` for `ticks` ticks (docs/model.md §9.1 order: plants report, the
/// leader publishes, agents share, agents command, plants integrate), then returns every
/// agent with its inputs of the next tick.
fn fly(s: &Scenario, ticks: u64) -> Vec<Snapshot> {
    let n = s.uavs();
    let dt = s.dt();
    let mut plants: Vec<_> = (0..n)
        .map(|i| QuadrotorPlant::from_scenario(s, i))
        .collect();
    let mut agents: Vec<_> = (0..n)
        .map(|i| Agent::new(AgentConfig::from_scenario(s, i)))
        .collect();
    let leader = VirtualLeader::new(s);
    let inputs_of = |agents: &[Agent], states: &[PlantState], tick: u64| {
        let shared: Vec<SharedData> = agents
            .iter()
            .zip(states)
            .map(|(a, st)| a.shared_data(st))
            .collect();
        let reference = leader.reference(tick);
        agents
            .iter()
            .zip(states)
            .map(|(a, st)| {
                let cfg = a.config();
                Snapshot {
                    agent: a.clone(),
                    own: *st,
                    neighbours: cfg.neighbours.iter().map(|&j| shared[j]).collect(),
                    leader: (cfg.d_i > 0.0).then_some(reference),
                }
            })
            .collect::<Vec<_>>()
    };
    for tick in 0..ticks {
        let states: Vec<PlantState> = plants.iter().map(QuadrotorPlant::report).collect();
        let snaps = inputs_of(&agents, &states, tick);
        for ((agent, snap), plant) in agents.iter_mut().zip(&snaps).zip(&mut plants) {
            let out = agent.step(&snap.inputs()).expect("agent step");
            plant.step(&out.command, tick as f64 * dt, dt);
        }
    }
    let states: Vec<PlantState> = plants.iter().map(QuadrotorPlant::report).collect();
    inputs_of(&agents, &states, ticks)
}

/// `agent_step/<scenario>/uav<i>`: one step of UAV `i` (1-based).
fn bench_scenario(c: &mut Criterion, file: &str, name: &str, uavs: &[usize]) {
    let s = load(file);
    let snaps = fly(&s, WARMUP_TICKS);
    let mut group = c.benchmark_group(format!("agent_step/{name}"));
    for &i in uavs {
        let snap = &snaps[i - 1];
        let finite = snap.own.position.iter().all(|x| x.is_finite());
        assert!(
            finite,
            "{name}: UAV {i} left the finite range in the warm-up"
        );
        group.bench_function(format!("uav{i}"), |b| {
            // `_ref`: the clone is dropped outside the timed section.
            b.iter_batched_ref(
                || snap.agent.clone(),
                |agent| {
                    let out = agent.step(black_box(&snap.inputs()));
                    black_box(out.expect("agent step"))
                },
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

fn agent_step(c: &mut Criterion) {
    // UAV 1 sees the leader (d_1 > 0, leader observers on); UAV 2 does not.
    bench_scenario(c, "paper5.toml", "paper5", &[1, 2]);
    // The law as printed (no remedies); it diverges within about a second, so 0.5 s in it is
    // still finite but already working harder.
    bench_scenario(c, "paper5-printed.toml", "paper5-printed", &[1]);
}

criterion_group!(benches, agent_step);
criterion_main!(benches);
