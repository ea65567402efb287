//! Who holds the swarm when a tick does not complete.
//!
//! In lockstep one stopped process stalls everyone, so "waiting for command/2, command/3,
//! command/4, ..." names the victims, not the culprit. From what the orchestrator has received
//! of tick `k` (it reads every state, shared datum, command, telemetry and the reference) and
//! the graph, each missing message is either explained by another missing message its sender
//! needs, or its sender has every input and still did not send it: that sender is a **root**,
//! the process the swarm waits for, which waits for nobody. The data flow of one tick is
//! acyclic (state -> shared -> command, reference -> shared), so a stalled tick always has a
//! root.

use std::fmt;

use quadswarm::CommGraph;
use quadswarm::wiring::{ProcessId, Topic};

/// What the orchestrator has of tick `k`, per UAV (0-based index).
#[derive(Debug, Clone, Default)]
pub struct TickProgress {
    pub state: Vec<bool>,
    pub shared: Vec<bool>,
    pub command: Vec<bool>,
    pub telemetry: Vec<bool>,
    pub reference: bool,
}

impl TickProgress {
    pub fn new(uavs: usize) -> Self {
        Self {
            state: vec![false; uavs],
            shared: vec![false; uavs],
            command: vec![false; uavs],
            telemetry: vec![false; uavs],
            reference: false,
        }
    }

    pub fn complete(&self) -> bool {
        self.reference
            && [&self.state, &self.shared, &self.command, &self.telemetry]
                .iter()
                .all(|v| v.iter().all(|&x| x))
    }
}

/// A process that has every input of the tick and has not sent its output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Root {
    pub process: ProcessId,
    /// The service it has not sent, e.g. `shared/3`.
    pub missing: String,
}

/// The roots of a stalled tick and who waits on them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StallReport {
    pub roots: Vec<Root>,
    /// Processes with missing outputs that only wait for others.
    pub waiting: Vec<ProcessId>,
}

/// Finds the roots of tick `k` (see the module docs). Tick `k - 1` is complete, so every
/// plant has its command of `k - 1` and every role has its grant for `k`.
pub fn analyse(graph: &CommGraph, p: &TickProgress) -> StallReport {
    let n = graph.len();
    let mut roots = Vec::new();
    let mut waiting = Vec::new();
    if !p.reference {
        roots.push(Root {
            process: ProcessId::Leader,
            missing: Topic::Reference.to_string(),
        });
    }
    for i in 0..n {
        let id = i + 1;
        if !p.state[i] {
            roots.push(Root {
                process: ProcessId::Plant(id),
                missing: Topic::State(id).to_string(),
            });
        }
        let has_own_inputs = p.state[i] && (p.reference || !graph.sees_leader(i));
        let agent = ProcessId::Agent(id);
        if !p.shared[i] {
            if has_own_inputs {
                roots.push(Root {
                    process: agent,
                    missing: Topic::Shared(id).to_string(),
                });
            } else {
                waiting.push(agent);
            }
            continue;
        }
        if !(p.command[i] && p.telemetry[i]) {
            if graph.neighbours(i).iter().all(|&j| p.shared[j]) {
                let service = if p.telemetry[i] {
                    Topic::Command(id).to_string()
                } else {
                    Topic::Telemetry(id).to_string()
                };
                roots.push(Root {
                    process: agent,
                    missing: service,
                });
            } else {
                waiting.push(agent);
            }
        }
    }
    StallReport { roots, waiting }
}

/// What `/proc` says of a process: its scheduler state and CPU time used so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcState {
    pub state: char,
    pub cpu_seconds: f64,
}

/// The fields of `/proc/<pid>/stat` the orchestrator reads (`pid` may be `self`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stat {
    pub state: char,
    pub user_s: f64,
    pub system_s: f64,
}

impl Stat {
    /// `None` if the process is gone.
    pub(crate) fn read(pid: &str) -> Option<Self> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The command name (field 2) is in parentheses and may contain spaces.
        let rest = &stat[stat.rfind(')')? + 2..];
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let state = fields.first()?.chars().next()?;
        // Fields 14 and 15 (utime, stime), counted from field 3 = index 0, in clock ticks.
        let ticks = |i: usize| fields.get(i)?.parse::<f64>().ok();
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
        Some(Self {
            state,
            user_s: ticks(11)? / hz,
            system_s: ticks(12)? / hz,
        })
    }
}

impl ProcState {
    /// Reads `/proc/<pid>/stat`; `None` if the process is gone.
    pub fn read(pid: u32) -> Option<Self> {
        let s = Stat::read(&pid.to_string())?;
        Some(Self {
            state: s.state,
            cpu_seconds: s.user_s + s.system_s,
        })
    }
}

