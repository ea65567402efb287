//! The orchestrator: the user-facing `quadswarm` CLI. It loads a scenario, runs the swarm
//! (in process, as one thread per role, or as one OS process per role), writes the outputs
//! and gives the verdict.

pub mod battery;
pub mod bench;
pub mod cli;
pub mod columns;
pub mod conductor;
pub mod exit;
pub mod frame;
pub mod host;
pub mod hosts;
pub mod inproc;
pub mod kept;
pub mod live;
pub mod monitor;
pub mod output;
pub mod plot;
pub mod processes;
pub mod progress;
pub mod recording;
pub mod replay;
pub mod report;
pub mod roles;
pub mod runtime;
pub mod stall;
pub mod stdout;
pub mod summary_file;
pub mod threads;
