//! The host's serving (feature `hosts`): its Zenoh session, its bridge, the roles it starts
//! and their supervision.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use std::fs::DirBuilder;
use std::os::unix::fs::DirBuilderExt;

use anyhow::{Context, Result, anyhow, bail};
use quadswarm::deploy::check_host_name;
use quadswarm::wiring::ProcessId;
use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::zenoh::control::{
    CheckedJob, HostEvent, Job, JobRefusal, alive_key, end_key, event_key, job_key,
};
use quadswarm_runtime::zenoh::{Bridge, Credentials, Security, session};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use super::HostArgs;
use crate::processes::{describe_exit, spawn};

pub fn run(args: HostArgs) -> Result<()> {
    let name = match &args.name {
        Some(n) => n.clone(),
        None => hostname(),
    };
    check_host_name(&name).map_err(|reason| anyhow!("--name {name:?}: {reason}"))?;
    let credentials = match &args.keys {
        Some(dir) => Some(Credentials::load(dir).context("--keys")?),
        None => None,
    };
    session::check_endpoint(&args.listen, credentials.is_some())
        .map_err(|e| anyhow!("--listen {}: {e}", args.listen))?;
    let dir = args
        .dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("/tmp/quadswarm-host").join(&name));
    DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(&dir)
        .with_context(|| format!("cannot create the host's folder {}", dir.display()))?;
    let security = match &credentials {
        Some(credentials) => Security::Tls {
            credentials,
            host: Some(&name),
        },
        None => Security::Loopback,
    };
    let session = session::open("peer", std::slice::from_ref(&args.listen), &[], security)
        .map_err(|e| anyhow!("cannot listen on {}: {e}", args.listen))?;
    let who = format!("host `{name}`");
    let w = who.clone();
    // Who is connected, with the certificate each link presented: the peers a refusal names.
    let _links = session
        .info()
        .link_events_listener()
        .callback(move |event| {
            let link = event.link();
            let what = match event.kind() {
                SampleKind::Put => "opened",
                SampleKind::Delete => "closed",
            };
            tracing::info!(peer = %describe_link(link), "{w}: a link {what}");
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    let (tx, jobs) = mpsc::channel::<CheckedJob>();
    let (s, d, n) = (session.clone(), dir.clone(), name.clone());
    let _queryable = session
        .declare_queryable(job_key(&name))
        .callback(move |query| {
            let bytes = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .unwrap_or_default();
            let answer = match admit(&bytes, &n, &d) {
                Ok(job) => match tx.send(job) {
                    Ok(()) => "accepted".to_string(),
                    Err(_) => "refused: the host is shutting down".to_string(),
                },
                Err(refusal) => {
                    let peers = connected_peers(&s);
                    crate::stdout::say(format_args!(
                        "host `{n}`: refused a job from {peers}: {refusal}"
                    ));
                    format!("refused: {refusal}")
                }
            };
            let _ = query.reply(query.key_expr().clone(), answer).wait();
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    crate::stdout::say(format_args!(
        "{who}: listening on {}{}",
        args.listen,
        if credentials.is_some() {
            " (QUIC with TLS 1.3, certificates of this deployment only)"
        } else {
            " (loopback, no credentials)"
        }
    ));
    // Ctrl-C or SIGTERM: stop the run's roles, clean up, then exit.
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    loop {
        // A host killed by SIGKILL (or a machine that lost power) cannot clean up: its runs'
        // shared memory is removed here, by the next host (or `run`, or `clean`) on the machine.
        remove_stale_runs();
        let job = loop {
            if interrupted.load(Ordering::Relaxed) {
                session::close_in_background(&session);
                return Ok(());
            }
            match jobs.recv_timeout(Duration::from_millis(100)) {
                Ok(job) => break job,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the job queue closed"),
            }
        };
        let run_id = job.job.run_id.clone();
        let result = serve(&session, &job, &dir, &interrupted);
        if let Err(e) = &result {
            crate::stdout::say(format_args!("{who}: run {run_id}: {e:#}"));
            let _ = publish(
                &session,
                &run_id,
                &HostEvent::Failed {
                    host: name.clone(),
                    message: format!("{e:#}"),
                },
            );
        } else {
            crate::stdout::say(format_args!("{who}: run {run_id} done"));
        }
        if args.once {
            session::close_in_background(&session);
            return result;
        }
    }
}

/// A job's bytes, checked before anything is written: [`Job::check`], and a run id this host
/// has not served yet (its folder would be reused).
fn admit(bytes: &[u8], this: &str, dir: &Path) -> Result<CheckedJob, JobRefusal> {
    let job = Job::check(bytes, this)?;
    if dir.join(&job.job.run_id).exists() {
        return Err(JobRefusal::RunId {
            run_id: job.job.run_id.clone(),
            reason: "this host already has a run of that id".into(),
        });
    }
    Ok(job)
}

/// A link as a log names it: the peer's address and the certificate it presented.
fn describe_link(link: &zenoh::session::Link) -> String {
    match link.auth_identifier() {
        Some(cn) => format!("{} (certificate `{cn}`)", link.dst()),
        None => format!("{} (no certificate)", link.dst()),
    }
}

/// Every peer connected now (a query does not say which of them sent it).
fn connected_peers(session: &zenoh::Session) -> String {
    let peers: Vec<String> = session
        .info()
        .links()
        .wait()
        .map(|l| describe_link(&l))
        .collect();
    if peers.is_empty() {
        "no connected peer".into()
    } else {
        peers.join(", ")
    }
}

fn publish(session: &zenoh::Session, run_id: &str, e: &HostEvent) -> Result<()> {
    let bytes = serde_json::to_vec(e)?;
    session
        .put(event_key(run_id), bytes)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("{e}"))
}

/// One run: bridge, roles, supervision, cleanup (the cleanup whatever happens).
fn serve(
    session: &zenoh::Session,
    checked: &CheckedJob,
    dir: &Path,
    interrupted: &AtomicBool,
) -> Result<()> {
    let job = &checked.job;
    let run_dir = dir.join(&job.run_id);
    DirBuilder::new()
        .mode(0o700)
        .create(&run_dir)
        .and_then(|()| DirBuilder::new().mode(0o700).create(run_dir.join("logs")))
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    let (config, deploy) = (run_dir.join("scenario.toml"), run_dir.join("deploy.toml"));
    std::fs::write(&config, &job.scenario)
        .with_context(|| format!("cannot write {}", config.display()))?;
    std::fs::write(&deploy, &job.deployment)
        .with_context(|| format!("cannot write {}", deploy.display()))?;
    let (scenario, placement, h, ns) = (
        &checked.scenario,
        &checked.placement,
        checked.host,
        &checked.namespace,
    );
    let owner = ns.claim()?;
    let _alive = session
        .liveliness()
        .declare_token(alive_key(&job.run_id, &job.host))
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    let lost = Arc::new(AtomicBool::new(false));
    let l = lost.clone();
    let _orchestrator = session
        .liveliness()
        .declare_subscriber(alive_key(&job.run_id, "orchestrator"))
        // History: the token was declared before this subscriber; without it a vanished
        // orchestrator would never be reported here.
        .history(true)
        .callback(move |s| {
            if s.kind() == SampleKind::Delete {
                l.store(true, Ordering::Relaxed);
            }
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    let ended = Arc::new(AtomicBool::new(false));
    let e2 = ended.clone();
    let _end = session
        .declare_subscriber(end_key(&job.run_id))
        .callback(move |_| e2.store(true, Ordering::Relaxed))
        .wait()
        .map_err(|e| anyhow!("{e}"))?;

    let mut roles: Vec<(ProcessId, Child)> = Vec::new();
    // Kept until the roles are gone: the orchestrator's stop reaches them through it.
    let mut bridge: Option<Bridge> = None;
    let outcome = (|| -> Result<()> {
        let bridge = bridge.insert(Bridge::start(
            session,
            &job.run_id,
            ns,
            &scenario.graph,
            placement,
            h,
        )?);
        bridge.wait_matched()?;
        let exe = std::env::current_exe()?;
        for id in placement.roles_on(h) {
            let mut words = vec![exe.display().to_string(), id.role().to_string()];
            if let Some(uav) = id.uav() {
                words.extend(["--id".into(), uav.to_string()]);
            }
            words.extend([
                "--config".into(),
                config.display().to_string(),
                "--run-id".into(),
                ns.run_id().to_string(),
                "--wait".into(),
                job.wait.clone(),
                "--watchdog".into(),
                "0".into(),
                "--deploy".into(),
                deploy.display().to_string(),
                "--host".into(),
                job.host.clone(),
            ]);
            let log = run_dir.join("logs").join(format!("{id}.log"));
            roles.push((
                id,
                spawn(&words, &log).with_context(|| format!("cannot start {id}"))?,
            ));
        }
        publish(
            session,
            &job.run_id,
            &HostEvent::Started {
                host: job.host.clone(),
            },
        )?;
        supervise(session, job, &mut roles, bridge, &lost, &ended, interrupted)
    })();
    // Whatever happened: the roles go, then the bridge, then the shared memory.
    tracing::info!(run = %job.run_id, ok = outcome.is_ok(), "stopping the roles");
    stop(&mut roles, &ended);
    tracing::info!("roles stopped");
    drop(bridge);
    tracing::info!("bridge stopped");
    let files = ns.cleanup().map(|r| r.files()).unwrap_or(0);
    drop(owner);
    let _ = publish(
        session,
        &job.run_id,
        &HostEvent::CleanedUp {
            host: job.host.clone(),
            files,
        },
    );
    outcome
}

/// Until the run ends: a role that fails, a failed bridge or a vanished orchestrator ends it.
fn supervise(
    session: &zenoh::Session,
    job: &Job,
    roles: &mut [(ProcessId, Child)],
    bridge: &Bridge,
    lost: &AtomicBool,
    ended: &AtomicBool,
    interrupted: &AtomicBool,
) -> Result<()> {
    let mut done = vec![false; roles.len()];
    loop {
        if ended.load(Ordering::Relaxed) {
            return Ok(());
        }
        if interrupted.load(Ordering::Relaxed) {
            bail!("interrupted (Ctrl-C or SIGTERM)");
        }
        if lost.load(Ordering::Relaxed) {
            return Err(anyhow!(
                "the orchestrator of run {} is gone (killed, or the link is down)",
                job.run_id
            ));
        }
        if let Some(f) = bridge.failure() {
            return Err(anyhow!(f));
        }
        for ((id, child), done) in roles.iter_mut().zip(done.iter_mut()) {
            if *done {
                continue;
            }
            if let Some(status) = child.try_wait()? {
                *done = true;
                if !status.success() {
                    let status = describe_exit(status);
                    publish(
                        session,
                        &job.run_id,
                        &HostEvent::RoleExited {
                            host: job.host.clone(),
                            role: id.to_string(),
                            status: status.clone(),
                        },
                    )?;
                    return Err(anyhow!("{id} {status}"));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Stops the roles: after the end of a run they exit by themselves (the orchestrator's stop
/// reaches them through the bridge), otherwise or after a grace period they are killed.
fn stop(roles: &mut Vec<(ProcessId, Child)>, ended: &AtomicBool) {
    let grace = if ended.load(Ordering::Relaxed) {
        Duration::from_secs(2)
    } else {
        Duration::ZERO
    };
    let deadline = Instant::now() + grace;
    for (id, mut child) in roles.drain(..) {
        loop {
            match child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                _ => {
                    let _ = child.kill();
                    let _ = child.wait();
                    tracing::info!(process = %id, "killed");
                    break;
                }
            }
        }
    }
}

fn remove_stale_runs() {
    if let Ok(stale) = RunNamespace::cleanup_stale() {
        for (ns, report) in stale {
            crate::stdout::say(format_args!(
                "removed the shared memory of run {} ({} files): its host or orchestrator died",
                ns.run_id(),
                report.files()
            ));
        }
    }
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "host".into())
}
