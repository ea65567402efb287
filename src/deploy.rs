//! A deployment: which host runs which role of a run, and where each host listens.
//!
//! The first host is the orchestrator's own: it runs the orchestrator and every role no other
//! host names, and has no endpoint. Every other host runs `quadswarm host --listen <endpoint>`
//! and is reached there. Roles on one host talk over shared memory; a topic whose publisher and
//! reader are on different hosts crosses once per reading host, between the hosts' bridges
//! ([`Placement::crossings`]).
//!
//! ```toml
//! [[host]]
//! name = "ground"
//!
//! [[host]]
//! name = "air"
//! endpoint = "quic/10.77.0.2:7447"
//! roles = ["agent:4", "plant:4", "agent:5", "plant:5"]
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ConfigError;
use crate::wiring::{Node, ProcessId, Topic, Wiring};

/// The inbox name of a host's bridge: local publishers of a topic read on another host wake it.
pub const BRIDGE: &str = "bridge";

/// The longest host name.
pub const MAX_HOST_NAME_LEN: usize = 32;

/// A host name: 1 to [`MAX_HOST_NAME_LEN`] of `[A-Za-z0-9_-]` (it names folders and keys).
pub fn check_host_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > MAX_HOST_NAME_LEN {
        return Err(format!("must be 1 to {MAX_HOST_NAME_LEN} characters long"));
    }
    match name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
    {
        Some(c) => Err(format!("character {c:?} is not in [A-Za-z0-9_-]")),
        None => Ok(()),
    }
}

/// One host of a deployment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostSpec {
    /// Names the host in messages and in `quadswarm host --name`.
    pub name: String,
    /// Where the host's `quadswarm host` listens (a Zenoh endpoint, `quic/<address>:<port>`,
    /// or `tcp/127.0.0.1:<port>` for hosts that share one machine).
    /// None for the first host, the orchestrator's.
    #[serde(default)]
    pub endpoint: Option<String>,
    /// The roles it runs, as `agent:<i>`, `plant:<i>` or `leader`.
    #[serde(default)]
    pub roles: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deployment {
    pub host: Vec<HostSpec>,
}

