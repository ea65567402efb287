//! The orchestrator's side of a deployment across hosts (`run --deploy`): its Zenoh session,
//! the bridge of its own host, the jobs it hands the other hosts, and what it hears of them.

use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use quadswarm::CommGraph;
use quadswarm::deploy::Placement;
use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::zenoh::control::{HostEvent, Job, alive_key, end_key, event_key, job_key};
use quadswarm_runtime::zenoh::{Bridge, Credentials, Security, session};
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// How long a host may take to answer its job.
const JOB_TIMEOUT: Duration = Duration::from_secs(20);
/// How long the hosts may take to confirm their cleanup after the run. A host that does not
/// (its link was slow to drain after another host was lost: up to 10 s, measured) still
/// cleans up once the orchestrator's session, and with it its liveliness token, is gone.
const CLEANUP_TIMEOUT: Duration = Duration::from_secs(3);

pub struct Remote {
    session: zenoh::Session,
    placement: Placement,
    run_id: String,
    bridge: Option<Bridge>,
    events: mpsc::Receiver<HostEvent>,
    /// Hosts whose liveliness token went away.
    lost: Arc<Mutex<Vec<String>>>,
    cleaned: Vec<bool>,
    _token: zenoh::liveliness::LivelinessToken,
    _subscribers: (zenoh::pubsub::Subscriber<()>, zenoh::pubsub::Subscriber<()>),
}

impl Remote {
    /// Opens the orchestrator's session (a router: hosts reach each other through it as well
    /// as directly), connected to every other host of `placement`, over TLS with
    /// `credentials` (the deployment's, [`quadswarm_runtime::zenoh::credentials`]) or, on
    /// loopback, without.
    pub fn connect(
        placement: &Placement,
        run_id: &str,
        credentials: Option<&Credentials>,
    ) -> Result<Self> {
        let endpoints: Vec<String> = (1..placement.hosts().len())
            .filter_map(|h| placement.endpoint(h).map(str::to_owned))
            .collect();
        let security = match credentials {
            Some(credentials) => Security::Tls {
                credentials,
                host: None,
            },
            None => Security::Loopback,
        };
        let session = session::open("router", &[], &endpoints, security)
            .map_err(|e| anyhow!("cannot open the Zenoh session to {endpoints:?}: {e}"))?;
        let token = session
            .liveliness()
            .declare_token(alive_key(run_id, "orchestrator"))
            .wait()
            .map_err(|e| anyhow!("{e}"))?;
        let (tx, events) = mpsc::channel();
        let ev = session
            .declare_subscriber(event_key(run_id))
            .callback(move |s| {
                if let Ok(e) = serde_json::from_slice::<HostEvent>(&s.payload().to_bytes()) {
                    let _ = tx.send(e);
                }
            })
            .wait()
            .map_err(|e| anyhow!("{e}"))?;
        let lost = Arc::new(Mutex::new(Vec::new()));
        let l = lost.clone();
        let alive = session
            .liveliness()
            .declare_subscriber(alive_key(run_id, "*"))
            .history(true)
            .callback(move |s| {
                if s.kind() == SampleKind::Delete
                    && let Some(name) = s.key_expr().as_str().rsplit('/').next()
                    && let Ok(mut l) = l.lock()
                {
                    l.push(name.to_owned());
                }
            })
            .wait()
            .map_err(|e| anyhow!("{e}"))?;
        Ok(Self {
            session,
            placement: placement.clone(),
            run_id: run_id.to_owned(),
            bridge: None,
            events,
            lost,
            cleaned: vec![false; placement.hosts().len()],
            _token: token,
            _subscribers: (ev, alive),
        })
    }

    /// Starts the orchestrator host's bridge, hands every other host its job, and waits until
    /// every bridge reads what is sent to it (the cross-host start-up barrier).
    pub fn start(
        &mut self,
        ns: &RunNamespace,
        graph: &CommGraph,
        scenario: &str,
        deployment: &str,
        wait: &str,
    ) -> Result<()> {
        self.bridge = Some(Bridge::start(
            &self.session,
            &self.run_id,
            ns,
            graph,
            &self.placement,
            0,
        )?);
        for h in 1..self.placement.hosts().len() {
            let job = Job {
                run_id: self.run_id.clone(),
                host: self.placement.hosts()[h].clone(),
                scenario: scenario.to_owned(),
                deployment: deployment.to_owned(),
                wait: wait.to_owned(),
            };
            self.submit(h, &job)?;
        }
        if let Some(b) = &self.bridge {
            b.wait_matched()?;
        }
        Ok(())
    }

