//! Zenoh sessions as quadswarm opens them.

use std::time::Duration;

use zenoh::Wait;

use super::control::{JOB_PREFIX, RUN_PREFIX};
use super::credentials::{Credentials, HOST_CN, ORCHESTRATOR_CN};

/// Who a session is, and so what its links require.
#[derive(Debug, Clone, Copy)]
pub enum Security<'a> {
    /// No credentials: plain TCP, for a deployment that never leaves the machine (loopback).
    Loopback,
    /// QUIC (TLS 1.3) with mutual authentication by `credentials` on every link. A host (`host` is its
    /// name) also enforces Zenoh's access control: only the orchestrator's certificate may
    /// query its job key; the run's topics are open to the orchestrator and the hosts; nothing
    /// else (no admin space, no other key) to anyone.
    Tls {
        credentials: &'a Credentials,
        host: Option<&'a str>,
    },
}

/// How long a silent link is trusted: a host whose link is cut is declared gone after this
/// (Zenoh's default is 10 s).
pub const LEASE: Duration = Duration::from_millis(2000);

/// Opens a session in `mode` ("peer" or "router"), listening on `listen` and connecting to
/// `connect`, with multicast scouting off (nothing but the named endpoints is contacted).
/// Gossip stays on: through it the hosts of a run, which connect only to the orchestrator,
/// learn of each other. With gossip off (zenoh 1.10) a queryable or subscriber of one host
/// was never seen by another host, even through the orchestrator's router (measured: three
/// network namespaces, 20 s).
pub fn open(
    mode: &str,
    listen: &[String],
    connect: &[String],
    security: Security<'_>,
) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    if let Security::Tls { credentials, host } = security {
        secure(&mut c, credentials, host)?;
    }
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

/// Whether `endpoint` may be used, with credentials or without: `quic/` (TLS 1.3 inside
/// QUIC) needs them; plain `tcp/` is for loopback only (anyone who reaches a network port
/// could otherwise drive the host and read the run) and takes none. Zenoh's `tls/` (TLS over
/// TCP) is not offered: in zenoh 1.10.2 its link reads and writes one rustls connection from
/// two tasks at once (eclipse-zenoh/zenoh#2557), and under a run's two-way traffic it closed the
/// link within a second ("TX task failed: handshake not complete", measured on loopback),
/// while QUIC's streams carry both directions apart.
pub fn check_endpoint(endpoint: &str, with_credentials: bool) -> Result<(), String> {
    const EXPECTED: &str = "expected quic/<address>:<port> or tcp/127.0.0.1:<port>";
    let address =
        super::credentials::endpoint_address(endpoint).ok_or_else(|| EXPECTED.to_string())?;
    let loopback = address == "localhost"
        || address
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback());
    match (endpoint.split_once('/').map(|(p, _)| p), with_credentials) {
        (Some("quic"), true) => Ok(()),
        (Some("quic"), false) => Err(
            "a quic/ endpoint needs credentials: --keys DIR, the folder `quadswarm keys` wrote \
             for this machine"
                .into(),
        ),
        (Some("tcp"), false) if loopback => Ok(()),
        (Some("tcp"), false) => Err(format!(
            "plain TCP on {address} could be reached by anyone on the network, who could then \
             start runs and read them: use quic/{address}:<port> with --keys DIR (made by \
             `quadswarm keys`), or tcp/127.0.0.1 for hosts on this machine"
        )),
        (Some("tcp"), true) => {
            Err("credentials are for quic/ endpoints: use quic/ instead of tcp/".into())
        }
        (Some("tls"), _) => Err(format!(
            "Zenoh's tls/ links drop under a run's traffic (zenoh 1.10.2): use \
             quic/{address}:<port>, the same TLS 1.3 with certificates, over QUIC"
        )),
        _ => Err(EXPECTED.into()),
    }
}

