//! `quadswarm host`: one host of a deployment. It takes jobs from an orchestrator over Zenoh,
//! starts the roles the deployment places here with this host's bridge, supervises them,
//! reports their exits, and cleans up when the run ends, when the orchestrator goes (killed,
//! or its link cut) and when anything fails.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use quadswarm::Scenario;
use quadswarm::deploy::Deployment;
use quadswarm::wiring::ProcessId;
use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::zenoh::control::{HostEvent, Job, alive_key, end_key, event_key, job_key};
use quadswarm_runtime::zenoh::{Bridge, session};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::processes::{describe_exit, spawn};

#[derive(Debug, Clone, clap::Args)]
pub struct HostArgs {
    /// Where to listen for the orchestrator and the other hosts (a Zenoh endpoint, e.g.
    /// tcp/10.0.0.2:7447): the `endpoint` of this host in the deployment.
    #[arg(long)]
    pub listen: String,
    /// This host's name in the deployment (default: the machine's host name).
    #[arg(long)]
    pub name: Option<String>,
    /// Serve one run, then exit (its exit code says whether the host's part went well).
    #[arg(long)]
    pub once: bool,
    /// Where to keep each run's files and role logs (default: /tmp/quadswarm-host/<name>).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// The role processes of a host's run id: the orchestrator's, marked with the host.
pub fn host_run_id(run_id: &str, host: usize) -> String {
    if host == 0 {
        run_id.to_owned()
    } else {
        format!("{run_id}-h{host}")
    }
}

pub fn run(args: HostArgs) -> Result<()> {
    let name = match &args.name {
        Some(n) => n.clone(),
        None => hostname(),
    };
    let dir = args
        .dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("/tmp/quadswarm-host").join(&name));
    let session = session::open("peer", std::slice::from_ref(&args.listen), &[])
        .map_err(|e| anyhow!("cannot listen on {}: {e}", args.listen))?;
    let (tx, jobs) = mpsc::channel::<Job>();
    let _queryable = session
        .declare_queryable(job_key(&name))
        .callback(move |query| {
            let job = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .and_then(|b| serde_json::from_slice::<Job>(&b).ok());
            let answer = match job {
                Some(job) => match tx.send(job) {
                    Ok(()) => "accepted".to_string(),
                    Err(_) => "the host is shutting down".to_string(),
                },
                None => "not a job".to_string(),
            };
            let _ = query.reply(query.key_expr().clone(), answer).wait();
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    crate::cli::say(format_args!("host `{name}`: listening on {}", args.listen));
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
        let run_id = job.run_id.clone();
        let result = serve(&session, &job, &dir, &interrupted);
        if let Err(e) = &result {
            crate::cli::say(format_args!("host `{name}`: run {run_id}: {e:#}"));
            let _ = publish(
                &session,
                &run_id,
                &HostEvent::Failed {
                    host: name.clone(),
                    message: format!("{e:#}"),
                },
            );
        } else {
            crate::cli::say(format_args!("host `{name}`: run {run_id} done"));
        }
        if args.once {
            session::close_in_background(&session);
            return result;
        }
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
fn serve(session: &zenoh::Session, job: &Job, dir: &Path, interrupted: &AtomicBool) -> Result<()> {
    let run_dir = dir.join(&job.run_id);
    std::fs::create_dir_all(run_dir.join("logs"))
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    let (config, deploy) = (run_dir.join("scenario.toml"), run_dir.join("deploy.toml"));
    std::fs::write(&config, &job.scenario)?;
    std::fs::write(&deploy, &job.deployment)?;
    let scenario = Scenario::load(&config)?;
    let placement = Deployment::load_placement(&deploy, scenario.uavs())?;
    let h = placement
        .host_named(&job.host)
        .with_context(|| format!("the deployment has no host `{}`", job.host))?;
    let ns = RunNamespace::new(host_run_id(&job.run_id, h))?;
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
            &ns,
            &scenario.graph,
            &placement,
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
            crate::cli::say(format_args!(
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
