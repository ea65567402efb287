//! The agent process of one UAV: its distributed controller, fed over shared memory.

use std::cell::RefCell;

use anyhow::{Context, Result};
use quadswarm::lockstep::{self, ProcessId, RoleLink, TickInlet};
use quadswarm::messages::SharedData;
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};

/// The command line of quadswarm's controller process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = lockstep::UavRoleArgs;

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = args.load()?;
    let i = args.id;
    let name = lockstep::agent_name(i);
    let _span = tracing::info_span!("agent", id = i).entered();
    let mut link = RoleLink::new(&args.role, ProcessId::Agent(i), &scenario.graph)
        .with_context(|| format!("{name}: connecting"))?;
    let cfg = AgentConfig::from_scenario(&scenario, i - 1);
    let wiring = Wiring::new(&scenario.graph);
    let ep = &link.endpoint;
    // Only the subscriptions the graph allows: own plant, neighbours, leader iff d_i > 0.
    let mut state = lockstep::inlet(ep, Topic::State(i), &name)?;
    let mut reference = if cfg.d_i > 0.0 {
        Some(lockstep::inlet(ep, Topic::Reference, &name)?)
    } else {
        None
    };
    let mut neighbours: Vec<TickInlet<SharedData>> = cfg
        .neighbours
        .iter()
        .map(|&j| lockstep::inlet(ep, Topic::Shared(j + 1), &name))
        .collect::<Result<_, _>>()?;
    let neighbour_names: Vec<String> = cfg
        .neighbours
        .iter()
        .map(|&j| lockstep::agent_name(j + 1))
        .collect();
    let shared = lockstep::outlet(ep, &wiring, Topic::Shared(i))?;
    let plant = lockstep::plant_name(i);
    let command = lockstep::outlet(ep, &wiring, Topic::Command(i))?;
    let telemetry = lockstep::outlet(ep, &wiring, Topic::Telemetry(i))?;
    link.announce_ready()?;

    let mut agent = Agent::new(cfg);
    // Shared by the poll (fills it) and the watchdog message (names who is missing).
    let got: RefCell<Vec<Option<SharedData>>> = RefCell::new(vec![None; neighbours.len()]);
    let stopped = || {
        tracing::info!("stopped by the orchestrator");
        Ok(())
    };
    for k in 0..scenario.ticks {
        let _tick = tracing::debug_span!("tick", k).entered();
        // The lockstep bound (quadswarm::lockstep): never more than WINDOW ahead.
        if !link.begin_tick(k)? {
            return stopped();
        }
        if link.nan_at(k) {
            agent.inject_nan();
        }
        let Some(own) = link.wait_for(|| format!("state {k} from {plant}"), |_| state.take(k))?
        else {
            return stopped();
        };
        let leader = match reference.as_mut() {
            Some(r) => match link.wait_for(|| format!("reference {k}"), |_| r.take(k))? {
                Some(x) => Some(x),
                None => return stopped(),
            },
            None => None,
        };
        shared.send(agent.shared_data(&own))?;
        got.borrow_mut().iter_mut().for_each(|g| *g = None);
        let all = link.wait_for(
            || {
                let got = got.borrow();
                let missing: Vec<&str> = got
                    .iter()
                    .zip(&neighbour_names)
                    .filter(|(g, _)| g.is_none())
                    .map(|(_, n)| n.as_str())
                    .collect();
                format!("shared data {k} from {missing:?}")
            },
            |_| {
                let mut got = got.borrow_mut();
                for (slot, inlet) in got.iter_mut().zip(neighbours.iter_mut()) {
                    if slot.is_none() {
                        *slot = inlet.take(k)?;
                    }
                }
                Ok(got.iter().copied().collect::<Option<Vec<SharedData>>>())
            },
        )?;
        let Some(all) = all else {
            return stopped();
        };
        let out = agent.step(&AgentInputs {
            own: &own,
            neighbours: &all,
            leader: leader.as_ref(),
        })?;
        telemetry.send(out.telemetry)?;
        command.send(out.command)?;
    }
    tracing::info!(ticks = scenario.ticks, "done");
    Ok(())
}
