//! quadswarm's shared library: the scenario schema and its validation, the communication
//! graph, the known functions of time every process evaluates, the per-tick messages, and
//! small math helpers of the paper.

pub mod config;
pub mod fault;
pub mod generate;
pub mod graph;
pub mod lockstep;
pub mod math;
pub mod messages;
pub mod scenario;
pub mod transport;
pub mod wiring;

pub use config::{ConfigError, Scenario};
pub use graph::{CommGraph, GraphError};
