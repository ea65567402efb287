"""An independent Zenoh client (eclipse-zenoh, not quadswarm's code) that tries to drive a
`quadswarm host` or read a run: each case opens its own session with the credentials it is
given (none, another authority's, a host's, the orchestrator's) and reports what happened as
one JSON line on stdout.

usage:
  zenoh_intruder.py job ENDPOINT HOST CASE [--keys DIR]   ask HOST for a job shaped by CASE
  zenoh_intruder.py listen ENDPOINT SECONDS [--keys DIR]  subscribe to everything for a while

A job case prints {"case", "opened", "error", "replies": [text, ...]}; listen prints
{"opened", "error", "samples", "keys"}.
"""

import json
import os
import sys
import time

import zenoh


def config(endpoint, keys):
    c = {
        "mode": "client",
        "connect": {"endpoints": [endpoint], "timeout_ms": 3000, "exit_on_failure": True},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }
    if keys:
        # The host's authority is trusted; a folder without cert.pem presents no certificate.
        tls = {"root_ca_certificate": f"{keys}/ca.crt", "verify_name_on_connect": False}
        if os.path.exists(f"{keys}/cert.pem"):
            tls.update(
                connect_certificate=f"{keys}/cert.pem",
                connect_private_key=f"{keys}/key.pem",
                enable_mtls=True,
            )
        c["transport"] = {"link": {"tls": tls}}
    return zenoh.Config.from_json5(json.dumps(c))


def job(run_id="py1", host="air1", scenario='name = "x"\n', deployment="", wait="block"):
    return json.dumps(
        {
            "run_id": run_id,
            "host": host,
            "scenario": scenario,
            "deployment": deployment,
            "wait": wait,
        }
    ).encode()


def payload(case, host, scenario, deployment):
    real = dict(host=host, scenario=scenario, deployment=deployment)
    cases = {
        # The job of the report that found the hole: a path out of the host's folder.
        "traversal": job(**{**real, "run_id": "../../../tmp/qs-pwned"}),
        "dotdot": job(**{**real, "run_id": ".."}),
        "slash": job(**{**real, "run_id": "a/b"}),
        "absolute": job(**{**real, "run_id": "/tmp/qs-pwned"}),
        "long": job(**{**real, "run_id": "a" * 10_000}),
        "malformed": b'{"run_id": "x", "host": ',
        "not_json": b"\x00\xff garbage",
        "other_host": job(**{**real, "host": "air2"}),
        "huge_scenario": job(**{**real, "scenario": "#" * (300 * 1024)}),
        "bad_scenario": job(**{**real, "scenario": 'name = "x"\n'}),
        "bad_deployment": job(**{**real, "deployment": "[[host]\nname = "}),
        "deployment_without_host": job(
            **{**real, "deployment": '[[host]]\nname = "ground"\n'}
        ),
        # The host as the deployment's first host, the orchestrator's own: it would run the
        # leader and every role not placed elsewhere.
        "host_first": job(
            **{
                **real,
                "deployment": '[[host]]\nname = "air1"\n\n[[host]]\nname = "ground"\n'
                'endpoint = "tcp/127.0.0.1:1"\nroles = ["agent:2"]\n',
            }
        ),
        "bad_wait": job(**{**real, "wait": "sleep 10; rm -rf /"}),
        "plain": job(**real),
    }
    return cases[case]


def main():
    args = sys.argv[1:]
    keys = None
    if "--keys" in args:
        i = args.index("--keys")
        keys = args[i + 1]
        del args[i : i + 2]
    what, endpoint = args[0], args[1]
    out = {"opened": False, "error": None}
    try:
        session = zenoh.open(config(endpoint, keys))
        out["opened"] = True
    except Exception as e:  # refused at the link: no certificate, or the wrong one
        out["error"] = str(e)
        print(json.dumps(out))
        return
    try:
        if what == "job":
            host, case = args[2], args[3]
            scenario = open(args[4]).read() if len(args) > 4 else 'name = "x"\n'
            deployment = open(args[5]).read() if len(args) > 5 else ""
            out["case"] = case
            replies = []
            for r in session.get(
                f"qs/job/{host}",
                payload=payload(case, host, scenario, deployment),
                timeout=3.0,
            ):
                if r.ok is not None:
                    replies.append(r.ok.payload.to_bytes().decode(errors="replace"))
                else:
                    replies.append("error: " + r.err.payload.to_bytes().decode(errors="replace"))
            out["replies"] = replies
        elif what == "listen":
            seconds = float(args[2])
            got = []
            sub = session.declare_subscriber("**", lambda s: got.append(str(s.key_expr)))
            live = session.liveliness().declare_subscriber("**", history=True)
            time.sleep(seconds)
            out["samples"] = len(got)
            out["keys"] = sorted(set(got))[:20]
            tokens = []
            while True:
                s = live.try_recv()
                if s is None:
                    break
                tokens.append(str(s.key_expr))
            out["tokens"] = tokens[:20]
            sub.undeclare()
        else:
            raise SystemExit(f"unknown command {what}")
    finally:
        session.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
