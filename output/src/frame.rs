//! One tick of the whole swarm as the orchestrator sees it, whichever runtime produced it.

use quadswarm::links::LinkTracker;
use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference, SharedData};
use quadswarm::safety::Closest;

/// Everything published during tick `k`.
#[derive(Debug, Clone, Copy)]
pub struct SwarmFrame<'a> {
    pub tick: u64,
    pub t: f64,
    pub states: &'a [PlantState],
    pub reference: &'a Reference,
    /// What each agent sent its neighbours (`replay.mcap` records it; nothing else reads it).
    pub shared: &'a [SharedData],
    pub commands: &'a [Command],
    pub telemetry: &'a [ControllerTelemetry],
    /// The closest two envelopes of the tick (`[safety]`).
    pub closest: Closest,
    /// Per UAV, whether its envelope overlaps another's.
    pub overlapping: &'a [bool],
    /// With `[links]`, where the outputs that show them want them: every message followed
    /// through the link models up to this tick (`tracker.state()` is this tick's), once for
    /// all of them.
    pub links: Option<&'a LinkTracker>,
}
