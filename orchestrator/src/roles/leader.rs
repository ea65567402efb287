//! The leader: publishes the reference of every tick the orchestrator grants and, with the
//! safety layer, the traffic each vehicle senses (the ground station's picture of where the
//! others are, a tick old).

use anyhow::Result;
use quadswarm::Scenario;
use quadswarm::messages::{PlantState, Reference, Traffic};
use quadswarm::safety::TrafficRadar;
use quadswarm::wiring::{InputGroup, ProcessId, Topic};
use quadswarm_leader::VirtualLeader;
use quadswarm_runtime::lockstep::{Flow, Outbox, RoleLink, RoleStep, TickInlet};
use quadswarm_runtime::transport::Endpoint;

/// quadswarm's virtual leader process (started by `quadswarm run`, or by hand from the
/// command line it prints).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub role: super::RoleArgs,
}

pub struct LeaderRole<E: Endpoint> {
    leader: VirtualLeader,
    reference: Outbox<E, Reference>,
    traffic: Option<TrafficStation<E>>,
}

/// The traffic of every vehicle, built from every plant's state of the tick before.
struct TrafficStation<E: Endpoint> {
    radar: TrafficRadar,
    states: Vec<TickInlet<E, PlantState>>,
    /// This tick's states, per plant, as they arrive.
    got: Vec<Option<PlantState>>,
    out: Vec<Traffic>,
    outboxes: Vec<Outbox<E, Traffic>>,
}

impl<E: Endpoint> LeaderRole<E> {
    pub fn wire(endpoint: &E, scenario: &Scenario) -> Result<Self> {
        let traffic = match TrafficRadar::of(scenario) {
            Some(radar) => {
                let n = scenario.uavs();
                Some(TrafficStation {
                    radar,
                    states: (1..=n)
                        .map(|i| TickInlet::open(endpoint, Topic::state(i)))
                        .collect::<Result<_, _>>()?,
                    got: vec![None; n],
                    out: vec![Traffic::default(); n],
                    outboxes: (1..=n)
                        .map(|i| Outbox::open(endpoint, Topic::traffic(i)))
                        .collect::<Result<_, _>>()?,
                })
            }
            None => None,
        };
        Ok(Self {
            leader: VirtualLeader::new(scenario),
            reference: Outbox::open(endpoint, Topic::reference())?,
            traffic,
        })
    }
}

impl<E: Endpoint> TrafficStation<E> {
    /// Sends the traffic of tick `k`, from the states of `k - 1` (tick 0: as placed);
    /// `false` if the run was stopped while waiting for them.
    fn send(&mut self, link: &mut RoleLink<E>, k: u64) -> Result<bool> {
        if k > 0 {
            let prev = k - 1;
            self.got.iter_mut().for_each(|g| *g = None);
            let got = std::cell::RefCell::new(&mut self.got);
            let inlets = &mut self.states;
            let all = link.wait_for_inputs(
                prev,
                InputGroup::Own,
                || {
                    let missing: Vec<String> = got
                        .borrow()
                        .iter()
                        .enumerate()
                        .filter(|(_, g)| g.is_none())
                        .map(|(i, _)| ProcessId::Plant(i + 1).to_string())
                        .collect();
                    format!("state {prev} from {missing:?}")
                },
                |_| {
                    let mut got = got.borrow_mut();
                    for (slot, inlet) in got.iter_mut().zip(inlets.iter_mut()) {
                        if slot.is_none() {
                            *slot = inlet.take(prev)?;
                        }
                    }
                    Ok(got.iter().all(Option::is_some).then_some(()))
                },
            )?;
            if all.is_none() {
                return Ok(false);
            }
            for (i, s) in self.got.iter().flatten().enumerate() {
                self.radar.track(i, s.position, s.velocity);
            }
        }
        self.radar.picture(k, &mut self.out);
        for (outbox, t) in self.outboxes.iter().zip(&self.out) {
            outbox.send(*t)?;
        }
        Ok(true)
    }
}

impl<E: Endpoint> RoleStep<E> for LeaderRole<E> {
    type Error = anyhow::Error;

    fn tick(&mut self, link: &mut RoleLink<E>, k: u64) -> Result<Flow> {
        self.reference.send(self.leader.reference(k))?;
        tracing::trace!(tick = k, "reference sent");
        if let Some(station) = &mut self.traffic
            && !station.send(link, k)?
        {
            return Ok(Flow::Stopped);
        }
        Ok(Flow::Continue)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    super::run_process(&args.role, ProcessId::Leader)
}