/// TLS 1.3 on every link (QUIC's): the peer's certificate must chain to the deployment's authority, both
/// ways (mutual), and a host's certificate must name the address it is reached at.
fn secure(c: &mut zenoh::Config, creds: &Credentials, host: Option<&str>) -> zenoh::Result<()> {
    let path = |p: &std::path::Path| serde_json::to_string(&p.display().to_string());
    let (ca, cert, key) = (path(&creds.ca)?, path(&creds.cert)?, path(&creds.key)?);
    c.insert_json5("transport/link/tls/root_ca_certificate", &ca)?;
    c.insert_json5("transport/link/tls/listen_certificate", &cert)?;
    c.insert_json5("transport/link/tls/listen_private_key", &key)?;
    c.insert_json5("transport/link/tls/connect_certificate", &cert)?;
    c.insert_json5("transport/link/tls/connect_private_key", &key)?;
    c.insert_json5("transport/link/tls/enable_mtls", "true")?;
    c.insert_json5("transport/link/tls/verify_name_on_connect", "true")?;
    if let Some(name) = host {
        c.insert_json5("access_control", &host_access_control(name))?;
    }
    Ok(())
}

/// Zenoh's access control of host `name` (its configuration, as JSON). Denied by default;
/// the orchestrator ([`ORCHESTRATOR_CN`]) may query `qs/job/<name>` and use the run topics,
/// a host ([`HOST_CN`]) only the run topics.
pub fn host_access_control(name: &str) -> String {
    let all = [
        "put",
        "delete",
        "declare_subscriber",
        "query",
        "declare_queryable",
        "reply",
        "liveliness_token",
        "declare_liveliness_subscriber",
        "liveliness_query",
    ];
    serde_json::json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": [
            {
                "id": "run-topics",
                "messages": all,
                "flows": ["egress", "ingress"],
                "permission": "allow",
                "key_exprs": [format!("{RUN_PREFIX}/**")],
            },
            {
                "id": "jobs",
                "messages": ["query", "declare_queryable", "reply"],
                "flows": ["egress", "ingress"],
                "permission": "allow",
                "key_exprs": [format!("{JOB_PREFIX}/{name}")],
            },
        ],
        "subjects": [
            { "id": "orchestrator", "cert_common_names": [ORCHESTRATOR_CN] },
            { "id": "hosts", "cert_common_names": [HOST_CN] },
        ],
        "policies": [
            { "rules": ["run-topics", "jobs"], "subjects": ["orchestrator"] },
            { "rules": ["run-topics"], "subjects": ["hosts"] },
        ],
    })
    .to_string()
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
    fn plain_tcp_only_on_loopback_and_tls_only_with_credentials() {
        assert!(check_endpoint("tcp/127.0.0.1:7447", false).is_ok());
        assert!(check_endpoint("tcp/[::1]:7447", false).is_ok());
        assert!(check_endpoint("tcp/localhost:7447", false).is_ok());
        assert!(check_endpoint("quic/10.0.0.2:7447", true).is_ok());
        let e = check_endpoint("tcp/10.0.0.2:7447", false).unwrap_err();
        assert!(
            e.contains("quic/10.0.0.2") && e.contains("quadswarm keys"),
            "{e}"
        );
        assert!(check_endpoint("tcp/0.0.0.0:7447", false).is_err());
        assert!(check_endpoint("quic/10.0.0.2:7447", false).is_err());
        assert!(check_endpoint("tls/10.0.0.2:7447", true).is_err());
        assert!(check_endpoint("tcp/127.0.0.1:7447", true).is_err());
        assert!(check_endpoint("udp/127.0.0.1:7447", false).is_err());
    }

    #[test]
    fn a_queryable_declared_after_the_connection_is_reached() {
        let a = open(
            "peer",
            &["tcp/127.0.0.1:17447".into()],
            &[],
            Security::Loopback,
        )
        .unwrap();
        let b = open(
            "peer",
            &[],
            &["tcp/127.0.0.1:17447".into()],
            Security::Loopback,
        )
        .unwrap();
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
