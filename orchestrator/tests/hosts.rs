//! A run across hosts (`run --deploy`, `quadswarm host`): roles on each host over iceoryx2, the
//! topics between hosts over Zenoh through one bridge per host.
//!
//! * On loopback (always): two hosts on 127.0.0.1, byte-identical to the in-process run.
//! * Across network namespaces (`.ci/netns.sh up` made them; CI runs as root), over QUIC with
//!   the certificates `quadswarm keys` writes: paper5 with
//!   its agents on three hosts converges and equals the in-process run byte for byte; a host
//!   killed and a link cut are detected, named and cleaned up on every host. Without the
//!   namespaces these tests say why and pass, unless `QS_NETNS=1` (as `.ci/run` sets) makes
//!   their absence a failure.
#![cfg(feature = "hosts")]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{
    BIN, assert_cleaned_up, leftovers, out_dir, quadswarm, repo, run_id, shortened, text,
};

/// The namespaced tests share the namespaces and their ports: one at a time.
static NETNS: Mutex<()> = Mutex::new(());

const HOSTS: [(&str, &str); 3] = [
    ("ground", "10.77.0.1"),
    ("air1", "10.77.0.2"),
    ("air2", "10.77.0.3"),
];

/// The deployment of the namespaced tests: UAVs 2-3 on air1, 4-5 on air2.
const NETNS_DEPLOY: &str = r#"
[[host]]
name = "ground"

[[host]]
name = "air1"
endpoint = "quic/10.77.0.2:7447"
roles = ["agent:2", "plant:2", "agent:3", "plant:3"]

[[host]]
name = "air2"
endpoint = "quic/10.77.0.3:7447"
roles = ["agent:4", "plant:4", "agent:5", "plant:5"]
"#;

/// True if the namespaces are there; otherwise says why the test does nothing (or fails, with
/// `QS_NETNS=1`).
fn have_netns() -> bool {
    let list = Command::new("ip").args(["netns", "list"]).output();
    let names = list.map(|o| text(&o.stdout)).unwrap_or_default();
    let ok = HOSTS
        .iter()
        .all(|(h, _)| names.contains(&format!("qs-{h}")));
    if !ok {
        let why = "network namespaces qs-ground, qs-air1, qs-air2 are missing: run `sudo bash \
                   .ci/netns.sh up` first (as .ci/run does)";
        assert!(std::env::var("QS_NETNS").as_deref() != Ok("1"), "{why}");
        eprintln!("skipped: {why}");
    }
    ok
}

/// Runs `args` inside namespace `qs-<host>` (or here for `None`).
fn command(ns: Option<&str>, args: &[&str]) -> Command {
    let mut c = match ns {
        Some(h) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", &format!("qs-{h}"), BIN]);
            c
        }
        None => Command::new(BIN),
    };
    c.args(args).current_dir(repo());
    c
}

