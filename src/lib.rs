//! quadswarm's core: the scenario schema and its validation, the communication graph, the
//! known functions of time every process evaluates, the per-tick messages, the wiring of a run
//! (topics, who publishes, reads and wakes whom) and the lockstep bound, and small math helpers
//! of the paper. No IPC and no command line: the role crates build on this alone.

pub mod config;
pub mod deploy;
pub mod fault;
pub mod features;
pub mod generate;
pub mod graph;
pub mod links;
pub mod lockstep;
pub mod math;
pub mod messages;
pub mod safety;
pub mod scenario;
pub mod wiring;

pub use config::{ConfigError, Scenario};
pub use graph::{CommGraph, GraphError};
