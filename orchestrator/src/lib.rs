//! The orchestrator: the user-facing `quadswarm` CLI. It loads a scenario, runs the swarm
//! (in process, as one thread per role, or as one OS process per role), writes the outputs
//! and gives the verdict.

// What a run leaves and shows lives in its own crate; its modules keep their paths here.
pub use quadswarm_output::{
    columns, frame, kept, live, monitor, plot, recording, summary_file, timeseries,
};

pub mod battery;
pub mod bench;
pub mod cli;
pub mod conductor;
pub mod exit;
pub mod host;
pub mod hosts;
pub mod inproc;
pub mod output;
pub mod processes;
pub mod progress;
pub mod replay;
pub mod report;
pub mod roles;
pub mod runtime;
pub mod stall;
pub mod stdout;
pub mod threads;
