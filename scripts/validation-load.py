#!/usr/bin/env python3
"""Does validating tasks cost the control loop? Two `sim launch` runs of
two-arm-pick-place (30 s each, same build): one as shipped, one while this script
submits a 10-waypoint task (a tour over the table, held at its end: `place` false)
five times a second over the coordinator's Zenoh queryable with stock `zenoh` and
`cbor2` — each is fully validated on the coordinator's validation thread (inverse
kinematics every 5 mm for both arms), then queued or refused `queue_full`. Prints
the loop latency and missed deadlines of both. The numbers go into
docs/performance.md.

    pip install eclipse-zenoh cbor2
    python3 scripts/validation-load.py [--sim target/debug/sim] [--seconds 30]
"""
import argparse
import json
import math
import re
import subprocess
import threading
import time
from pathlib import Path

import cbor2
import zenoh

ap = argparse.ArgumentParser()
ap.add_argument("--sim", default="target/release/sim")
ap.add_argument("--seconds", type=float, default=30.0)
ap.add_argument("--rate", type=float, default=5.0, help="submissions per second")
a = ap.parse_args()
scenario = "config/scenarios/two-arm-pick-place.toml"


def tour():
    poses = []
    for k in range(10):
        t = k * 0.6
        yaw = 0.4 * math.sin(t)
        poses.append({
            "position": [0.45 + 0.12 * math.cos(t), 0.05 * math.sin(t), 0.40],
            "orientation": [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
        })
    return {"version": 1, "carry": poses, "place": False}


def launch(out, load):
    cmd = [a.sim, "launch", scenario, "--no-record", "--out", out, "--duration", str(a.seconds)]
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    endpoint = None
    for line in p.stderr:
        m = re.search(r"--connect (\S+)", line)
        if m:
            endpoint = m.group(1)
            break
    counts = {"accepted": 0, "refused": 0, "sent": 0}
    stop = threading.Event()

    def submit():
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        z = None
        for _ in range(50):  # the coordinator listens once it has started
            try:
                z = zenoh.open(conf)
                break
            except zenoh.ZError:
                time.sleep(0.2)
        with z:
            time.sleep(3.0)
            payload = cbor2.dumps(tour())
            while not stop.is_set():
                for reply in z.get("coop/two-arm-pick-place/task", payload=payload, timeout=5.0):
                    if reply.ok is not None:
                        r = cbor2.loads(reply.ok.payload.to_bytes())
                        counts[r["outcome"]] += 1
                counts["sent"] += 1
                time.sleep(1.0 / a.rate)

    t = threading.Thread(target=submit) if load and endpoint else None
    if t:
        t.start()
    for _ in p.stderr:
        pass
    p.wait()
    stop.set()
    if t:
        t.join()
    m = json.loads((Path(out) / "metrics.json").read_text())
    return m, counts


rows = []
for name, load in (("as shipped", False), (f"validating {a.rate:g} tasks/s", True)):
    m, c = launch(f"runs/validation-load-{int(load)}", load)
    rows.append((name, m["loop_latency_p50_us"], m["loop_latency_p99_us"],
                 m["loop_latency_p999_us"], m["missed_deadline_fraction"], c))
print(f"{'run':<24} {'p50 µs':>8} {'p99 µs':>8} {'p99.9 µs':>9} {'missed':>8}  submissions")
for name, p50, p99, p999, missed, c in rows:
    subs = f"{c['sent']} sent, {c['accepted']} accepted, {c['refused']} refused" if c["sent"] else "-"
    print(f"{name:<24} {p50:8.0f} {p99:8.0f} {p999:9.0f} {missed * 100:7.2f} %  {subs}")