    fn submit(&self, h: usize, job: &Job) -> Result<()> {
        let name = &self.placement.hosts()[h];
        let endpoint = self.placement.endpoint(h).unwrap_or("?");
        let payload = serde_json::to_vec(job)?;
        let start = Instant::now();
        while start.elapsed() < JOB_TIMEOUT {
            let replies = self
                .session
                .get(job_key(name))
                .payload(payload.clone())
                .timeout(Duration::from_millis(500))
                .wait()
                .map_err(|e| anyhow!("{e}"))?;
            while let Ok(reply) = replies.recv() {
                if let Ok(sample) = reply.result() {
                    let answer = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                    if answer == "accepted" {
                        tracing::info!(host = %name, "job accepted");
                        return Ok(());
                    }
                    let answer = answer.strip_prefix("refused: ").unwrap_or(&answer);
                    bail!("host `{name}` at {endpoint} refused the run: {answer}");
                }
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let keys = if endpoint.starts_with("quic/") {
            " with this deployment's --keys (a certificate of another authority gets no session)"
        } else {
            ""
        };
        bail!(
            "host `{name}` at {endpoint} did not answer in {} s: is `quadswarm host --listen \
             {endpoint} --name {name}` running there{keys}?",
            JOB_TIMEOUT.as_secs()
        )
    }

    /// The host of a role, by name.
    pub fn host_name(&self, h: usize) -> &str {
        &self.placement.hosts()[h]
    }

    /// Fails if a host reported a failure, lost a role or is gone; `tick` is where the swarm
    /// is.
    pub fn check(&mut self, tick: u64) -> Result<()> {
        while let Ok(e) = self.events.try_recv() {
            match e {
                HostEvent::Started { host } => tracing::info!(%host, "host started its roles"),
                HostEvent::RoleExited { host, role, status } => bail!(
                    "{role} (on host `{host}`) exited early: it {status} while the swarm was at \
                     tick {tick}; its log is in the host's folder"
                ),
                HostEvent::Failed { host, message } => {
                    bail!("host `{host}` failed at tick {tick}: {message}")
                }
                HostEvent::CleanedUp { host, files } => {
                    tracing::info!(%host, files, "host cleaned up");
                    if let Some(h) = self.placement.host_named(&host) {
                        self.cleaned[h] = true;
                    }
                }
            }
        }
        let lost: Vec<String> = self.lost.lock().map(|l| l.clone()).unwrap_or_default();
        if let Some(host) = lost.first() {
            let roles: Vec<String> = self
                .placement
                .host_named(host)
                .map(|h| {
                    self.placement
                        .roles_on(h)
                        .iter()
                        .map(ToString::to_string)
                        .collect()
                })
                .unwrap_or_default();
            bail!(
                "host `{host}` is gone at tick {tick} (its `quadswarm host` died or the link to \
                 it is down: no word for {:.0} s); its roles {} stopped with it",
                session::LEASE.as_secs_f64(),
                roles.join(", ")
            );
        }
        if let Some(f) = self.bridge.as_ref().and_then(Bridge::failure) {
            bail!("at tick {tick}: {f}");
        }
        Ok(())
    }

    /// Tells the hosts that the run is over and waits (a while) until each has cleaned up.
    pub fn finish(&mut self) {
        // Express and blocking: a batched put sat in the queue for 10 s once a host had gone.
        let _ = self
            .session
            .put(end_key(&self.run_id), "end")
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .express(true)
            .wait();
        let start = Instant::now();
        let hosts = self.placement.hosts().len();
        while start.elapsed() < CLEANUP_TIMEOUT {
            let _ = self.check(0);
            let lost = self.lost.lock().map(|l| l.clone()).unwrap_or_default();
            if (1..hosts).all(|h| self.cleaned[h] || lost.contains(&self.placement.hosts()[h])) {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        for h in 1..hosts {
            if !self.cleaned[h] {
                tracing::warn!(host = %self.placement.hosts()[h], "did not confirm its cleanup");
            }
        }
        self.bridge = None;
    }
}

impl Drop for Remote {
    fn drop(&mut self) {
        self.bridge = None;
        session::close_in_background(&self.session);
    }
}