impl Deployment {
    /// Reads the deployment file `path` and places a swarm of `uavs` vehicles by it. Errors
    /// are the scenario file's ([`ConfigError`]): they name the file and the key.
    pub fn load_placement(path: &Path, uavs: usize) -> Result<Placement, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.to_owned(),
            source,
        })?;
        Self::place(&text, path, uavs)
    }

    /// [`Deployment::load_placement`] of the text `text` of the file `file`.
    pub fn place(text: &str, file: &Path, uavs: usize) -> Result<Placement, ConfigError> {
        let d: Deployment = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_owned(),
            message: e.message().to_owned(),
        })?;
        d.placement(uavs)
            .map_err(|(key, reason)| ConfigError::Invalid {
                file: file.to_owned(),
                key,
                reason,
            })
    }

    /// Reads the deployment file `path`, checking its hosts (names and endpoints) but not
    /// their roles (which need the scenario).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.to_owned(),
            source,
        })?;
        let d: Deployment = toml::from_str(&text).map_err(|e| ConfigError::Parse {
            file: path.to_owned(),
            message: e.message().to_owned(),
        })?;
        d.check_hosts()
            .map_err(|(key, reason)| ConfigError::Invalid {
                file: path.to_owned(),
                key,
                reason,
            })?;
        Ok(d)
    }

    /// The hosts' names (a fixed alphabet, each once) and endpoints (none for the first,
    /// `quic/` or `tcp/<address>:<port>` for the others); `Err((key, reason))` names the key.
    pub fn check_hosts(&self) -> Result<(), (String, String)> {
        if self.host.is_empty() {
            return Err(("host".into(), "at least one host is needed".into()));
        }
        let mut names: Vec<&str> = Vec::new();
        for (h, spec) in self.host.iter().enumerate() {
            let key = |k: &str| format!("host[{h}].{k}");
            if let Err(reason) = check_host_name(&spec.name) {
                return Err((key("name"), format!("`{}`: {reason}", spec.name)));
            }
            if names.contains(&spec.name.as_str()) {
                return Err((key("name"), format!("`{}` names two hosts", spec.name)));
            }
            names.push(&spec.name);
            match (h, &spec.endpoint) {
                (0, Some(_)) => {
                    return Err((
                        key("endpoint"),
                        "the first host is the orchestrator's own: it has no endpoint".into(),
                    ));
                }
                (0, None) => {}
                (_, None) => {
                    return Err((
                        key("endpoint"),
                        "missing: where its `quadswarm host --listen` runs".into(),
                    ));
                }
                (_, Some(e))
                    if !(e.starts_with("tcp/") || e.starts_with("quic/"))
                        || !e.split_once('/').is_some_and(|(_, a)| a.contains(':')) =>
                {
                    return Err((
                        key("endpoint"),
                        format!("`{e}`: expected quic/<address>:<port> (or tcp/ on loopback)"),
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Where every node runs; `Err((key, reason))` for a deployment that does not fit a swarm
    /// of `uavs` vehicles.
    pub fn placement(&self, uavs: usize) -> Result<Placement, (String, String)> {
        self.check_hosts()?;
        let names: Vec<String> = self.host.iter().map(|h| h.name.clone()).collect();
        let mut of = vec![0usize; ProcessId::all(uavs).len()];
        let mut named: Vec<Option<usize>> = vec![None; of.len()];
        for (h, spec) in self.host.iter().enumerate() {
            for (r, role) in spec.roles.iter().enumerate() {
                let key = format!("host[{h}].roles[{r}]");
                let id: ProcessId = role.parse().map_err(|e: String| (key.clone(), e))?;
                if !id.exists_in(uavs) {
                    return Err((
                        key,
                        format!("there is no `{id}` in this scenario ({uavs} UAVs)"),
                    ));
                }
                let slot = index_of(id, uavs);
                if let Some(other) = named[slot] {
                    return Err((key, format!("`{id}` is placed on hosts {other} and {h}")));
                }
                named[slot] = Some(h);
                of[slot] = h;
            }
        }
        Ok(Placement {
            hosts: names,
            endpoints: self.host.iter().map(|h| h.endpoint.clone()).collect(),
            of,
            uavs,
        })
    }
}

fn index_of(id: ProcessId, uavs: usize) -> usize {
    match id {
        ProcessId::Leader => 0,
        ProcessId::Agent(i) => i,
        ProcessId::Plant(i) => uavs + i,
    }
}

/// Where every node of a run is: host 0 is the orchestrator's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    hosts: Vec<String>,
    endpoints: Vec<Option<String>>,
    /// Per role, by [`index_of`].
    of: Vec<usize>,
    uavs: usize,
}

/// One topic crossing from one host to another.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crossing {
    pub topic: Topic,
    pub from: usize,
    pub to: usize,
}

impl Placement {
    /// Everything on one host.
    pub fn single(uavs: usize) -> Self {
        Self {
            hosts: vec!["local".into()],
            endpoints: vec![None],
            of: vec![0; 2 * uavs + 1],
            uavs,
        }
    }

    pub fn hosts(&self) -> &[String] {
        &self.hosts
    }

    /// Where host `h` listens (None for host 0).
    pub fn endpoint(&self, h: usize) -> Option<&str> {
        self.endpoints[h].as_deref()
    }

    /// The host of `node`.
    pub fn host_of(&self, node: Node) -> usize {
        match node {
            Node::Orchestrator => 0,
            Node::Role(p) => self.of[index_of(p, self.uavs)],
        }
    }

    /// The host named `name`.
    pub fn host_named(&self, name: &str) -> Option<usize> {
        self.hosts.iter().position(|h| h == name)
    }

    /// The roles host `h` runs, in [`ProcessId::all`] order.
    pub fn roles_on(&self, h: usize) -> Vec<ProcessId> {
        ProcessId::all(self.uavs)
            .into_iter()
            .filter(|&p| self.host_of(Node::Role(p)) == h)
            .collect()
    }

    /// Every (topic, from, to) where a reader of the topic is on another host than its
    /// publisher: one crossing per reading host, however many readers it has there.
    pub fn crossings(&self, wiring: &Wiring) -> Vec<Crossing> {
        let mut out = Vec::new();
        for topic in wiring.topics() {
            let from = self.host_of(wiring.publisher(topic));
            let mut to: Vec<usize> = wiring
                .readers(topic)
                .into_iter()
                .map(|n| self.host_of(n))
                .filter(|&h| h != from)
                .collect();
            to.sort_unstable();
            to.dedup();
            out.extend(to.into_iter().map(|to| Crossing { topic, from, to }));
        }
        out
    }

    /// The inboxes a send on `topic` wakes on host `h`: its local readers that the wiring
    /// wakes, and the bridge if the publisher is here and a reader is elsewhere (the bridge
    /// forwards every pending sample at each wake-up, so a send that wakes nobody is carried
    /// by the next one that does).
    pub fn wakes_on(&self, wiring: &Wiring, topic: Topic, h: usize) -> Vec<String> {
        let mut w: Vec<String> = wiring
            .wakes(topic)
            .into_iter()
            .filter(|&n| self.host_of(n) == h)
            .map(|n| n.to_string())
            .collect();
        let here = self.host_of(wiring.publisher(topic)) == h;
        if here
            && wiring
                .readers(topic)
                .into_iter()
                .any(|n| self.host_of(n) != h)
        {
            w.push(BRIDGE.to_string());
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CommGraph;

    fn ring5() -> CommGraph {
        CommGraph::new(5, &[[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]], &[1]).unwrap()
    }

    fn place(text: &str) -> Result<Placement, ConfigError> {
        Deployment::place(text, Path::new("d.toml"), 5)
    }

    const TWO: &str = r#"
[[host]]
name = "ground"
[[host]]
name = "air"
endpoint = "tcp/10.77.0.2:7447"
roles = ["agent:4", "plant:4", "agent:5", "plant:5"]
"#;

    #[test]
    fn roles_not_named_run_on_the_first_host() {
        let p = place(TWO).unwrap();
        assert_eq!(p.host_of(Node::Orchestrator), 0);
        assert_eq!(p.host_of(Node::Role(ProcessId::Leader)), 0);
        assert_eq!(p.host_of(Node::Role(ProcessId::Agent(3))), 0);
        assert_eq!(p.host_of(Node::Role(ProcessId::Plant(5))), 1);
        assert_eq!(p.roles_on(1).len(), 4);
        assert_eq!(p.roles_on(0).len(), 7);
    }

    #[test]
    fn a_topic_crosses_once_per_reading_host() {
        let g = ring5();
        let w = Wiring::new(&g);
        let p = place(TWO).unwrap();
        let c = p.crossings(&w);
        let has = |t, from, to| c.contains(&Crossing { topic: t, from, to });
        // Agent 3 (ground) reads shared/4 (air); agent 5 (air) reads shared/1 (ground).
        assert!(has(Topic::Shared(4), 1, 0));
        assert!(has(Topic::Shared(1), 0, 1));
        // The orchestrator reads everything of the air host; it grants to all.
        assert!(has(Topic::Telemetry(5), 1, 0));
        assert!(has(Topic::Control, 0, 1));
        // state/4 is read by agent 4 (air) and the orchestrator (ground): one crossing.
        assert_eq!(c.iter().filter(|x| x.topic == Topic::State(4)).count(), 1);
        // UAV 2 and its readers (agents 1 and 3, the orchestrator) are all on ground.
        assert!(!c.iter().any(|x| x.topic == Topic::State(2)));
        // The bridge is woken by local sends read elsewhere, never on the reading side.
        assert!(
            p.wakes_on(&w, Topic::Shared(4), 1)
                .contains(&BRIDGE.to_string())
        );
        assert!(
            !p.wakes_on(&w, Topic::Shared(4), 0)
                .contains(&BRIDGE.to_string())
        );
        assert_eq!(
            p.wakes_on(&w, Topic::Shared(4), 0),
            vec!["agent-3".to_string()]
        );
    }

    #[test]
    fn bad_deployments_are_refused_under_their_key() {
        let bad = |text: &str, key: &str| {
            let e = place(text).unwrap_err();
            let s = e.to_string();
            assert!(s.contains(&format!("key `{key}`")), "{s}");
            assert!(s.starts_with("d.toml"), "{s}");
        };
        bad(
            "[[host]]\nname = \"a\"\nendpoint = \"tcp/x:1\"\n",
            "host[0].endpoint",
        );
        bad(
            "[[host]]\nname = \"a\"\n[[host]]\nname = \"b\"\n",
            "host[1].endpoint",
        );
        bad(
            "[[host]]\nname = \"a\"\n[[host]]\nname = \"a\"\nendpoint = \"tcp/x:1\"\n",
            "host[1].name",
        );
        bad(
            "[[host]]\nname = \"a\"\n[[host]]\nname = \"b\"\nendpoint = \"udp/x\"\n",
            "host[1].endpoint",
        );
        bad(
            "[[host]]\nname = \"a\"\n[[host]]\nname = \"b\"\nendpoint = \"tcp/x:1\"\nroles = [\"agent:9\"]\n",
            "host[1].roles[0]",
        );
        bad(
            "[[host]]\nname = \"a\"\nroles = [\"leader\"]\n[[host]]\nname = \"b\"\nendpoint = \"tcp/x:1\"\nroles = [\"leader\"]\n",
            "host[1].roles[0]",
        );
        let e = place("[[host]]\nnam = 1\n").unwrap_err();
        assert!(e.to_string().contains("nam"), "{e}");
    }
}
