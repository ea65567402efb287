//! Integration tests of the iceoryx2 backend of the transport seam (`quadswarm_runtime::iceoryx`).
//!
//! Every test uses its own run id (`<pid>-<tag>`), so tests running in parallel, or a
//! concurrent simulation run, never share a namespace, and every test cleans up through a
//! guard, even when it fails.

mod common;

use common::NsGuard;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use quadswarm::messages::{Command, PlantState};
use quadswarm_runtime::iceoryx::{Endpoint, Inlet, RunNamespace, ServiceSizing};
use quadswarm_runtime::transport::{TransportError, WaitOutcome, WaitStrategy};

/// Longest a healthy test ever waits for one message; a lost wake-up shows up as a panic
/// instead of a hang.
const STALL: Duration = Duration::from_secs(10);

fn sizing() -> ServiceSizing {
    ServiceSizing::for_swarm(1, 2)
}

/// Waits until `cond` holds, panicking after [`STALL`].
fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + STALL;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// Waits on `ep` and drains `inlet` until one sample arrives; asserts that it is the only
/// one queued.
fn recv_one<T: quadswarm::messages::Message>(
    ep: &Endpoint,
    inlet: &Inlet<T>,
    strategy: WaitStrategy,
    what: &str,
) -> T {
    let deadline = Instant::now() + STALL;
    loop {
        if let Some(v) = inlet.try_recv().expect("receive") {
            if let Some(extra) = inlet.try_recv().expect("receive") {
                panic!("{what}: duplicate/extra sample {extra:?} after {v:?}");
            }
            return v;
        }
        let now = Instant::now();
        assert!(now < deadline, "{what}: stalled (lost wake-up?)");
        ep.wait(strategy, deadline - now).expect("wait");
    }
}

/// Lockstep between a "plant" thread and a "controller" thread, each with its own endpoint:
/// the plant sends `PlantState(k)`, the controller answers `Command(k)`, then the plant sends
/// `PlantState(k + 1)`. Returns ticks per second measured on the plant side.
fn ping_pong(tag: &str, strategy: WaitStrategy, ticks: u64) -> f64 {
    let ns = NsGuard::new(tag);
    let (plant_last, rate, ctl_last) = std::thread::scope(|s| {
        let plant = s.spawn(|| {
            let ep = Endpoint::new(&ns, "plant0", sizing()).unwrap();
            let cmd = ep.subscriber::<Command>("cmd/0").unwrap();
            let state = ep.publisher::<PlantState>("state/0", &["ctl0"]).unwrap();
            wait_until("controller's state subscriber", || {
                state.subscriber_count() == 1
            });
            wait_until("controller's cmd publisher", || cmd.publisher_count() == 1);
            let start = Instant::now();
            let mut last = None;
            for k in 0..ticks {
                let n = state
                    .send(PlantState {
                        tick: k,
                        ..Default::default()
                    })
                    .unwrap();
                assert_eq!(n, 1, "state {k} not delivered");
                let c = recv_one(&ep, &cmd, strategy, "plant");
                assert_eq!(c.tick, k, "plant expected command of tick {k}, got {c:?}");
                last = Some(c.tick);
            }
            let rate = ticks as f64 / start.elapsed().as_secs_f64();
            (last, rate)
        });
        let ctl = s.spawn(|| {
            let ep = Endpoint::new(&ns, "ctl0", sizing()).unwrap();
            let state = ep.subscriber::<PlantState>("state/0").unwrap();
            let cmd = ep.publisher::<Command>("cmd/0", &["plant0"]).unwrap();
            let mut last = None;
            for k in 0..ticks {
                let st = recv_one(&ep, &state, strategy, "controller");
                assert_eq!(
                    st.tick, k,
                    "controller expected state of tick {k}, got {st:?}"
                );
                let n = cmd
                    .send(Command {
                        tick: st.tick,
                        uav: 0,
                        ..Default::default()
                    })
                    .unwrap();
                assert_eq!(n, 1, "command {k} not delivered");
                last = Some(st.tick);
            }
            last
        });
        let (p, r) = plant.join().expect("plant thread");
        (p, r, ctl.join().expect("controller thread"))
    });
    assert_eq!(plant_last, Some(ticks - 1));
    assert_eq!(ctl_last, Some(ticks - 1));
    rate
}