impl ProcState {
    /// Stopped by a signal or a tracer: it will not go on by itself.
    pub fn is_stopped(&self) -> bool {
        matches!(self.state, 'T' | 't')
    }
}

impl fmt::Display for ProcState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.state {
            'T' => "stopped (SIGSTOP, Ctrl-Z or a debugger)",
            't' => "stopped by a tracer (a debugger)",
            'R' => "running, not waiting for input (a busy loop?)",
            'S' => "sleeping",
            'D' => "in uninterruptible sleep",
            'Z' => "a zombie (it exited)",
            _ => "in an unknown state",
        };
        write!(
            f,
            "{what}; /proc state {}, {:.1} s of CPU so far",
            self.state, self.cpu_seconds
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1 - 2 - 3 - 4, only UAV 1 sees the leader.
    fn path4() -> CommGraph {
        CommGraph::new(4, &[[1, 2], [2, 3], [3, 4]], &[1]).unwrap()
    }

    fn everything(n: usize) -> TickProgress {
        TickProgress {
            state: vec![true; n],
            shared: vec![true; n],
            command: vec![true; n],
            telemetry: vec![true; n],
            reference: true,
        }
    }

    #[test]
    fn a_stopped_agent_is_the_root_its_neighbours_wait() {
        // Agent 3 stopped before sending its shared data: agents 2 and 4 cannot finish, and
        // nothing else is missing.
        let mut p = everything(4);
        p.shared[2] = false;
        for i in [1, 2, 3] {
            p.command[i] = false;
            p.telemetry[i] = false;
        }
        let r = analyse(&path4(), &p);
        assert_eq!(
            r.roots,
            vec![Root {
                process: ProcessId::Agent(3),
                missing: "shared/3".into()
            }]
        );
        assert_eq!(r.waiting, vec![ProcessId::Agent(2), ProcessId::Agent(4)]);
    }

    #[test]
    fn a_stopped_plant_is_the_root_of_its_agents_wait() {
        let mut p = everything(4);
        p.state[1] = false;
        p.shared[1] = false;
        for i in [0, 1, 2] {
            p.command[i] = false;
            p.telemetry[i] = false;
        }
        let r = analyse(&path4(), &p);
        assert_eq!(r.roots.len(), 1);
        assert_eq!(r.roots[0].process, ProcessId::Plant(2));
        assert_eq!(
            r.waiting,
            vec![
                ProcessId::Agent(1),
                ProcessId::Agent(2),
                ProcessId::Agent(3)
            ]
        );
    }

    #[test]
    fn the_leader_holds_only_the_agents_that_see_it() {
        let mut p = everything(4);
        p.reference = false;
        p.shared[0] = false;
        p.command[0] = false;
        p.telemetry[0] = false;
        p.command[1] = false;
        p.telemetry[1] = false;
        let r = analyse(&path4(), &p);
        assert_eq!(r.roots[0].process, ProcessId::Leader);
        assert_eq!(r.roots.len(), 1);
        assert_eq!(r.waiting, vec![ProcessId::Agent(1), ProcessId::Agent(2)]);
    }

    #[test]
    fn an_agent_with_all_inputs_but_no_command_is_a_root() {
        let mut p = everything(4);
        p.command[3] = false;
        let r = analyse(&path4(), &p);
        assert_eq!(
            r.roots,
            vec![Root {
                process: ProcessId::Agent(4),
                missing: "command/4".into()
            }]
        );
        assert!(everything(4).complete() && !p.complete());
    }

    /// What /proc says of a sleeping, a stopped and a spinning process.
    #[test]
    fn proc_state_tells_sleeping_stopped_and_busy_apart() {
        use std::process::Command;
        use std::time::Duration;
        let mut sleeper = Command::new("sleep").arg("30").spawn().unwrap();
        let mut spinner = Command::new("sh")
            .args(["-c", "while :; do :; done"])
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let s = ProcState::read(sleeper.id()).unwrap();
        assert_eq!(s.state, 'S');
        assert!(!s.is_stopped());
        // SAFETY: kill with a valid pid of our own child.
        unsafe { libc::kill(sleeper.id() as libc::pid_t, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(100));
        let s = ProcState::read(sleeper.id()).unwrap();
        assert!(s.is_stopped(), "{s}");
        assert!(s.to_string().contains("stopped"));
        let busy = ProcState::read(spinner.id()).unwrap();
        assert_eq!(busy.state, 'R', "{busy}");
        assert!(busy.cpu_seconds > 0.05, "{busy}");
        for c in [&mut sleeper, &mut spinner] {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        assert_eq!(ProcState::read(u32::MAX), None);
    }
}