/// A `quadswarm host --once` serving one run, its log in `dir`; `keys` is the folder of
/// `quadswarm keys` that holds every host's credentials.
fn spawn_host(
    ns: Option<&str>,
    name: &str,
    listen: &str,
    dir: &Path,
    keys: Option<&Path>,
) -> Child {
    std::fs::create_dir_all(dir).expect("mkdir");
    let log = std::fs::File::create(dir.join(format!("host-{name}.log"))).expect("log");
    let d = dir.join(format!("host-{name}"));
    let mut args = vec![
        "host".to_string(),
        "--listen".into(),
        listen.into(),
        "--name".into(),
        name.into(),
        "--once".into(),
        "--dir".into(),
        d.display().to_string(),
    ];
    if let Some(k) = keys {
        args.extend(["--keys".into(), k.join(name).display().to_string()]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    command(ns, &args)
        .stdout(log.try_clone().expect("log"))
        .stderr(log)
        .spawn()
        .expect("quadswarm host starts")
}

fn write_deploy(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let p = dir.join("deploy.toml");
    std::fs::write(&p, text).expect("write");
    p
}

/// `quadswarm keys DEPLOY -o DIR/keys`: the credentials of every host of the deployment.
fn make_keys(dir: &Path, deploy: &Path) -> PathBuf {
    let keys = dir.join("keys");
    let r = quadswarm(&[
        "keys",
        &deploy.display().to_string(),
        "-o",
        &keys.display().to_string(),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    keys
}

/// `quadswarm run CONFIG --deploy DEPLOY --out OUT --quiet` in namespace `ns`, with the
/// first host's credentials of `keys`.
fn deployed(
    ns: Option<&str>,
    config: &Path,
    deploy: &Path,
    out: &Path,
    keys: Option<&Path>,
) -> Command {
    let mut c = command(
        ns,
        &[
            "run",
            &config.display().to_string(),
            "--deploy",
            &deploy.display().to_string(),
            "--out",
            &out.display().to_string(),
            "--quiet",
        ],
    );
    if let Some(k) = keys {
        c.arg("--keys").arg(k.join(HOSTS[0].0));
    }
    c
}

fn run_deployed(
    ns: Option<&str>,
    config: &Path,
    deploy: &Path,
    out: &Path,
    keys: Option<&Path>,
) -> Output {
    deployed(ns, config, deploy, out, keys)
        .output()
        .expect("run")
}

/// `quadswarm host --once` in namespaces qs-air1 and qs-air2, as NETNS_DEPLOY places them,
/// with their credentials in `keys`.
fn spawn_netns_hosts(dir: &Path, keys: &Path) -> Vec<Child> {
    HOSTS[1..]
        .iter()
        .map(|(h, ip)| spawn_host(Some(h), h, &format!("quic/{ip}:7447"), dir, Some(keys)))
        .collect()
}

/// Waits for a host to exit (at most `limit`); its exit status success.
fn wait_host(child: &mut Child, limit: Duration) -> Option<bool> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s.success());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

fn in_process(config: &Path, out: &Path) -> Vec<u8> {
    let r = quadswarm(&[
        "run",
        &config.display().to_string(),
        "--inproc",
        "--replayable",
        "--out",
        &out.display().to_string(),
        "--quiet",
    ]);
    assert!(r.status.code().is_some(), "{}", text(&r.stderr));
    std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv")
}

/// Nothing of run `id` is left on any host: its shared memory, root folders, processes.
fn assert_nothing_left(id: &str) {
    for h in 0..HOSTS.len() {
        let hid = if h == 0 {
            id.to_string()
        } else {
            format!("{id}-h{h}")
        };
        let left = leftovers(&hid);
        assert!(left.is_empty(), "leftovers of {hid}: {left:?}");
        let pg = Command::new("pgrep")
            .args(["-f", "--", &format!("--run-id {hid} ")])
            .output()
            .expect("pgrep");
        assert!(
            pg.stdout.is_empty(),
            "live processes of {hid}: {}",
            text(&pg.stdout)
        );
    }
}

/// Runs `config` with `roles` (a TOML list's items) on a second host `air` on loopback at
/// `port`, the rest on the ground, and asserts that its `timeseries.csv` and its recording for
/// replay equal the in-process run's, that every role replays identically from the recording
/// made across hosts, and that nothing of the run is left.
fn assert_loopback_equals_inproc(dir: &Path, config: &Path, port: u16, roles: &str) {
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let deploy = write_deploy(
        dir,
        &format!(
            "[[host]]\nname = \"ground\"\n\n[[host]]\nname = \"air\"\nendpoint = \"{endpoint}\"\n\
             roles = [{roles}]\n"
        ),
    );
    let mut host = spawn_host(None, "air", &endpoint, dir, None);
    let out = dir.join("deployed");
    let r = deployed(None, config, &deploy, &out, None)
        .arg("--replayable")
        .output()
        .expect("run");
    let host_ok = wait_host(&mut host, Duration::from_secs(20));
    assert!(r.status.code().is_some(), "{}", text(&r.stderr));
    assert_eq!(host_ok, Some(true), "the host's part went well");
    let a = std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv");
    let b = in_process(config, &dir.join("inproc"));
    assert!(
        a == b,
        "{}: the run across two hosts differs from the in-process run",
        config.display()
    );
    let recording = |d: &Path| std::fs::read(d.join("replay.mcap")).expect("replay.mcap");
    assert!(
        recording(&out) == recording(&dir.join("inproc")),
        "{}: the recording across two hosts differs from the in-process one",
        config.display()
    );
    let replayed = quadswarm(&["replay", &out.display().to_string(), "all"]);
    assert_eq!(
        replayed.status.code(),
        Some(0),
        "{}",
        text(&replayed.stderr)
    );
    let lines = text(&replayed.stdout);
    assert!(
        !lines.is_empty() && lines.lines().all(|l| l.contains(": identical from tick 0")),
        "{lines}"
    );
    assert_cleaned_up(&out);
    assert_nothing_left(&run_id(&out));
}

#[test]
fn two_hosts_on_loopback_give_the_in_process_bytes() {
    let dir = out_dir("hosts-loopback");
    let config = shortened("configs/paper5.toml", 3.0, &dir);
    let port = 17_000 + (std::process::id() % 1000) as u16;
    let roles = r#""leader", "agent:1", "plant:1", "agent:4", "plant:4""#;
    assert_loopback_equals_inproc(&dir, &config, port, roles);
}

/// A generated swarm (7 UAVs, a random graph, links that delay, drop and switch) split over
/// two hosts on loopback: its roles, the leader among them, placed without regard to the
/// graph, so that many topics cross. The generated links are made richer: delays drawn per
/// message, a range, an edge of its own, and leader links with a range and switching.
#[test]
fn a_generated_swarm_with_link_models_across_two_hosts_gives_the_in_process_bytes() {
    let dir = out_dir("hosts-generated");
    let generated = common::generated(
        &dir,
        "gen7",
        &[
            "--uavs",
            "7",
            "--graph",
            "random",
            "--seed",
            "11",
            "--delay",
            "8",
            "--drop",
            "0.1",
            "--switching",
            "0.3,1",
        ],
    );
    let config = shortened(&generated.display().to_string(), 2.0, &dir.join("short"));
    let text = std::fs::read_to_string(&config).expect("config");
    let richer = [
        (
            "delay = 8   # ticks: 8.0 ms\n",
            "delay = { min = 0, max = 12 }\nrange = 8.0\n",
        ),
        (
            "leader = { delay = 8, drop = 0.1 }\n",
            "leader = { delay = { min = 2, max = 8 }, drop = 0.1, range = 40.0, \
             switching = { dwell = [0.3, 0.8] } }\n",
        ),
    ]
    .iter()
    .fold(text, |t, (from, to)| {
        assert!(t.contains(from), "the generated [links] lacks {from:?}");
        t.replacen(from, to, 1)
    });
    // The generated [links] is the file's last section: an edge of the graph of its own.
    assert!(richer.contains("edges = [[1, 6], [2, 7], [3, 7], [4, 5], [4, 6], [6, 7]]"));
    let richer = richer + "[[links.edge]]\nbetween = [6, 7]\ndelay = 20\n";
    std::fs::write(&config, richer).expect("write");
    let port = 18_000 + (std::process::id() % 1000) as u16;
    let roles = r#""leader", "agent:2", "plant:3", "agent:3", "agent:6", "plant:6", "plant:7""#;
    assert_loopback_equals_inproc(&dir, &config, port, roles);
}

/// `quadswarm run configs/paper5.toml --deploy <text>`, which must fail: its stderr.
fn refused_deployment(tag: &str, deployment: &str) -> String {
    let dir = out_dir(tag);
    let deploy = write_deploy(&dir, deployment);
    let r = quadswarm(&[
        "run",
        "configs/paper5.toml",
        "--deploy",
        &deploy.display().to_string(),
        "--out",
        &dir.join("o").display().to_string(),
        "--quiet",
    ]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    err
}

#[test]
fn a_deployment_that_does_not_fit_is_refused_naming_file_and_key() {
    let err = refused_deployment(
        "hosts-bad",
        "[[host]]\nname = \"ground\"\n[[host]]\nname = \"air\"\nendpoint = \"tcp/127.0.0.1:1\"\n\
         roles = [\"agent:9\"]\n",
    );
    assert!(
        err.contains("deploy.toml") && err.contains("host[1].roles[0]"),
        "{err}"
    );
    assert!(err.contains("agent:9") || err.contains("agent-9"), "{err}");
}

/// Plain TCP to a network address would let anyone on the network drive the host: refused
/// before any run, naming the key and what to use instead.
#[test]
fn a_plain_tcp_endpoint_beyond_loopback_is_refused_naming_file_and_key() {
    let err = refused_deployment(
        "hosts-tcp",
        "[[host]]\nname = \"ground\"\n[[host]]\nname = \"air\"\nendpoint = \"tcp/192.0.2.10:7447\"\n\
         roles = [\"agent:2\"]\n",
    );
    assert!(
        err.contains("deploy.toml") && err.contains("host[1].endpoint") && err.contains("quic/"),
        "{err}"
    );
}

/// A QUIC endpoint is refused without the credentials it needs, by the orchestrator (naming
/// the file and key) and by a host asked to listen on one, before anything starts.
#[test]
fn a_quic_endpoint_without_credentials_is_refused_by_orchestrator_and_host() {
    let err = refused_deployment(
        "hosts-quic-nokeys",
        "[[host]]\nname = \"ground\"\n[[host]]\nname = \"air\"\nendpoint = \"quic/192.0.2.10:7447\"\n\
         roles = [\"agent:2\"]\n",
    );
    assert!(
        err.contains("deploy.toml") && err.contains("host[1].endpoint") && err.contains("--keys"),
        "{err}"
    );
    let dir = out_dir("hosts-quic-nokeys-host");
    let r = quadswarm(&[
        "host",
        "--listen",
        "quic/127.0.0.1:7999",
        "--name",
        "air",
        "--dir",
        &dir.join("h").display().to_string(),
        "--once",
    ]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("needs credentials") && err.contains("--keys"),
        "{err}"
    );
    assert!(!dir.join("h").exists(), "the refused host made its folder");
}

#[test]
fn a_host_that_is_not_there_is_named_with_its_endpoint() {
    let dir = out_dir("hosts-absent");
    let config = shortened("configs/paper5.toml", 1.0, &dir);
    let deploy = write_deploy(
        &dir,
        "[[host]]\nname = \"ground\"\n[[host]]\nname = \"nobody\"\nendpoint = \"tcp/127.0.0.1:9\"\n\
         roles = [\"agent:2\"]\n",
    );
    let out = dir.join("o");
    let r = run_deployed(None, &config, &deploy, &out, None);
    let err = text(&r.stderr);
    assert_ne!(r.status.code(), Some(0));
    assert!(
        err.contains("`nobody`") && err.contains("tcp/127.0.0.1:9"),
        "{err}"
    );
}

#[test]
fn paper5_across_three_namespaces_converges_and_equals_the_in_process_run() {
    let _one = NETNS.lock().unwrap_or_else(|e| e.into_inner());
    if !have_netns() {
        return;
    }
    let dir = out_dir("hosts-netns");
    let config = repo().join("configs/paper5.toml");
    let deploy = write_deploy(&dir, NETNS_DEPLOY);
    let keys = make_keys(&dir, &deploy);
    let mut hosts = spawn_netns_hosts(&dir, &keys);
    let out = dir.join("deployed");
    let r = run_deployed(Some("ground"), &config, &deploy, &out, Some(&keys));
    for h in &mut hosts {
        assert_eq!(wait_host(h, Duration::from_secs(20)), Some(true));
    }
    assert_eq!(r.status.code(), Some(0), "converged: {}", text(&r.stderr));
    assert!(text(&r.stdout).contains("CONVERGED"), "{}", text(&r.stdout));
    let a = std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv");
    let b = in_process(&config, &dir.join("inproc"));
    assert!(
        a == b,
        "the run across namespaces differs from the in-process run"
    );
    assert_nothing_left(&run_id(&out));
}

/// Starts the namespaced swarm on a 30 s paper5, does `fault` 3 s in, and returns the
/// orchestrator's output and each host's exit.
fn faulty_run(tag: &str, fault: impl FnOnce(&mut [Child])) -> (Output, String, PathBuf) {
    let dir = out_dir(tag);
    let config = shortened("configs/paper5.toml", 30.0, &dir);
    let deploy = write_deploy(&dir, NETNS_DEPLOY);
    let keys = make_keys(&dir, &deploy);
    let mut hosts = spawn_netns_hosts(&dir, &keys);
    let out = dir.join("deployed");
    let run = deployed(Some("ground"), &config, &deploy, &out, Some(&keys))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    std::thread::sleep(Duration::from_secs(3));
    fault(&mut hosts);
    let r = run.wait_with_output().expect("run ends");
    for h in &mut hosts {
        // Each host ends by itself: done, or after seeing the orchestrator go.
        assert!(
            wait_host(h, Duration::from_secs(30)).is_some(),
            "a host hangs"
        );
    }
    let id = run_id(&out);
    (r, id, dir)
}

#[test]
fn a_killed_host_is_named_and_every_host_cleans_up() {
    let _one = NETNS.lock().unwrap_or_else(|e| e.into_inner());
    if !have_netns() {
        return;
    }
    let (r, id, dir) = faulty_run("hosts-kill", |hosts| {
        let _ = hosts[0].kill(); // air1's `quadswarm host`, SIGKILL
    });
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("host `air1` is gone at tick"), "{err}");
    assert!(
        err.contains("agent-2") && err.contains("plant-3"),
        "its roles: {err}"
    );
    // A host killed by SIGKILL cannot clean up; its roles died with it, and the next
    // `quadswarm host` on the machine removes what it left.
    let mut again = spawn_host(
        Some("air1"),
        "air1",
        "quic/10.77.0.2:7447",
        &dir.join("again"),
        Some(&dir.join("keys")),
    );
    std::thread::sleep(Duration::from_secs(1));
    let _ = again.kill();
    let _ = again.wait();
    assert_nothing_left(&id);
}

#[test]
fn a_cut_link_is_named_and_every_host_cleans_up() {
    let _one = NETNS.lock().unwrap_or_else(|e| e.into_inner());
    if !have_netns() {
        return;
    }
    let link = |state: &str| {
        let s = Command::new("ip")
            .args(["link", "set", "qsv-air2", state])
            .status()
            .expect("ip link");
        assert!(s.success());
    };
    let (r, id, _dir) = faulty_run("hosts-cut", |_| link("down"));
    link("up");
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("host `air2` is gone at tick"), "{err}");
    assert!(err.contains("link"), "{err}");
    assert_nothing_left(&id);
}
