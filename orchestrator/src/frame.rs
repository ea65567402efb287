//! One tick of the whole swarm as the orchestrator sees it, whichever runtime produced it.

use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference};

/// Everything published during tick `k`.
#[derive(Debug, Clone, Copy)]
pub struct SwarmFrame<'a> {
    pub tick: u64,
    pub t: f64,
    pub states: &'a [PlantState],
    pub reference: &'a Reference,
    pub commands: &'a [Command],
    pub telemetry: &'a [ControllerTelemetry],
}
