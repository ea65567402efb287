//! The plant process of one UAV: integrates its vehicle with the commands of its agent.

use anyhow::{Context, Result};
use quadswarm::lockstep::{self, ProcessId, RoleLink};
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_plant::QuadrotorPlant;

/// The command line of quadswarm's vehicle process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = lockstep::UavRoleArgs;

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = args.load()?;
    let i = args.id;
    let name = lockstep::plant_name(i);
    let _span = tracing::info_span!("plant", id = i).entered();
    let mut link = RoleLink::new(&args.role, ProcessId::Plant(i), &scenario.graph)
        .with_context(|| format!("{name}: connecting"))?;
    let agent = lockstep::agent_name(i);
    let wiring = Wiring::new(&scenario.graph);
    let state = lockstep::outlet(&link.endpoint, &wiring, Topic::State(i))?;
    let mut command = lockstep::inlet(&link.endpoint, Topic::Command(i), &name)?;
    link.announce_ready()?;
    let mut plant = QuadrotorPlant::from_scenario(&scenario, i - 1);
    if !link.wait_for_grant(0)? {
        return Ok(());
    }
    if link.nan_at(0) {
        plant.inject_nan();
    }
    state.send(plant.report())?;
    for k in 0..scenario.ticks {
        let _tick = tracing::debug_span!("tick", k).entered();
        if !link.begin_tick(k)? {
            tracing::info!(tick = k, "stopped by the orchestrator");
            return Ok(());
        }
        let Some(cmd) =
            link.wait_for(|| format!("command {k} from {agent}"), |_| command.take(k))?
        else {
            tracing::info!(tick = k, "stopped by the orchestrator");
            return Ok(());
        };
        plant.step(&cmd, scenario.time(k), scenario.dt());
        if link.nan_at(k + 1) {
            plant.inject_nan();
        }
        if k + 1 < scenario.ticks {
            state.send(plant.report())?;
        }
    }
    tracing::info!(ticks = scenario.ticks, "done");
    Ok(())
}
