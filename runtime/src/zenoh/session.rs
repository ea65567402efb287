//! Zenoh sessions as quadswarm opens them.

use std::time::Duration;

use zenoh::Wait;

/// How long a silent link is trusted: a host whose link is cut is declared gone after this
/// (Zenoh's default is 10 s).
pub const LEASE: Duration = Duration::from_millis(2000);

/// Opens a session in `mode` ("peer" or "router"), listening on `listen` and connecting to
/// `connect`, with multicast scouting off (nothing but the named endpoints is contacted).
/// Gossip stays on: through it the hosts of a run, which connect only to the orchestrator,
/// learn of each other. With gossip off (zenoh 1.10) a queryable or subscriber of one host
/// was never seen by another host, even through the orchestrator's router (measured: three
/// network namespaces, 20 s).
pub fn open(mode: &str, listen: &[String], connect: &[String]) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    c.insert_json5("mode", &format!("{mode:?}"))?;
    c.insert_json5("scouting/multicast/enabled", "false")?;
    c.insert_json5("scouting/gossip/enabled", "true")?;
    c.insert_json5("listen/endpoints", &json(listen))?;
    c.insert_json5("connect/endpoints", &json(connect))?;
    // A host that starts after the orchestrator is reached within 20 ms, not 1-4 s.
    c.insert_json5(
        "connect/retry",
        "{period_init_ms: 20, period_max_ms: 200, period_increase_factor: 1.5}",
    )?;
    c.insert_json5("transport/link/tx/lease", &LEASE.as_millis().to_string())?;
    c.insert_json5("transport/link/tx/keep_alive", "4")?;
    // A blocking put towards a host that is gone (its queue full, the link cut) gives up, and
    // closes that link, after a lease too, instead of Zenoh's 5 s: every host then sees the
    // loss within about one lease.
    c.insert_json5(
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        &(LEASE.as_micros()).to_string(),
    )?;
    zenoh::open(c).wait()
}

/// Closes `session` on a thread of its own and returns at once: closing waits for every link
/// to drain, 10 s for a link to a host that is gone (and its timeout is not public API).
pub fn close_in_background(session: &zenoh::Session) {
    let s = session.clone();
    let _ = std::thread::Builder::new()
        .name("zenoh-close".into())
        .spawn(move || {
            let _ = s.close().wait();
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_queryable_declared_after_the_connection_is_reached() {
        let a = open("peer", &["tcp/127.0.0.1:17447".into()], &[]).unwrap();
        let b = open("peer", &[], &["tcp/127.0.0.1:17447".into()]).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let _q = a
            .declare_queryable("t/q")
            .callback(|q| {
                let _ = q.reply(q.key_expr().clone(), "ok").wait();
            })
            .wait()
            .unwrap();
        let mut got = false;
        for i in 0..50 {
            let r = b
                .get("t/q")
                .timeout(Duration::from_millis(200))
                .wait()
                .unwrap();
            if r.recv().is_ok_and(|r| r.result().is_ok()) {
                eprintln!("answered at try {i}");
                got = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(got);
    }
}
