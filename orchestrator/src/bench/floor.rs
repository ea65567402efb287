//! The transport floor: a ping-pong between this process and a second `quadswarm` process
//! over the swarm's iceoryx2 set-up (`quadswarm_runtime::iceoryx::pingpong`), per wait
//! strategy. One hop is half a round trip; a tick is compared with `processes × hop + math`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::iceoryx::pingpong;
use quadswarm_runtime::latency;
use quadswarm_runtime::transport::WaitStrategy;
use serde::Serialize;

/// Round trips run first and not kept.
const WARMUP: u64 = 2_000;

/// The ping-pong of one wait strategy.
#[derive(Debug, Clone, Serialize)]
pub struct FloorRow {
    pub wait: String,
    pub round_trips: u64,
    pub rtt_p50_us: f64,
    pub rtt_p99_us: f64,
    /// Half the median round trip.
    pub hop_us: f64,
}

/// The strategies the floor is measured with: sleeping, and the bench's own (or spinning, if
/// the bench sleeps).
fn strategies(bench: WaitStrategy) -> Vec<WaitStrategy> {
    let other = match bench {
        WaitStrategy::Block => WaitStrategy::SpinThenBlock {
            spin: std::time::Duration::from_millis(1),
        },
        w => w,
    };
    vec![WaitStrategy::Block, other]
}

/// Measures `rounds` round trips per strategy; the echo side's log goes under `out/logs`.
pub fn measure(out: &Path, rounds: u64, bench: WaitStrategy) -> Result<Vec<FloorRow>> {
    let exe = std::env::current_exe().context("cannot locate the running executable")?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut rows = Vec::new();
    for (i, wait) in strategies(bench).into_iter().enumerate() {
        let ns = RunNamespace::new(format!("{}-pp{i}", std::process::id()))?;
        let owner = ns
            .claim()
            .context("cannot claim the ping-pong's namespace")?;
        let words = [
            exe.display().to_string(),
            "bench-pong".to_string(),
            "--run-id".to_string(),
            ns.run_id().to_string(),
            "--rounds".to_string(),
            (WARMUP + rounds).to_string(),
            "--wait".to_string(),
            wait.to_string(),
        ];
        let mut child = crate::processes::spawn(&words, &logs.join(format!("pong-{i}.log")))?;
        let rtts = pingpong::ping(&ns, rounds, WARMUP, wait);
        let status = child.wait();
        drop(owner);
        let _ = ns.cleanup();
        let rtts = rtts.with_context(|| format!("ping-pong with --wait {wait}"))?;
        if !status.is_ok_and(|s| s.success()) {
            bail!(
                "the ping-pong's echo process failed (see {})",
                logs.display()
            );
        }
        let mut h = latency::histogram();
        for r in &rtts {
            h.saturating_record((r.as_nanos() as u64).max(1));
        }
        let p50 = h.value_at_quantile(0.5) as f64 / 1e3;
        rows.push(FloorRow {
            wait: wait.to_string(),
            round_trips: rtts.len() as u64,
            rtt_p50_us: p50,
            rtt_p99_us: h.value_at_quantile(0.99) as f64 / 1e3,
            hop_us: p50 / 2.0,
        });
    }
    Ok(rows)
}
