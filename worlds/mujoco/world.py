#!/usr/bin/env python3
"""coop's cell in MuJoCo, served over Zenoh as `sim world` serves coop's own world.

    world.py --job runs/NAME/NAME.world.json --cell C --listen tcp/127.0.0.1:7447 \
             [--prefix coop] [--seconds 30] [--brake-after 0.02]

The job is what `sim mjcf` writes beside the model: the MJCF file, the control period
and physics step, each arm's joint-name prefix, start joints and effort limits. Every
control period the world publishes each arm's `SimSensors` (CBOR: arm, time_ns, q, qd,
wrench) on `<prefix>/<cell>/sim/arm/<i>/sensors`, takes the newest `SimTorque` of each
arm from `.../torque` (refusing, and counting, a malformed, non-finite, wrongly sized,
another arm's or an out-of-order one: docs/hardware.md), and every `truth_every`
periods publishes its `WorldTruth` on `<prefix>/<cell>/sim/truth`
(docs/protocol.md). An arm is braked — frozen where it is — until its torques come,
and again when they stop for `--brake-after` s, as `sim world` brakes it.

The wrist wrench is what the box exerts on the tool, from MuJoCo's contacts between
the box and the tool's geoms: tool frame, moment about the tip (an ideal sensor).
The grippers are not modelled yet (docs/worlds.md): `gripper` is taken and
reported as `gripper_closed`, nothing closes.

Needs: mujoco, numpy, eclipse-zenoh (1.x), cbor2. Prints a JSON summary on exit.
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


class Arm:
    """One arm of the model: its joints' addresses, its tip site and tool geoms."""

    def __init__(self, model, index, spec):
        self.index = index
        prefix = spec["prefix"]
        joints = [model.joint(j) for j in range(model.njnt) if model.joint(j).name.startswith(prefix)]
        self.qpos = np.array([j.qposadr[0] for j in joints])
        self.dofs = np.array([j.dofadr[0] for j in joints])
        self.n = len(joints)
        if self.n != len(spec["q_start"]):
            raise SystemExit(f"{prefix}: {self.n} joints in the model, {len(spec['q_start'])} in the job")
        self.effort = np.array(spec["effort"], dtype=float)
        self.site = model.site(prefix + "tip").id
        self.geoms = {g for g in range(model.ngeom) if model.geom(g).name.startswith(prefix)}
        self.tau = np.zeros(self.n)
        self.applied = np.zeros(self.n)
        self.seq = 0
        self.last_at = None
        self.gripper_closed = False
        self.torques = 0
        self.refused = 0
        self.peak_applied = 0.0

    def take(self, msg):
        """A SimTorque, checked; False when refused."""
        try:
            t = [float(x) for x in msg["tau"]]
            ok = (
                msg["arm"] == self.index
                and len(t) == self.n
                and all(math.isfinite(x) for x in t)
                and msg["seq"] > self.seq
            )
        except (KeyError, TypeError, ValueError):
            ok = False
        if not ok:
            self.refused += 1
            return False
        self.tau[:] = t
        self.seq = msg["seq"]
        self.last_at = time.monotonic()
        self.torques += 1
        g = msg.get("gripper", "keep")
        if g == "close":
            self.gripper_closed = True
        elif g == "open":
            self.gripper_closed = False
        return True


