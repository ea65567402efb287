"""A Foxglove WebSocket viewer written from the published protocol (foxglove.sdk.v1), on the
`websockets` package only: nothing of quadswarm's or Foxglove's code.

Usage:
  python3 live_client.py watch PORT    connect, check, pause and resume the run; print a report
  python3 live_client.py stuck PORT    connect, subscribe to everything, then never read
  python3 live_client.py vanish PORT   connect, subscribe to everything, read briefly, vanish

Called by orchestrator/tests/live.rs. `watch` connects (retrying until the server is up),
checks the server's capabilities and advertised channels, subscribes to UAV 1's state and
transform and to the scene, decodes them, pauses the run (playback control), checks that no new
tick comes while paused, connects a second, late viewer that must get the scene at once, then
resumes and sees the ticks go on, then sets the player's speed to 1x and 4x and measures the
ticks per second at each. It prints one JSON line.
"""

import json
import os
import struct
import sys
import time

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"


def open_viewer(port, deadline):
    while True:
        try:
            return connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=[SUBPROTOCOL],
                max_size=None,
                open_timeout=2,
            )
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def handshake(ws):
    """serverInfo, then advertisements until every channel of the run is known."""
    info, channels = None, {}
    end = time.monotonic() + 10
    while time.monotonic() < end:
        msg = ws.recv(timeout=5)
        if isinstance(msg, bytes):
            continue
        m = json.loads(msg)
        if m["op"] == "serverInfo":
            info = m
        elif m["op"] == "advertise":
            for c in m["channels"]:
                channels[c["topic"]] = c
        if info and "/scene" in channels and "/reference" in channels:
            return info, channels
    raise SystemExit("no serverInfo and advertisements within 10 s")


def subscribe(ws, channels, topics, first_id=1):
    subs = {}
    for k, topic in enumerate(topics):
        subs[first_id + k] = topic
    ws.send(json.dumps({
        "op": "subscribe",
        "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()],
    }))
    return subs


def messages(ws, subs, seconds):
    """(topic, log_time, json) of every message in the next `seconds`; also playback states."""
    out, states = [], []
    end = time.monotonic() + seconds
    while True:
        left = end - time.monotonic()
        if left <= 0:
            return out, states
        try:
            msg = ws.recv(timeout=left)
        except TimeoutError:
            return out, states
        if not isinstance(msg, bytes):
            continue
        op = msg[0]
        if op == 1:  # message data: subscription id, log time, payload
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            out.append((subs[sub], log_time, json.loads(msg[13:])))
        elif op == 5:  # playback state: status, current time, speed, did seek, request id
            status, current, speed = struct.unpack_from("<BQf", msg, 1)
            states.append({"status": status, "current_time": current, "speed": speed})


def playback(ws, command, speed, request_id):
    """A playback control request: command (0 play, 1 pause), speed, no seek, request id."""
    rid = request_id.encode()
    ws.send(struct.pack("<BBfBQI", 3, command, speed, 0, 0, len(rid)) + rid)


def newest_tick(msgs):
    ticks = [m["tick"] for topic, _, m in msgs if topic == "/uav1/state"]
    return max(ticks) if ticks else None


def watch(port):
    ws = open_viewer(port, time.monotonic() + 30)
    info, channels = handshake(ws)
    report = {
        "capabilities": info.get("capabilities", []),
        "topics": sorted(channels),
        "encodings": sorted({c["encoding"] for c in channels.values()}),
        "schemas": {t: c["schemaName"] for t, c in channels.items()},
    }
    subs = subscribe(ws, channels, ["/uav1/state", "/uav1/transform", "/scene"])
    got, _ = messages(ws, subs, 1.0)
    states = {log: m for topic, log, m in got if topic == "/uav1/state"}
    matched = None
    for topic, log, m in got:
        if topic == "/uav1/transform" and log in states:
            ts = m["timestamp"]["sec"] * 1_000_000_000 + m["timestamp"]["nsec"]
            s = states[log]
            tr = m["translation"]
            matched = {
                "tick": s["tick"],
                "timestamp_is_log_time": ts == log,
                "translation_is_position": [tr["x"], tr["y"], tr["z"]] == s["position"],
            }
            break
    report["transform"] = matched
    scene = None
    for topic, log, m in got:
        if topic == "/scene" and log in states:
            ids = [e["id"] for e in m["entities"]]
            stamps = {e["timestamp"]["sec"] * 1_000_000_000 + e["timestamp"]["nsec"]
                      for e in m["entities"]}
            scene = {"tick": states[log]["tick"], "ids": ids, "stamps_are_log_time": stamps == {log}}
            break
    report["scene"] = scene
    report["messages_before_pause"] = len(got)

    playback(ws, 1, 1.0, "pause-1")
    settle, pstates = messages(ws, subs, 0.5)
    report["paused_state"] = pstates[-1] if pstates else None
    at_pause = newest_tick(got + settle)
    held, _ = messages(ws, subs, 1.5)
    report["ticks_while_paused"] = [m["tick"] for t, _, m in held if t == "/uav1/state"]
    report["tick_at_pause"] = at_pause

    late = open_viewer(port, time.monotonic() + 5)
    _, late_channels = handshake(late)
    late_subs = subscribe(late, late_channels, ["/scene"])
    t0 = time.monotonic()
    late_got, _ = messages(late, late_subs, 1.0)
    report["late_viewer_scene"] = bool(late_got) and late_got[0][0] == "/scene"
    report["late_viewer_wait_s"] = time.monotonic() - t0 if late_got else None
    late.close()

    playback(ws, 0, 1.0, "play-1")
    after, pstates = messages(ws, subs, 1.0)
    report["resumed_state"] = pstates[-1] if pstates else None
    report["tick_after_resume"] = newest_tick(after)

    # The player's speed reaches the run: ticks per second of wall-clock time at 1x, then 4x,
    # each over the second after its request has settled.
    rates = {}
    for speed in (1.0, 4.0):
        playback(ws, 0, speed, f"speed-{speed}")
        settle, pstates = messages(ws, subs, 0.3)
        t0, k0 = time.monotonic(), newest_tick(settle)
        window, _ = messages(ws, subs, 1.0)
        k1 = newest_tick(window)
        rates[str(speed)] = {
            "state_speed": pstates[-1]["speed"] if pstates else None,
            "ticks_per_s": (k1 - k0) / (time.monotonic() - t0) if k0 is not None and k1 else None,
        }
    report["speeds"] = rates
    ws.close()
    print(json.dumps(report))


def vanish(port):
    """Subscribes to everything, reads for half a second, and is gone without a goodbye."""
    ws = open_viewer(port, time.monotonic() + 30)
    _, channels = handshake(ws)
    subs = subscribe(ws, channels, sorted(channels))
    messages(ws, subs, 0.5)
    os._exit(0)


def stuck(port):
    ws = open_viewer(port, time.monotonic() + 30)
    _, channels = handshake(ws)
    subscribe(ws, channels, sorted(channels))
    # Never read again: the server's queue for this viewer fills and drops.
    time.sleep(600)


if __name__ == "__main__":
    {"watch": watch, "stuck": stuck, "vanish": vanish}[sys.argv[1]](int(sys.argv[2]))
