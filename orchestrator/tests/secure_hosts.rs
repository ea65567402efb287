//! Only a deployment's own orchestrator drives its hosts: tried with an independent client,
//! Zenoh's Python API (`eclipse-zenoh` 1.10.2, in a venv under `target/tmp/` that the test
//! makes; `tests/zenoh_intruder.py`), not quadswarm's client code.
//!
//! A `quadswarm host` on QUIC with its certificates is sent, by sessions of its own: nothing
//! on plain TCP, no certificate, another authority's, a fellow host's certificate (which may
//! carry a run's topics but not hand out jobs), and, with the orchestrator's own certificate,
//! crafted jobs (run ids with `..`, `/`, absolute, 10 kB; malformed JSON; a job for another
//! host; a huge scenario; a bad wait strategy). Each is refused, nothing is written, no
//! process starts, the host stays up, and a real run afterwards converges and equals the
//! in-process run; subscribers without the credentials read nothing of it.
//!
//! Without python3 the client's checks are skipped with the reason, unless `QS_PYTHON=1`
//! (as `.ci/run` sets) makes that a failure.
#![cfg(feature = "hosts")]

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{BIN, assert_cleaned_up, out_dir, quadswarm, repo, run_id, shortened, text};
use serde_json::Value;

/// A Python with `eclipse-zenoh`, or why there is none.
fn python() -> Result<&'static Path, &'static str> {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    common::python_or_skip(PYTHON.get_or_init(|| {
        common::python_with(
            "python-zenoh",
            &["eclipse-zenoh==1.10.2"],
            "import zenoh; zenoh.Config",
        )
    }))
}

/// Runs the independent client with `args`; its one JSON line.
fn intruder(python: &Path, args: &[&str]) -> Value {
    let o = Command::new(python)
        .arg(repo().join("orchestrator/tests/zenoh_intruder.py"))
        .args(args)
        .output()
        .expect("python runs");
    let out = text(&o.stdout);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| {
        panic!(
            "the client's answer {out:?} is not JSON ({e}); stderr: {}",
            text(&o.stderr)
        )
    })
}

/// The `quadswarm host` under attack, killed (and its log kept) when the test ends.
struct Host {
    child: Child,
    log: PathBuf,
}

