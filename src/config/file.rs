use serde::{Deserialize, Serialize};

use super::{
    CheckSection, ConfigError, DeltaSection, DisturbanceSection, FormationSection, Gains,
    GraphSection, InitialSection, LinksSection, OutputSection, Remedies, SafetySection,
    TrajectorySection, Validator, VehicleSection,
};

/// The raw file, as written by the user.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Tick length (s).
    pub dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    pub graph: GraphSection,
    pub formation: FormationSection,
    pub trajectory: TrajectorySection,
    pub gains: Gains,
    pub delta: DeltaSection,
    #[serde(default)]
    pub disturbance: DisturbanceSection,
    pub vehicle: VehicleSection,
    pub initial: InitialSection,
    #[serde(default)]
    pub remedies: Remedies,
    pub check: CheckSection,
    #[serde(default)]
    pub output: OutputSection,
    /// Delays, drops, range and switching of the links (none: every message arrives at its
    /// own tick).
    #[serde(default, skip_serializing_if = "LinksSection::is_inactive")]
    pub links: LinksSection,
    /// The vehicles' collision envelopes and what a run does when two overlap.
    #[serde(default, skip_serializing_if = "SafetySection::is_default")]
    pub safety: SafetySection,
}

fn default_gravity() -> f64 {
    9.8
}

impl ScenarioFile {
    /// The top-level values, then each section in the file's order; the sections that depend
    /// on the swarm size, the tick or the run's length are given it.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.dt))?;
        v.positive(field!(self.duration))?;
        if self.duration < self.dt {
            return Err(v.invalid(field!(self.duration).0, "must be at least one tick (dt)"));
        }
        v.positive(field!(self.gravity))?;
        section!(v, self.graph)?;
        let uavs = self.graph.uavs;
        section!(v, self.formation, uavs)?;
        section!(v, self.disturbance)?;
        section!(v, self.trajectory)?;
        section!(v, self.gains)?;
        section!(v, self.delta)?;
        section!(v, self.vehicle, uavs)?;
        section!(v, self.initial, uavs)?;
        section!(v, self.remedies, self.dt)?;
        section!(v, self.check, self.duration)?;
        section!(v, self.output)?;
        section!(v, self.links, &self.graph)?;
        section!(v, self.safety, uavs)
    }
}
