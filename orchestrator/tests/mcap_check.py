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

Prints one JSON line: message counts per topic, the summary's message count, start_ns and the
number of messages validated per Foxglove topic.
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


def main(path):
    counts, last, validated = {}, {}, {}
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
            else:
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
            }
        )
    )


if __name__ == "__main__":
    try:
        main(sys.argv[1])
    except Fail as e:
        sys.exit(f"mcap_check.py: {e}")