def tool_wrench(model, data, arm, obj_geoms):
    """[f; m] the box exerts on the arm's tool: world frame, moment about the tip."""
    tip = data.site_xpos[arm.site]
    f = np.zeros(3)
    m = np.zeros(3)
    c6 = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        g1, g2 = c.geom1, c.geom2
        if g1 in arm.geoms and g2 in obj_geoms:
            sign = -1.0  # the force in c's frame acts on geom2 (the box): the tool feels its opposite
        elif g2 in arm.geoms and g1 in obj_geoms:
            sign = 1.0
        else:
            continue
        mujoco.mj_contactForce(model, data, k, c6)
        frame = c.frame.reshape(3, 3)
        fw = sign * frame.T @ c6[:3]
        f += fw
        m += np.cross(c.pos - tip, fw)
    return np.concatenate([f, m])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--job", required=True)
    p.add_argument("--cell", required=True)
    p.add_argument("--prefix", default="coop")
    p.add_argument("--listen", action="append", default=[])
    p.add_argument("--connect", action="append", default=[])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--brake-after", type=float, default=0.02)
    args = p.parse_args()

    job_path = pathlib.Path(args.job)
    job = json.loads(job_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    data = mujoco.MjData(model)
    period = job["control_period"]
    substeps = max(1, round(period / model.opt.timestep))
    arms = [Arm(model, i, a) for i, a in enumerate(job["arms"])]
    for a, spec in zip(arms, job["arms"]):
        data.qpos[a.qpos] = spec["q_start"]
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    obj_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj}
    support_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0}

    lock = threading.Lock()

    def on_torque(sample):
        try:
            msg = cbor2.loads(bytes(sample.payload.to_bytes()))
            i = int(msg["arm"])
        except Exception:  # a malformed message is refused, never applied
            i = None
        with lock:
            if i is None or not 0 <= i < len(arms):
                stats["refused_unknown"] += 1
                return
            arms[i].take(msg)

    stats = {"refused_unknown": 0}
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps(args.listen))
    config.insert_json5("connect/endpoints", json.dumps(args.connect))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    base = f"{args.prefix}/{args.cell}/sim"
    sub = session.declare_subscriber(f"{base}/arm/*/torque", on_torque)
    pubs = [session.declare_publisher(f"{base}/arm/{a.index}/sensors") for a in arms]
    truth_pub = session.declare_publisher(f"{base}/truth")

    start = time.monotonic()
    tick = start
    cycles = late = 0
    braked = [0] * len(arms)
    cycle_s = []
    while time.monotonic() - start < args.seconds:
        began = time.perf_counter()
        now = time.monotonic()
        with lock:
            live = [a.last_at is not None and now - a.last_at < args.brake_after for a in arms]
            for a, on in zip(arms, live):
                a.applied[:] = np.clip(a.tau, -a.effort, a.effort) if on else 0.0
                a.peak_applied = max(a.peak_applied, float(np.abs(a.applied).max()))
        data.qfrc_applied[:] = 0.0
        for a, on in zip(arms, live):
            data.qfrc_applied[a.dofs] = a.applied if on else data.qfrc_bias[a.dofs]
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            for i, (a, on) in enumerate(zip(arms, live)):
                if not on:
                    # Braked: frozen where it is.
                    data.qvel[a.dofs] = 0.0
        for i, on in enumerate(live):
            braked[i] += not on
        t_ns = time.monotonic_ns()
        wrenches = []
        for a, pub in zip(arms, pubs):
            h = tool_wrench(model, data, a, obj_geoms)
            r = data.site_xmat[a.site].reshape(3, 3)
            local = np.concatenate([r.T @ h[:3], r.T @ h[3:]])
            wrenches.append((h, local))
            pub.put(
                cbor2.dumps(
                    {
                        "arm": a.index,
                        "time_ns": t_ns,
                        "q": data.qpos[a.qpos].tolist(),
                        "qd": data.qvel[a.dofs].tolist(),
                        "wrench": local.tolist(),
                    }
                )
            )
        if cycles % job["truth_every"] == 0:
            resting = any(
                (c.geom1 in obj_geoms and c.geom2 in support_geoms)
                or (c.geom2 in obj_geoms and c.geom1 in support_geoms)
                for c in data.contact[: data.ncon]
            )
            q = data.xquat[obj]
            twist = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, obj, twist, 0)
            with lock:
                truth = {
                    "time_ns": t_ns,
                    "object_pose": {"position": data.xpos[obj].tolist(), "orientation": q.tolist()},
                    # MuJoCo gives [ω; v]; coop's twist is [v; ω].
                    "object_twist": twist[3:].tolist() + twist[:3].tolist(),
                    "arms": [
                        {
                            "q": data.qpos[a.qpos].tolist(),
                            "qd": data.qvel[a.dofs].tolist(),
                            "tau_command": a.tau.tolist(),
                            "tau_applied": a.applied.tolist(),
                            "grasp_wrench": h.tolist(),
                            "tool_wrench": local.tolist(),
                            "grasp_gap": 0.0,
                            "gripper_closed": a.gripper_closed,
                            "holding": bool(np.linalg.norm(h[:3]) > 0.0),
                        }
                        for a, (h, local) in zip(arms, wrenches)
                    ],
                    "object_resting": resting,
                }
            truth_pub.put(cbor2.dumps(truth))
        cycles += 1
        cycle_s.append(time.perf_counter() - began)
        tick += period
        delay = tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            late += 1
            tick = time.monotonic()  # late: do not try to catch up

    sub.undeclare()
    session.close()
    cycle_us = np.array(cycle_s) * 1e6
    with lock:
        print(
            json.dumps(
                {
                    "cycles": cycles,
                    "late": late,
                    "cycle_us_p50": float(np.percentile(cycle_us, 50)) if cycles else 0.0,
                    "cycle_us_p99": float(np.percentile(cycle_us, 99)) if cycles else 0.0,
                    "arms": [
                        {
                            "torques": a.torques,
                            "refused": a.refused,
                            "braked": b,
                            "peak_applied_nm": a.peak_applied,
                            "q": data.qpos[a.qpos].tolist(),
                        }
                        for a, b in zip(arms, braked)
                    ],
                    "object": data.xpos[obj].tolist(),
                    **stats,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
