//! What a quadswarm run leaves and shows, apart from running it: the frames the runtimes
//! produce ([`frame`]) and the verdict drawn from them ([`monitor`]), the recordings
//! (`run.mcap`, [`recording`]; `timeseries.csv`, [`timeseries`]), `summary.json`
//! ([`summary_file`]), the figures ([`plot`], also the bench sweep's and the what-if's) and
//! the live view beside the MCAP writer ([`live`]). Nothing here spawns a process or touches
//! shared memory: the orchestrator runs the swarm and hands each tick's frame to these.

pub mod columns;
pub mod frame;
pub mod kept;
pub mod live;
pub mod monitor;
pub mod plot;
pub mod recording;
pub mod rejoin;
pub mod summary_file;
pub mod timeseries;
