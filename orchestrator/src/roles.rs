//! The role processes of a run over processes: each wires its role's pure logic
//! (`quadswarm_agent`, `quadswarm_plant`, `quadswarm_leader`) to the lockstep protocol. The
//! single `quadswarm` binary runs them as its `agent`, `plant` and `leader` subcommands.

pub mod agent;
pub mod leader;
pub mod plant;