impl Host {
    fn start(listen: &str, keys: &Path, dir: &Path) -> Self {
        let log = dir.join("host.log");
        let file = std::fs::File::create(&log).expect("log");
        let child = Command::new(BIN)
            .args(["host", "--listen", listen, "--name", "air1", "--keys"])
            .arg(keys)
            .arg("--dir")
            .arg(dir.join("host"))
            .env("RUST_LOG", "info")
            .stdout(file.try_clone().expect("log"))
            .stderr(file)
            .spawn()
            .expect("quadswarm host starts");
        let host = Self { child, log };
        let start = Instant::now();
        while !host.log_text().contains("listening on") {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "{}",
                host.log_text()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        host
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `quadswarm keys DEPLOY -o OUT`.
fn keys(deploy: &Path, out: &Path) {
    let r = quadswarm(&[
        "keys",
        &deploy.display().to_string(),
        "-o",
        &out.display().to_string(),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
}

/// Processes the host started for air1 (their command lines name `--host air1`).
fn role_processes() -> String {
    let pg = Command::new("pgrep")
        .args(["-af", "--", "--host air1"])
        .output()
        .expect("pgrep");
    text(&pg.stdout)
}

#[test]
fn a_host_refuses_everyone_but_its_orchestrator_then_flies_a_real_run() {
    let python = match python() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped: the independent client's checks: {why}");
            return;
        }
    };
    let dir = out_dir("secure-hosts");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let port = 19_000 + (std::process::id() % 1000) as u16;
    let endpoint = format!("quic/127.0.0.1:{port}");
    // The credentials name air2 too: a fellow host's certificate of the same authority.
    let deploy = dir.join("deploy.toml");
    std::fs::write(
        &deploy,
        format!(
            "[[host]]\nname = \"ground\"\n\n[[host]]\nname = \"air1\"\nendpoint = \"{endpoint}\"\n\
             roles = [\"agent:2\", \"plant:2\", \"agent:3\", \"plant:3\"]\n\n[[host]]\n\
             name = \"air2\"\nendpoint = \"quic/127.0.0.1:{}\"\n",
            port + 1
        ),
    )
    .expect("write");
    let (ours, theirs) = (dir.join("keys"), dir.join("other-authority"));
    keys(&deploy, &ours);
    keys(&deploy, &theirs);
    // Trusts the host's authority but presents no certificate of its own.
    let anonymous = dir.join("anonymous");
    std::fs::create_dir_all(&anonymous).expect("mkdir");
    std::fs::copy(ours.join("ca.crt"), anonymous.join("ca.crt")).expect("copy");

    let mut host = Host::start(&endpoint, &ours.join("air1"), &dir);
    let arg = |p: &Path| p.display().to_string();

    // Refused at the link: no session at all.
    let tcp = format!("tcp/127.0.0.1:{port}");
    let refused_links = [
        ("plain TCP", vec![tcp.clone()]),
        ("QUIC without credentials", vec![endpoint.clone()]),
        (
            "QUIC without a certificate",
            vec![endpoint.clone(), "--keys".into(), arg(&anonymous)],
        ),
        (
            "another authority's orchestrator certificate",
            vec![
                endpoint.clone(),
                "--keys".into(),
                arg(&theirs.join("ground")),
            ],
        ),
    ];
    for (what, args) in &refused_links {
        let mut a = vec!["job".to_string()];
        a.extend(args.iter().take(1).cloned());
        a.extend(["air1".into(), "traversal".into()]);
        a.extend(args.iter().skip(1).cloned());
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let v = intruder(python, &a);
        assert_eq!(v["opened"], false, "{what}: a session was opened: {v}");
    }
    // Its link accepted (the same authority), its job refused by Zenoh's access control: a
    // host's certificate carries runs, it does not hand them out.
    let v = intruder(
        python,
        &[
            "job",
            &endpoint,
            "air1",
            "traversal",
            "--keys",
            &arg(&ours.join("air2")),
        ],
    );
    assert_eq!(v["opened"], true, "{v}");
    assert_eq!(
        v["replies"],
        serde_json::json!([]),
        "a fellow host got an answer: {v}"
    );

    // The orchestrator's own certificate, with jobs no orchestrator of ours sends.
    let scenario = arg(&repo().join("configs/paper5.toml"));
    let crafted = [
        ("traversal", "run id"),
        ("dotdot", "run id"),
        ("slash", "run id"),
        ("absolute", "run id"),
        ("long", "10000 here"),
        ("malformed", "not a job"),
        ("not_json", "not a job"),
        ("other_host", "the job is for host `air2`"),
        ("huge_scenario", "more than the 262144"),
        ("bad_scenario", "the scenario does not check"),
        ("bad_deployment", "the deployment does not check"),
        ("deployment_without_host", "it has no host `air1`"),
        ("host_first", "`air1` is its first host"),
        ("bad_wait", "invalid wait strategy"),
    ];
    for (case, why) in crafted {
        let v = intruder(
            python,
            &[
                "job",
                &endpoint,
                "air1",
                case,
                &scenario,
                &arg(&deploy),
                "--keys",
                &arg(&ours.join("ground")),
            ],
        );
        let replies = v["replies"].as_array().expect("replies");
        assert_eq!(replies.len(), 1, "{case}: {v}");
        let answer = replies[0].as_str().unwrap_or_default();
        assert!(
            answer.starts_with("refused: ") && answer.contains(why),
            "{case}: {answer}"
        );
        assert!(
            answer.len() < 1000,
            "{case}: the refusal echoes the job: {answer}"
        );
    }

    // Nothing was written, nothing started, and the host is still up.
    assert!(host.alive(), "the host died: {}", host.log_text());
    let written: Vec<_> = std::fs::read_dir(dir.join("host"))
        .expect("the host's folder")
        .collect();
    assert!(written.is_empty(), "the host wrote {written:?}");
    assert!(!Path::new("/tmp/qs-pwned").exists());
    assert_eq!(role_processes(), "", "processes started");
    let log = host.log_text();
    let refusals = log.matches("refused a job from quic/127.0.0.1:").count();
    assert!(
        refusals >= crafted.len(),
        "every refusal is logged with the peer: {refusals} of {}:\n{log}",
        crafted.len()
    );
    assert!(
        log.contains("invalid peer certificate") || log.contains("acceptor failed"),
        "the refused links are logged: {log}"
    );

    // A real run: two subscribers without the credentials listen all through it.
    let listen = |extra: &[String]| {
        let mut c = Command::new(python);
        c.arg(repo().join("orchestrator/tests/zenoh_intruder.py"))
            .args(["listen", &endpoint, "15"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null());
        c.spawn().expect("python runs")
    };
    let spies = [
        listen(&[]),
        listen(&["--keys".into(), arg(&theirs.join("ground"))]),
    ];
    let real = dir.join("real-deploy.toml");
    std::fs::write(
        &real,
        format!(
            "[[host]]\nname = \"ground\"\n\n[[host]]\nname = \"air1\"\nendpoint = \"{endpoint}\"\n\
             roles = [\"agent:2\", \"plant:2\", \"agent:3\", \"plant:3\"]\n"
        ),
    )
    .expect("write");
    let config = shortened("configs/paper5.toml", 20.0, &dir);
    let out = dir.join("deployed");
    let run = Command::new(BIN)
        .current_dir(repo())
        .args(["run", &arg(&config), "--deploy", &arg(&real), "--keys"])
        .arg(ours.join("ground"))
        .args(["--out", &arg(&out), "--quiet"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let modes = owner_only_while_it_runs(&out, &dir.join("host"));
    let r = run.wait_with_output().expect("the run ends");
    assert_eq!(r.status.code(), Some(0), "converged: {}", text(&r.stderr));
    assert!(modes.shm > 0 && modes.dirs >= 4, "seen: {modes:?}");
    let inproc = dir.join("inproc");
    let i = quadswarm(&[
        "run",
        &arg(&config),
        "--inproc",
        "--out",
        &arg(&inproc),
        "--quiet",
    ]);
    assert_eq!(i.status.code(), Some(0), "{}", text(&i.stderr));
    let a = std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv");
    let b = std::fs::read(inproc.join("timeseries.csv")).expect("timeseries.csv");
    assert!(a == b, "the secured run differs from the in-process run");
    assert_cleaned_up(&out);
    for mut spy in spies {
        let mut said = String::new();
        if let Some(mut o) = spy.stdout.take() {
            let _ = o.read_to_string(&mut said);
        }
        let _ = spy.wait();
        let v: Value = serde_json::from_str(said.trim()).expect("the listener's JSON");
        assert_eq!(
            v["opened"], false,
            "a listener without credentials got in: {v}"
        );
    }
    assert!(
        host.alive(),
        "the host serves the next run: {}",
        host.log_text()
    );
    let _ = run_id(&out);
}

/// What [`owner_only_while_it_runs`] looked at.
#[derive(Debug, Default)]
struct Seen {
    shm: usize,
    dirs: usize,
}

/// While the run of `out` flies: every shared memory segment of it, on both hosts, is 0600
/// (or 0200 while iceoryx2 initialises it) and its folders (each host's iceoryx2 root, the host's run folder, the output folder) are
/// 0700.
fn owner_only_while_it_runs(out: &Path, host_dir: &Path) -> Seen {
    use std::os::unix::fs::MetadataExt;
    let start = Instant::now();
    let id = loop {
        if let Ok(cmds) = std::fs::read_to_string(out.join("commands.txt"))
            && cmds.contains("--run-id")
        {
            break run_id(out);
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut seen = Seen::default();
    let deadline = Instant::now() + Duration::from_secs(4);
    while Instant::now() < deadline {
        for prefix in [format!("qs{id}_"), format!("qs{id}-h1_")] {
            for e in std::fs::read_dir("/dev/shm").expect("/dev/shm").flatten() {
                if !e.file_name().to_string_lossy().starts_with(&prefix) {
                    continue;
                }
                if let Ok(m) = e.metadata() {
                    // Owner-only. iceoryx2 creates a segment write-only (0200) and opens it
                    // to its owner's reads (0600) once it is initialised, so either is seen.
                    let mode = m.mode() & 0o777;
                    assert!(
                        mode == 0o600 || mode == 0o200,
                        "{} is {mode:o}",
                        e.path().display()
                    );
                    seen.shm += 1;
                }
            }
        }
        for d in [
            Path::new(quadswarm_runtime::iceoryx::ROOT_BASE).join(&id),
            Path::new(quadswarm_runtime::iceoryx::ROOT_BASE).join(format!("{id}-h1")),
            host_dir.join(&id),
            out.to_path_buf(),
        ] {
            if let Ok(m) = std::fs::metadata(&d) {
                assert_eq!(m.mode() & 0o777, 0o700, "{}", d.display());
                seen.dirs += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    seen
}

#[test]
fn a_host_without_keys_listens_on_loopback_only_and_keys_are_never_overwritten() {
    let dir = out_dir("secure-refusals");
    std::fs::create_dir_all(&dir).expect("mkdir");
    // A host that would listen where the network reaches it, without credentials.
    let r = quadswarm(&[
        "host",
        "--listen",
        "tcp/192.0.2.10:7447",
        "--name",
        "air1",
        "--dir",
        &dir.join("h").display().to_string(),
    ]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("tcp/192.0.2.10:7447") && err.contains("quic/192.0.2.10"),
        "{err}"
    );
    let r = quadswarm(&["host", "--listen", "quic/127.0.0.1:7447", "--name", "air1"]);
    assert!(text(&r.stderr).contains("--keys"), "{}", text(&r.stderr));
    let deploy = dir.join("deploy.toml");
    std::fs::write(&deploy, "[[host]]\nname = \"ground\"\n").expect("write");
    // Credentials are never written over.
    let keys = dir.join("keys");
    std::fs::create_dir_all(&keys).expect("mkdir");
    std::fs::write(keys.join("mine"), "x").expect("write");
    let r = quadswarm(&[
        "keys",
        &deploy.display().to_string(),
        "-o",
        &keys.display().to_string(),
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(text(&r.stderr).contains("not empty"), "{}", text(&r.stderr));
}
