//! Faults a test injects into a run (the hidden `--inject` option), so that every failure
//! mode is exercised: each must be detected, named and cleaned up.
//!
//! The orchestrator takes `KIND:ROLE@TICK` (`kill:agent:3@500`, `stop:plant:2@800`,
//! `nan:plant:4@300`, `leader` for the role) and hands the role process `KIND@TICK`. The
//! process itself carries the fault out at the start of that tick, so the orchestrator
//! detects it exactly as it would a real one.

use std::fmt;
use std::str::FromStr;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// The process kills itself with SIGKILL.
    Kill,
    /// The process stops itself with SIGSTOP (as a debugger or Ctrl-Z would).
    Stop,
    /// The process spins in a loop for ever, never waiting.
    Hang,
    /// The process exits with an error.
    Fail,
    /// A plant's state (or an agent's adaptive estimate) becomes NaN.
    Nan,
}

impl FaultKind {
    const ALL: [(&'static str, FaultKind); 5] = [
        ("kill", FaultKind::Kill),
        ("stop", FaultKind::Stop),
        ("hang", FaultKind::Hang),
        ("fail", FaultKind::Fail),
        ("nan", FaultKind::Nan),
    ];

    fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, k)| *k == self)
            .map_or("?", |(n, _)| n)
    }
}

/// A fault of one process at one tick: `KIND@TICK`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    pub tick: u64,
}

impl Fault {
    /// Whether this is a NaN fault due at tick `k`.
    pub fn nan_at(fault: Option<Fault>, k: u64) -> bool {
        fault.is_some_and(|f| f.kind == FaultKind::Nan && f.tick == k)
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault `{spec}`: {reason}")]
pub struct ParseFaultError {
    spec: String,
    reason: String,
}

impl FromStr for Fault {
    type Err = ParseFaultError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: &str| ParseFaultError {
            spec: s.to_string(),
            reason: reason.to_string(),
        };
        let (kind, tick) = s.split_once('@').ok_or_else(|| err("expected KIND@TICK"))?;
        let kind = FaultKind::ALL
            .iter()
            .find(|(n, _)| *n == kind)
            .map(|(_, k)| *k)
            .ok_or_else(|| err("KIND is one of kill, stop, hang, fail, nan"))?;
        let tick = tick
            .parse()
            .map_err(|_| err("TICK is a non-negative integer"))?;
        Ok(Self { kind, tick })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.kind.name(), self.tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        for s in ["kill@0", "stop@800", "hang@5", "fail@1", "nan@300"] {
            assert_eq!(s.parse::<Fault>().unwrap().to_string(), s);
        }
        for bad in ["kill", "boom@3", "nan@-1", "stop@x"] {
            assert!(bad.parse::<Fault>().is_err(), "{bad}");
        }
    }
}