#[test]
fn ping_pong_block_10k_ticks() {
    let rate = ping_pong("pp-block", WaitStrategy::Block, 10_000);
    eprintln!("ping-pong, WaitStrategy::Block: {rate:.0} ticks/s");
}

#[test]
fn ping_pong_spin_then_block() {
    let strategy: WaitStrategy = "spin:20us".parse().unwrap();
    let rate = ping_pong("pp-stb", strategy, 2_000);
    eprintln!("ping-pong, WaitStrategy::{strategy}: {rate:.0} ticks/s");
}

#[test]
fn ping_pong_spin() {
    let rate = ping_pong("pp-spin", WaitStrategy::Spin, 2_000);
    eprintln!("ping-pong, WaitStrategy::Spin: {rate:.0} ticks/s");
}

#[test]
fn cleanup_leaves_nothing_behind() {
    let ns = NsGuard::new("clean");
    {
        let a = Endpoint::new(&ns, "a", sizing()).unwrap();
        let b = Endpoint::new(&ns, "b", sizing()).unwrap();
        let out = a.publisher::<Command>("cmd/0", &["b"]).unwrap();
        let inp = b.subscriber::<Command>("cmd/0").unwrap();
        assert_eq!(out.send(Command::default()).unwrap(), 1);
        assert!(b.wait(WaitStrategy::Block, STALL).unwrap() != WaitOutcome::TimedOut);
        assert_eq!(inp.try_recv().unwrap(), Some(Command::default()));
        assert!(ns.is_alive().unwrap());
    }
    assert!(
        !ns.is_alive().unwrap(),
        "no node should be alive after drop"
    );
    let before = ns.leftovers();
    assert!(
        !before.is_empty(),
        "iceoryx2 is expected to leave at least its global_mgmt file and the root directory"
    );
    let report = ns.cleanup().unwrap();
    eprintln!("left after a clean exit: {before:?}; cleanup: {report:?}");
    assert!(report.shm_files >= 1, "{report:?}");
    assert!(report.root_removed);
    assert!(ns.leftovers().is_empty(), "{:?}", ns.leftovers());
    let prefix = format!("qs{}_", ns.run_id());
    let shm: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect();
    assert!(shm.is_empty(), "{shm:?}");
    assert!(!ns.root_path().exists());
    // Idempotent.
    assert_eq!(ns.cleanup().unwrap().files(), 0);
}

#[test]
fn namespaces_are_isolated() {
    let ns_a = NsGuard::new("iso-a");
    let ns_b = NsGuard::new("iso-b");
    // Identical process and service names in both runs, used at the same time.
    let pa = Endpoint::new(&ns_a, "pub", sizing()).unwrap();
    let sa = Endpoint::new(&ns_a, "sub", sizing()).unwrap();
    let pb = Endpoint::new(&ns_b, "pub", sizing()).unwrap();
    let sb = Endpoint::new(&ns_b, "sub", sizing()).unwrap();
    let out_a = pa.publisher::<PlantState>("state/0", &["sub"]).unwrap();
    let out_b = pb.publisher::<PlantState>("state/0", &["sub"]).unwrap();
    let in_a = sa.subscriber::<PlantState>("state/0").unwrap();
    let in_b = sb.subscriber::<PlantState>("state/0").unwrap();
    assert_eq!(out_a.subscriber_count(), 1);
    assert_eq!(out_b.subscriber_count(), 1);
    assert_eq!(in_a.publisher_count(), 1);

    let msg = |uav| PlantState {
        tick: 7,
        uav,
        ..Default::default()
    };
    assert_eq!(out_a.send(msg(1)).unwrap(), 1);
    // b's inbox is not woken by a's send, and b's inlet sees nothing.
    assert_eq!(
        sb.wait(WaitStrategy::Block, Duration::from_millis(50))
            .unwrap(),
        WaitOutcome::TimedOut
    );
    assert_eq!(in_b.try_recv().unwrap(), None);
    assert!(matches!(
        sa.wait(WaitStrategy::Block, STALL).unwrap(),
        WaitOutcome::Woken { .. }
    ));
    assert_eq!(in_a.try_recv().unwrap(), Some(msg(1)));
    assert_eq!(in_a.try_recv().unwrap(), None);

    assert_eq!(out_b.send(msg(2)).unwrap(), 1);
    assert_eq!(
        sa.wait(WaitStrategy::Block, Duration::from_millis(50))
            .unwrap(),
        WaitOutcome::TimedOut
    );
    assert_eq!(in_a.try_recv().unwrap(), None);
    assert_eq!(recv_one(&sb, &in_b, WaitStrategy::Block, "b"), msg(2));
}

