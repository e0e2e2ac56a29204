#!/usr/bin/env python3
"""An out-of-process coop driver in Python, written from docs/hardware.md alone.

It serves one arm to its coop agent over Zenoh exactly as `sim world` does: every
control period it publishes the arm's sensors (CBOR map: arm, time_ns, q, qd, wrench)
on `<prefix>/<cell>/sim/arm/<i>/sensors` and applies the newest torques it took from
`.../torque`. The "robot" here is a Franka FR3 simulated by MuJoCo (the mesh-less
Menagerie model coop ships), with gravity: the agent's torques must hold it up.

    driver.py --cell C --arm 0 --listen tcp/127.0.0.1:7500 [--seconds 10] \
              [--model config/models/fr3/fr3v2.xml] [--q0 0,0,0,-1.57,0,1.57,0.785]

Needs: eclipse-zenoh (1.x), cbor2, mujoco, numpy. Prints a JSON summary on exit.
"""

import argparse
import json
import math
import pathlib
import threading
import time

import cbor2
import mujoco
import numpy as np
import zenoh

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cell", required=True)
    p.add_argument("--arm", type=int, default=0)
    p.add_argument("--prefix", default="coop")
    p.add_argument("--listen", required=True, help="Zenoh endpoint the agent connects to")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz")
    p.add_argument("--model", default=str(ROOT / "config/models/fr3/fr3v2.xml"))
    p.add_argument("--q0", default="0,0,0,-1.57,0,1.57,0.785")
    args = p.parse_args()

    model = mujoco.MjModel.from_xml_path(args.model)
    model.opt.timestep = 1.0 / args.rate
    # The model's position actuators are not the robot's: torques only.
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    data = mujoco.MjData(model)
    n = 7
    data.qpos[:n] = [float(x) for x in args.q0.split(",")]
    mujoco.mj_forward(model, data)

    base = f"{args.prefix}/{args.cell}/sim/arm/{args.arm}"
    lock = threading.Lock()
    tau = np.zeros(n)
    got = {"torques": 0, "refused": 0, "last_seq": 0, "last_at": None, "peak_tau": 0.0}

    def on_torque(sample):
        try:
            msg = cbor2.loads(bytes(sample.payload.to_bytes()))
            t = [float(x) for x in msg["tau"]]
            ok = (msg["arm"] == args.arm and len(t) == n and all(math.isfinite(x) for x in t)
                  and msg["seq"] > got["last_seq"])
        except Exception:  # a malformed message is refused, never applied
            ok = False
        with lock:
            if not ok:
                got["refused"] += 1
                return
            tau[:] = t
            got["torques"] += 1
            got["last_seq"] = msg["seq"]
            got["last_at"] = time.monotonic()
            got["peak_tau"] = max(got["peak_tau"], max(abs(x) for x in t))

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps([args.listen]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    sub = session.declare_subscriber(f"{base}/torque", on_torque)
    pub = session.declare_publisher(f"{base}/sensors")

    period = 1.0 / args.rate
    start = time.monotonic()
    tick = start
    cycles = 0
    braked = 0
    while time.monotonic() - start < args.seconds:
        with lock:
            data.qfrc_applied[:n] = tau
            last_at = got["last_at"]
        # Like a robot: brakes on until torques come, and again when they stop
        # for 20 ms (the arm is frozen where it is, its sensors still reported).
        if last_at is not None and time.monotonic() - last_at < 0.02:
            mujoco.mj_step(model, data)
        else:
            data.qvel[:] = 0.0
            braked += 1
        msg = {
            "arm": args.arm,
            "time_ns": time.monotonic_ns(),
            "q": [float(x) for x in data.qpos[:n]],
            "qd": [float(x) for x in data.qvel[:n]],
            "wrench": [0.0] * 6,  # no wrist sensor on this one
        }
        pub.put(cbor2.dumps(msg))
        cycles += 1
        tick += period
        delay = tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            tick = time.monotonic()  # late: do not try to catch up

    sub.undeclare()
    session.close()
    with lock:
        got.pop("last_at")
        print(json.dumps({"cycles": cycles, "braked": braked,
                          "q": [float(x) for x in data.qpos[:n]], **got}), flush=True)


if __name__ == "__main__":
    main()
