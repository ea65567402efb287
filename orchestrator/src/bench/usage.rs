//! What a process cost: CPU time and context switches, from `/proc` (Linux).

use serde::Serialize;

/// CPU time (s) and context switches of one process so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ProcUsage {
    pub user_s: f64,
    pub system_s: f64,
    /// It gave up the CPU to wait (a blocking wait, a wake-up later).
    pub voluntary_switches: u64,
    /// The scheduler took the CPU from it (preempted, e.g. while spinning).
    pub involuntary_switches: u64,
}

impl ProcUsage {
    /// Of process `pid` (`self` for this one); `None` if it is gone.
    pub fn read(pid: &str) -> Option<Self> {
        let stat = crate::stall::Stat::read(pid)?;
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let count = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|v| v.trim().parse::<u64>().ok())
        };
        Some(Self {
            user_s: stat.user_s,
            system_s: stat.system_s,
            voluntary_switches: count("voluntary_ctxt_switches:")?,
            involuntary_switches: count("nonvoluntary_ctxt_switches:")?,
        })
    }

    /// What was spent between `before` and `self`.
    pub fn since(&self, before: &ProcUsage) -> ProcUsage {
        ProcUsage {
            user_s: self.user_s - before.user_s,
            system_s: self.system_s - before.system_s,
            voluntary_switches: self
                .voluntary_switches
                .saturating_sub(before.voluntary_switches),
            involuntary_switches: self
                .involuntary_switches
                .saturating_sub(before.involuntary_switches),
        }
    }

    pub fn cpu_s(&self) -> f64 {
        self.user_s + self.system_s
    }

    pub fn switches(&self) -> u64 {
        self.voluntary_switches + self.involuntary_switches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_spent_something() {
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let u = ProcUsage::read("self").expect("/proc/self");
        assert!(u.cpu_s() >= 0.0 && u.user_s.is_finite());
        assert!(ProcUsage::read("999999999").is_none());
    }
}