#[test]
fn subscriber_count_barrier() {
    let ns = NsGuard::new("barrier");
    let ep = Endpoint::new(&ns, "leader", sizing()).unwrap();
    let out = ep.publisher::<Command>("go", &["peer"]).unwrap();
    assert_eq!(out.subscriber_count(), 0);
    std::thread::scope(|s| {
        let peer = s.spawn(|| {
            std::thread::sleep(Duration::from_millis(50));
            let ep = Endpoint::new(&ns, "peer", sizing()).unwrap();
            let inlet = ep.subscriber::<Command>("go").unwrap();
            assert_eq!(inlet.publisher_count(), 1);
            recv_one(&ep, &inlet, WaitStrategy::Block, "peer")
        });
        wait_until("peer's subscriber", || out.subscriber_count() == 1);
        let go = Command {
            tick: 42,
            ..Default::default()
        };
        // Sent after the barrier, so it is not lost (history is 0).
        assert_eq!(out.send(go).unwrap(), 1);
        assert_eq!(peer.join().unwrap(), go);
    });
}

#[test]
fn thirteen_subscribers_with_swarm_sizing() {
    let ns = NsGuard::new("fan13");
    let sizing = ServiceSizing::for_swarm(12, 2);
    assert!(sizing.max_subscribers >= 13, "{sizing:?}");
    let leader = Endpoint::new(&ns, "leader", sizing).unwrap();
    let names: Vec<String> = (0..13).map(|i| format!("agent{i}")).collect();
    let agents: Vec<Endpoint> = names
        .iter()
        .map(|n| Endpoint::new(&ns, n, sizing).unwrap())
        .collect();
    let inlets: Vec<Inlet<Command>> = agents
        .iter()
        .map(|a| a.subscriber::<Command>("ref").unwrap())
        .collect();
    let wake: Vec<&str> = names.iter().map(String::as_str).collect();
    let out = leader.publisher::<Command>("ref", &wake).unwrap();
    assert_eq!(out.subscriber_count(), 13);
    for k in 0..3 {
        let c = Command {
            tick: k,
            ..Default::default()
        };
        assert_eq!(out.send(c).unwrap(), 13);
        for (a, inlet) in agents.iter().zip(&inlets) {
            assert_eq!(recv_one(a, inlet, WaitStrategy::Block, a.name()), c);
        }
    }
}

#[test]
fn default_like_sizing_rejects_ninth_subscriber() {
    let ns = NsGuard::new("fan8");
    let sizing = ServiceSizing {
        max_subscribers: 8,
        ..ServiceSizing::for_swarm(1, 2)
    };
    let eps: Vec<Endpoint> = (0..9)
        .map(|i| Endpoint::new(&ns, &format!("s{i}"), sizing).unwrap())
        .collect();
    let mut inlets = Vec::new();
    for ep in &eps[..8] {
        inlets.push(ep.subscriber::<Command>("ref").unwrap());
    }
    let err = eps[8].subscriber::<Command>("ref").unwrap_err();
    eprintln!("9th subscriber: {err}");
    assert!(
        matches!(&err, TransportError::Service { process, service, .. }
            if process == "s8" && service == "ref"),
        "{err:?}"
    );
}

