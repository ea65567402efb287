"""Reads a run.mcap with the independent Python reader (the `mcap` package) and checks it.

Usage: python3 mcap_check.py RUN.mcap

Called by orchestrator/tests/mcap.rs, which compares what this prints with timeseries.csv.
Checks, failing with a message on the first problem:

- the summary, and the `quadswarm` metadata record's `start_ns`;
- every channel: message encoding `json`, schema encoding `jsonschema`, a JSON schema;
- quadswarm topics: log time = start_ns + round(t * 1e9), never decreasing; the first message
  of each validates against its own (strict) schema;
- Foxglove topics (schema name `foxglove.*`): *every* message validates against a strict
  version of the schema in the file (Foxglove's published one, which requires nothing and
  allows anything extra), with every property required and no other allowed, so that a
  misspelt or missing field fails too. The strict schema only adds constraints, so a message
  valid against it is valid against the published one; that one is checked on the first
  message of each channel and on any message that fails, to say which of the two it breaks
  (validating every message against both doubles the run time for nothing). Timestamps equal
  the log time; quaternions are unit.
- `/safety` (two UAVs or more): every message against the closest pair worked out here from
  the `/uav<i>/state` positions of its tick and the envelope radii the scene draws
  (`envelope/uav<i>`: half its sphere's size, rounded to the millimetre, so separations agree
  to 0.1 %): its separation is the least over every pair and its own pair's; its distance is
  its pair's; the depth is 0 exactly when the separation is at least 1; `overlapping` counts
  the UAVs in some pair below 1 (unless a pair is too near 1 to tell).

Prints one JSON line: message counts per topic, the summary's message count, start_ns, the
number of messages validated per Foxglove topic, and what the `/safety` check saw.
"""

import json
import math
import sys

from jsonschema import validators
from jsonschema.exceptions import best_match
from mcap.reader import make_reader


def strict(schema):
    """`schema` with every object's properties required and no others allowed."""
    s = dict(schema)
    if "properties" in s:
        s["properties"] = {k: strict(v) for k, v in s["properties"].items()}
        s["required"] = list(s["properties"])
        s["additionalProperties"] = False
    if "items" in s:
        s["items"] = strict(s["items"])
    return s


def validator(schema):
    cls = validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


class Fail(Exception):
    pass


def check(ok, what):
    if not ok:
        raise Fail(what)


def error_of(v, body):
    """The most relevant error of `body` against `v`, or None."""
    return best_match(v.iter_errors(body))


def raise_error(error, what):
    if error is not None:
        path = "/".join(str(p) for p in error.absolute_path)
        raise Fail(f"{what}: does not validate at /{path}: {error.message}")


def time_ns(t):
    return t["sec"] * 1_000_000_000 + t["nsec"]


def check_foxglove(name, body, log_time, what):
    if name == "foxglove.FrameTransform":
        check(time_ns(body["timestamp"]) == log_time, f"{what}: timestamp != log time")
        q = body["rotation"]
        norm = math.sqrt(sum(q[k] ** 2 for k in "xyzw"))
        check(abs(norm - 1.0) < 1e-9, f"{what}: |rotation| = {norm}")
    elif name == "foxglove.SceneUpdate":
        ids = [e["id"] for e in body["entities"]]
        check(len(ids) == len(set(ids)), f"{what}: entity ids repeat: {ids}")
        for e in body["entities"]:
            check(time_ns(e["timestamp"]) == log_time, f"{what}: {e['id']} timestamp")


ENVELOPE = "envelope/uav"

# Separations recomputed from radii rounded to the millimetre agree to this (relative).
ROUNDED = 1e-3


def separation(p, q, a, b):
    return math.sqrt(sum(((p[k] - q[k]) / (a[k] + b[k])) ** 2 for k in range(3)))


