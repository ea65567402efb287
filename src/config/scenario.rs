use std::path::{Path, PathBuf};

use super::{ConfigError, ScenarioFile, Validator, VehicleParams};
use crate::graph::CommGraph;

/// A validated scenario: the file's content plus what is derived from it.
///
/// The derived fields are computed once, by [`Scenario::from_spec`], and none merely repeats a
/// value of `spec`: a value written in the file is read from `spec` (or an accessor such as
/// [`Scenario::dt`]). They stay public fields rather than accessors because every role, the
/// orchestrator and the tests read them as such. To change `spec`, build a new scenario from
/// it with [`Scenario::from_spec`], which validates it and derives these again.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file the scenario came from, for messages.
    pub file: PathBuf,
    pub spec: ScenarioFile,
    /// The communication graph of `spec.graph` (Laplacian, leader links), Lemma 1 checked.
    pub graph: CommGraph,
    /// Vehicle parameters per UAV (index `i - 1`), overrides applied.
    pub vehicles: Vec<VehicleParams>,
    /// Ticks in the run: `duration / dt`, rounded.
    pub ticks: u64,
    /// Collision envelope radii `[x, y, z]` (m) per UAV (index `i - 1`), from `[safety]`.
    pub envelopes: Vec<[f64; 3]>,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parses and validates scenario text; `file` is only used to name it in errors.
    pub fn from_toml(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let spec: ScenarioFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::from_spec(spec, file)
    }

    /// Validates `spec` whole, then derives the graph and the vehicles, which are checked in
    /// turn (a disconnected graph, an override that makes a vehicle unphysical).
    pub fn from_spec(spec: ScenarioFile, file: &Path) -> Result<Self, ConfigError> {
        let v = Validator::new(file);
        spec.validate(&v)?;
        let (key, graph) = field!(spec.graph);
        let graph = graph
            .comm_graph(&v.at(key))?
            .with_traffic(spec.remedies.safety_filter.is_some());
        let (key, vehicle) = field!(spec.vehicle);
        let vehicles = vehicle.resolve(&v.at(key), spec.graph.uavs)?;
        let ticks = (spec.duration / spec.dt).round() as u64;
        let envelopes: Vec<[f64; 3]> = vehicles
            .iter()
            .enumerate()
            .map(|(i, p)| spec.safety.radii_of(i + 1, p))
            .collect();
        let slots =
            crate::scenario::clearance::closest_slots(&spec.formation, &envelopes, spec.duration);
        if let Some(c) = slots.filter(|c| c.separation < 1.0) {
            return Err(v.invalid(
                field!(spec.formation).0,
                format!(
                    "the slots of UAVs {} and {} overlap: their collision envelopes \
                     (`[safety]`) come to {:.2} of the distance at which they touch (t = \
                     {:.1} s); no swarm can fly this formation without a collision",
                    c.pair[0], c.pair[1], c.separation, c.at
                ),
            ));
        }
        Ok(Self {
            file: file.to_path_buf(),
            spec,
            graph,
            vehicles,
            ticks,
            envelopes,
        })
    }

    /// The swarm size `N` (`spec.graph.uavs`, which the graph was built with).
    pub fn uavs(&self) -> usize {
        self.graph.len()
    }

    /// The tick length (s), `spec.dt`.
    pub fn dt(&self) -> f64 {
        self.spec.dt
    }

    /// Time of tick `k`.
    pub fn time(&self, tick: u64) -> f64 {
        tick as f64 * self.spec.dt
    }

    /// The link models of `[links]`; `None` when the section changes nothing.
    pub fn link_models(&self) -> Option<crate::links::LinkModels> {
        crate::links::LinkModels::new(
            &self.spec.links,
            &self.spec.graph.edges,
            &self.spec.graph.leader,
            self.spec.dt,
            self.ticks,
        )
    }
}