#[test]
fn full_buffer_is_an_error() {
    let ns = NsGuard::new("full");
    let sizing = ServiceSizing::for_swarm(1, 1);
    let a = Endpoint::new(&ns, "a", sizing).unwrap();
    let b = Endpoint::new(&ns, "b", sizing).unwrap();
    let out = a.publisher::<Command>("cmd/0", &["b"]).unwrap();
    let inlet = b.subscriber::<Command>("cmd/0").unwrap();
    let c = |tick| Command {
        tick,
        ..Default::default()
    };
    assert_eq!(out.send(c(0)).unwrap(), 1);
    let err = out.send(c(1)).unwrap_err();
    eprintln!("second send into a full buffer: {err}");
    assert!(matches!(err, TransportError::BufferFull { .. }), "{err:?}");
    // Nothing was overwritten: the receiver still gets tick 0, then the next send works.
    assert_eq!(inlet.try_recv().unwrap(), Some(c(0)));
    assert_eq!(inlet.try_recv().unwrap(), None);
    assert_eq!(out.send(c(2)).unwrap(), 1);
    assert_eq!(inlet.try_recv().unwrap(), Some(c(2)));
}

#[test]
fn duplicate_process_name_is_rejected() {
    let ns = NsGuard::new("dup");
    let _a = Endpoint::new(&ns, "plant0", sizing()).unwrap();
    let err = Endpoint::new(&ns, "plant0", sizing()).unwrap_err();
    eprintln!("duplicate process name: {err}");
    assert!(
        matches!(&err, TransportError::Service { service, .. } if service == "wake/plant0"),
        "{err:?}"
    );
}

#[test]
fn wait_timeouts() {
    let ns = NsGuard::new("timeout");
    let ep = Endpoint::new(&ns, "p", sizing()).unwrap();
    for strategy in [
        WaitStrategy::Block,
        WaitStrategy::SpinThenBlock {
            spin: Duration::from_micros(50),
        },
    ] {
        let t = Instant::now();
        assert_eq!(
            ep.wait(strategy, Duration::from_millis(20)).unwrap(),
            WaitOutcome::TimedOut
        );
        assert!(t.elapsed() >= Duration::from_millis(20));
        // A zero timeout must not block (SO_RCVTIMEO = 0 would mean "for ever").
        let t = Instant::now();
        assert_eq!(
            ep.wait(strategy, Duration::ZERO).unwrap(),
            WaitOutcome::TimedOut
        );
        assert!(t.elapsed() < Duration::from_secs(1));
        // Sub-microsecond timeouts too.
        assert_eq!(
            ep.wait(strategy, Duration::from_nanos(10)).unwrap(),
            WaitOutcome::TimedOut
        );
    }
    assert_eq!(
        ep.wait(WaitStrategy::Spin, Duration::from_secs(3600))
            .unwrap(),
        WaitOutcome::Polled
    );
}

#[test]
fn wait_strategy_parse_and_display() {
    let cases = [
        ("auto", WaitStrategy::Auto),
        ("block", WaitStrategy::Block),
        ("spin", WaitStrategy::Spin),
        (
            "spin:20us",
            WaitStrategy::SpinThenBlock {
                spin: Duration::from_micros(20),
            },
        ),
        (
            "spin:3ms",
            WaitStrategy::SpinThenBlock {
                spin: Duration::from_millis(3),
            },
        ),
        (
            "spin:1500ns",
            WaitStrategy::SpinThenBlock {
                spin: Duration::from_nanos(1500),
            },
        ),
        (
            "spin:2s",
            WaitStrategy::SpinThenBlock {
                spin: Duration::from_secs(2),
            },
        ),
    ];
    for (text, strategy) in cases {
        assert_eq!(text.parse::<WaitStrategy>().unwrap(), strategy);
        assert_eq!(strategy.to_string(), text);
    }
    assert_eq!(
        "spin:20µs".parse::<WaitStrategy>().unwrap(),
        WaitStrategy::SpinThenBlock {
            spin: Duration::from_micros(20)
        }
    );
    for bad in ["", "blocking", "spin:", "spin:20", "spin:us", "spin:5min"] {
        assert!(bad.parse::<WaitStrategy>().is_err(), "{bad:?}");
    }
}