def check_safety(safety, positions, radii):
    """Checks every `/safety` message (by log time) against `positions[log time][uav]`."""
    check(radii, "/safety: no envelope in the scene to check it against")
    uavs = sorted(radii)
    checked, least = 0, math.inf
    for time, (what, body) in sorted(safety.items()):
        at = positions.get(time, {})
        check(sorted(at) == uavs, f"{what}: states of {sorted(at)}, envelopes of {uavs}")
        a, b, s = body["pair_a"], body["pair_b"], body["separation"]
        check(a < b and a in radii and b in radii, f"{what}: pair {a}, {b}")
        pairs = {
            (i, j): separation(at[i], at[j], radii[i], radii[j])
            for i in uavs
            for j in uavs
            if i < j
        }
        near = lambda x, y: abs(x - y) <= ROUNDED * max(abs(y), 1.0)
        check(near(pairs[(a, b)], s), f"{what}: its pair is {pairs[(a, b)]} apart, not {s}")
        check(near(min(pairs.values()), s), f"{what}: {min(pairs.values())} is closer than {s}")
        d = math.dist(at[a], at[b])
        check(abs(body["distance"] - d) <= 1e-9 * max(d, 1.0), f"{what}: distance")
        check((body["depth"] > 0) == (s < 1) and body["depth"] >= 0, f"{what}: depth")
        if all(abs(v - 1.0) > ROUNDED for v in pairs.values()):
            over = {u for (i, j), v in pairs.items() if v < 1 for u in (i, j)}
            check(body["overlapping"] == len(over), f"{what}: {len(over)} overlap")
        checked += 1
        least = min(least, s)
    return {"messages": len(safety), "checked": checked, "min_separation": least}


def main(path):
    counts, last, validated = {}, {}, {}
    # For `/safety`: positions by log time and UAV, its messages, the envelopes' radii.
    positions, safety, radii = {}, {}, {}
    checkers = {}  # schema id -> (published, strict) validators
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        check(summary is not None and summary.statistics is not None, "no summary")
        meta = [m for m in reader.iter_metadata() if m.name == "quadswarm"]
        check(len(meta) == 1, "one `quadswarm` metadata record")
        start = int(meta[0].metadata["start_ns"])
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            what = f"{topic} #{message.sequence}"
            check(channel.message_encoding == "json", topic)
            check(schema.encoding == "jsonschema", topic)
            first = schema.id not in checkers
            if first:
                s = json.loads(schema.data)
                check(s.get("title") == schema.name, f"{topic}: schema title vs name")
                checkers[schema.id] = (validator(s), validator(strict(s)))
            published, strict_v = checkers[schema.id]
            body = json.loads(message.data)
            check(message.publish_time == message.log_time, f"{what}: publish time")
            check(message.log_time >= last.get(topic, -1), f"{what}: log time goes back")
            last[topic] = message.log_time
            if schema.name.startswith("foxglove."):
                error = error_of(strict_v, body)
                if topic not in counts or error is not None:
                    raise_error(error_of(published, body), f"{what} against {schema.name}")
                raise_error(error, f"{what} against {schema.name} with every property required")
                check_foxglove(schema.name, body, message.log_time, what)
                validated[topic] = validated.get(topic, 0) + 1
                if schema.name == "foxglove.SceneUpdate" and not radii:
                    for e in body["entities"]:
                        if e["id"].startswith(ENVELOPE) and e["spheres"]:
                            size = e["spheres"][0]["size"]
                            radii[int(e["id"][len(ENVELOPE) :])] = [size[k] / 2 for k in "xyz"]
            else:
                if schema.name == "quadswarm.PlantState":
                    positions.setdefault(message.log_time, {})[body["uav"]] = body["position"]
                elif topic == "/safety":
                    safety[message.log_time] = (what, body)
                want = start + round(body["t"] * 1e9)
                check(message.log_time == want, f"{what}: log time {message.log_time} != {want}")
                if topic not in counts:
                    # quadswarm schemas are strict already; one message each keeps this fast.
                    raise_error(error_of(published, body), f"{what} against {schema.name}")
            counts[topic] = counts.get(topic, 0) + 1
    print(
        json.dumps(
            {
                "counts": counts,
                "messages": summary.statistics.message_count,
                "start_ns": start,
                "validated": validated,
                "safety": check_safety(safety, positions, radii) if safety else None,
            }
        )
    )


if __name__ == "__main__":
    try:
        main(sys.argv[1])
    except Fail as e:
        sys.exit(f"mcap_check.py: {e}")