#[test]
fn run_id_validation() {
    assert!(RunNamespace::new("ok-123").is_ok());
    assert!(RunNamespace::new("a".repeat(quadswarm_runtime::iceoryx::MAX_RUN_ID_LEN)).is_ok());
    for bad in [
        String::new(),
        "a".repeat(quadswarm_runtime::iceoryx::MAX_RUN_ID_LEN + 1),
        "a_b".into(),
        "a/b".into(),
        "a b".into(),
    ] {
        assert!(
            matches!(
                RunNamespace::new(bad.clone()),
                Err(TransportError::InvalidRunId { .. })
            ),
            "{bad:?}"
        );
    }
    let ns = RunNamespace::new("x1").unwrap();
    assert_eq!(ns.prefix(), "qsx1_");
    assert_eq!(ns.root_path().to_str(), Some("/dev/shm/quadswarm/x1/"));
}

/// Run id of the helper process of [`sigterm_kills_a_blocked_wait`].
const CHILD_ENV: &str = "QUADSWARM_TRANSPORT_SIGTERM_CHILD";

/// Not a test: the process that [`sigterm_kills_a_blocked_wait`] starts and kills.
#[test]
#[ignore = "helper process of sigterm_kills_a_blocked_wait"]
fn sigterm_child() {
    let Ok(run_id) = std::env::var(CHILD_ENV) else {
        return;
    };
    let ns = RunNamespace::new(run_id).unwrap();
    let ep = Endpoint::new(&ns, "child", sizing()).unwrap();
    let _inlet = ep.subscriber::<Command>("cmd/0").unwrap();
    println!("READY");
    std::io::stdout().flush().unwrap();
    loop {
        // If SIGTERM were caught instead of killing us, this would return `Interrupted` and
        // the unwrap would make the process exit with code 101, not by the signal.
        ep.wait(WaitStrategy::Block, Duration::MAX).unwrap();
    }
}

/// Starts [`sigterm_child`] in namespace `ns` and waits until its endpoint exists.
fn start_child(ns: &RunNamespace) -> std::process::Child {
    let mut child = Process::new(std::env::current_exe().unwrap())
        .args(["sigterm_child", "--exact", "--ignored", "--nocapture"])
        .env(CHILD_ENV, ns.run_id())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let ready = lines.any(|l| l.is_ok_and(|l| l.contains("READY")));
    assert!(ready, "child never became ready");
    child
}

#[test]
fn sigterm_kills_a_blocked_wait() {
    use std::os::unix::process::ExitStatusExt;

    let ns = NsGuard::new("sigterm");
    let mut child = start_child(&ns);
    assert!(ns.is_alive().unwrap());
    // Let the child reach the blocking wait.
    std::thread::sleep(Duration::from_millis(200));
    let status = Process::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let deadline = Instant::now() + STALL;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("child survived SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(status.signal(), Some(15), "{status:?}");
    // The killed process left its resources behind; the namespace sees it as dead and
    // cleanup removes everything.
    assert!(!ns.is_alive().unwrap());
    assert!(!ns.leftovers().is_empty());
    let report = ns.cleanup().unwrap();
    eprintln!("after SIGTERM: {report:?}");
    assert!(ns.leftovers().is_empty(), "{:?}", ns.leftovers());
}

/// A process killed with SIGKILL and started again under the same name takes its dead
/// predecessor's inbox and ports (each inbox has one listener: without the dead process's
/// removal the second start would be refused).
#[test]
fn a_process_killed_and_started_again_takes_its_place() {
    let ns = NsGuard::new("restart");
    let mut child = start_child(&ns);
    child.kill().unwrap();
    child.wait().unwrap();
    let again = Endpoint::new(&ns, "child", sizing()).expect("the restarted process's endpoint");
    let inlet = again
        .subscriber::<Command>("cmd/0")
        .expect("the restarted process's subscriber");
    let sender = Endpoint::new(&ns, "sender", sizing()).unwrap();
    let outlet = sender.publisher::<Command>("cmd/0", &["child"]).unwrap();
    wait_until("the subscriber", || outlet.subscriber_count() == 1);
    let cmd = Command {
        tick: 7,
        ..Default::default()
    };
    outlet.send(cmd).unwrap();
    let got = recv_one(
        &again,
        &inlet,
        WaitStrategy::Block,
        "command to the restarted process",
    );
    assert_eq!(got.tick, 7);
}
