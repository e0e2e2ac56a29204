#!/usr/bin/env python3
"""coop's cell in MuJoCo, served over Zenoh as `sim world` serves coop's own world.

    world.py --job runs/NAME/NAME.world.json --cell C --listen tcp/127.0.0.1:7447 \
             [--prefix coop] [--seconds 30] [--brake-after 0.02] [--rt-priority 20] \
             [--physics-step 0.001] [--summary FILE]

The job is what `sim mjcf` writes beside the model: the MJCF file, the control
period, the grasp's capture distance, stiffness and damping, whether the box starts
held, and each arm's joint-name prefix, start joints and effort limits. Every
control period the world publishes each arm's `SimSensors` (CBOR: arm, time_ns, q, qd,
wrench) on `<prefix>/<cell>/sim/arm/<i>/sensors`, takes each arm's `SimTorque`s from
`.../torque` (refusing, and counting, a malformed, non-finite, wrongly sized, another
arm's or an out-of-order one: docs/hardware.md), and every `truth_every` periods
publishes its `WorldTruth` on `<prefix>/<cell>/sim/truth` (docs/protocol.md). Its
schedule is `sim world`'s (sim/src/world_core.rs): the sensors go out at a period's
start; the physics steps before a torque's arrival run with the old torques, the
rest with the new; the period ends once every arm that is not braked answered, or at
its deadline (one physics step before its end). An arm is braked — frozen where it
is — until its torques come, and again when they stop for `--brake-after` s.

The wrist wrench is MuJoCo's force/torque sensor between the last link and the
massless tool body, turned into what the box exerts on the tool: tool frame, moment
about the tip (an ideal sensor). A gripper that closes while its pad is within the
capture distance of the box holds it where it is with coop's grasp spring (the
scenario's `[grasp]` stiffness and damping, grasp-frame axes, as sim/src/world.rs
has it), applied to the tool and, opposite, to the box at every physics step;
opening lets go. Fingers that grasp by contact are not modelled yet
(docs/worlds.md).

Needs: mujoco, numpy, eclipse-zenoh (1.x), cbor2. Prints a JSON summary on exit.
"""

import argparse
import json
import math
import os
import pathlib
import queue
import signal
import sys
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
        self.pad = model.geom(prefix + "pad").id
        self.tool = model.body(prefix + "tool").id
        self.offset = None  # the grasp frame in the box's frame, while held
        self.force = model.sensor(prefix + "force").adr[0]
        self.torque = model.sensor(prefix + "torque").adr[0]
        self.tau = np.zeros(self.n)
        self.applied = np.zeros(self.n)
        self.seq = 0
        self.last_at = None
        self.braked = True
        self.answered = False
        self.gripper_closed = False
        self.torques = 0
        self.refused = 0
        self.peak_applied = 0.0

    @property
    def engaged(self):
        """The gripper holds the box."""
        return self.offset is not None

    def take(self, msg, now):
        """A SimTorque that arrived at `now` (monotonic s), checked; False when refused."""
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
        self.last_at = now
        self.answered = True
        self.torques += 1
        g = msg.get("gripper", "keep")
        if g == "close":
            self.gripper_closed = True
        elif g == "open":
            self.gripper_closed = False
        return True


def tool_wrench(data, arm):
    """[f; m] the box exerts on the arm's tool, in the tool frame, moment about the
    tip: the opposite of what the sensor reads (the force and torque its parent link
    exerts on the massless tool body)."""
    f = data.sensordata[arm.force : arm.force + 3]
    m = data.sensordata[arm.torque : arm.torque + 3]
    return -np.concatenate([f, m])


def cross(a, b):
    """a × b for 3-vectors (numpy's cross costs ten times more at this size)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def grip(model, data, arm, obj, obj_geom, capture):
    """The gripper's state on the box: a closed gripper whose pad is within `capture`
    m of the box takes hold where the tool is; an open one lets go."""
    if arm.gripper_closed and not arm.engaged:
        gap = mujoco.mj_geomDistance(model, data, arm.pad, obj_geom, capture, None)
        if gap < capture:
            # The grasp frame where the tool is, in the box's frame: position and
            # orientation (the tool body's frame is the tip's).
            r_o = data.xmat[obj].reshape(3, 3)
            inv = np.zeros(4)
            q = np.zeros(4)
            mujoco.mju_negQuat(inv, data.xquat[obj])
            mujoco.mju_mulQuat(q, inv, data.xquat[arm.tool])
            arm.offset = (r_o.T @ (data.site_xpos[arm.site] - data.xpos[obj]), q)
    elif not arm.gripper_closed:
        arm.offset = None


class Spring:
    """coop's grasp spring (sim/src/world.rs): f = K (p_g − p_e) + C (v_g − v_e),
    m = K_r e_r + C_r (ω_o − ω_e), gains on the grasp frame's axes."""

    def __init__(self, k, c):
        self.k = np.asarray(k, dtype=float)
        self.c = np.asarray(c, dtype=float)
        self.v_o = np.zeros(6)
        self.v_e = np.zeros(6)
        self.q_g = np.zeros(4)
        self.q_inv = np.zeros(4)
        self.q_err = np.zeros(4)
        self.e_r = np.zeros(3)
        self.r_g = np.zeros(9)
        # Equal gains on the three axes (the usual case) need no turn into the
        # grasp frame.
        self.isotropic = bool(
            np.all(self.k[:3] == self.k[0]) and np.all(self.k[3:] == self.k[3])
            and np.all(self.c[:3] == self.c[0]) and np.all(self.c[3:] == self.c[3])
        )

    def apply(self, model, data, arm, obj):
        """Applies it to the tool body at the tip and, opposite, to the box there;
        its wrench on the tool, world frame, moment about the tip."""
        if not arm.engaged:
            return np.zeros(6)
        p_e = data.site_xpos[arm.site]
        p_o = data.xpos[obj]
        r_o = data.xmat[obj].reshape(3, 3)
        p_g = p_o + r_o @ arm.offset[0]
        mujoco.mju_mulQuat(self.q_g, data.xquat[obj], arm.offset[1])
        mujoco.mju_negQuat(self.q_inv, data.xquat[arm.tool])
        mujoco.mju_mulQuat(self.q_err, self.q_g, self.q_inv)
        mujoco.mju_quat2Vel(self.e_r, self.q_err, 1.0)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, obj, self.v_o, 0)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, arm.site, self.v_e, 0)
        w_o, w_e = self.v_o[:3], self.v_e[:3]
        v_g = self.v_o[3:] + cross(w_o, p_g - p_o)
        k, c = self.k, self.c
        if self.isotropic:
            f = k[0] * (p_g - p_e) + c[0] * (v_g - self.v_e[3:])
            m = k[3] * self.e_r + c[3] * (w_o - w_e)
        else:
            # Gains on the grasp frame's axes: into it, scaled, back.
            mujoco.mju_quat2Mat(self.r_g, self.q_g)
            r_g = self.r_g.reshape(3, 3)
            f = r_g @ (k[:3] * (r_g.T @ (p_g - p_e)) + c[:3] * (r_g.T @ (v_g - self.v_e[3:])))
            m = r_g @ (k[3:] * (r_g.T @ self.e_r) + c[3:] * (r_g.T @ (w_o - w_e)))
        # xfrc_applied acts at each body's centre of mass.
        data.xfrc_applied[arm.tool, :3] += f
        data.xfrc_applied[arm.tool, 3:] += m + cross(p_e - data.xipos[arm.tool], f)
        data.xfrc_applied[obj, :3] -= f
        data.xfrc_applied[obj, 3:] -= m + cross(p_e - data.xipos[obj], f)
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
    p.add_argument("--summary", help="write sim world's summary (JSON) here at the end")
    p.add_argument(
        "--rt-priority",
        type=int,
        help="run on SCHED_FIFO at this priority (1–99), as sim world does; a warning when not permitted",
    )
    p.add_argument(
        "--physics-step",
        type=float,
        default=0.001,
        help="MuJoCo's step, s (default 1 ms, one per control period: at the scenario's 0.2 ms "
        "this Python world takes 0.9 ms a period and cannot keep 1 kHz; docs/worlds.md)",
    )
    args = p.parse_args()

    if args.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except (PermissionError, OSError) as e:
            print(f"world.py: SCHED_FIFO {args.rt_priority} not permitted ({e}): a normal process", file=sys.stderr)
    # MuJoCo's warnings go to this process's log, not to a MUJOCO_LOG.TXT in the
    # working directory.
    mujoco.set_mju_user_warning(lambda msg: print(f"world.py: MuJoCo: {msg}", file=sys.stderr))
    job_path = pathlib.Path(args.job)
    job = json.loads(job_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    data = mujoco.MjData(model)
    period = job["control_period"]
    model.opt.timestep = args.physics_step
    step = model.opt.timestep
    substeps = max(1, round(period / step))
    arms = [Arm(model, i, a) for i, a in enumerate(job["arms"])]
    for a, spec in zip(arms, job["arms"]):
        data.qpos[a.qpos] = spec["q_start"]
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    obj_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj}
    obj_geom = model.geom("object").id
    capture = job["capture_m"]
    grasp = Spring(job["grasp_stiffness"], job["grasp_damping"])
    if job.get("start_held"):
        # A scripted carry: every gripper closed on the box where its tool is.
        for a in arms:
            a.gripper_closed = True
            grip(model, data, a, obj, obj_geom, math.inf)
    support_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0}
    start_pos = data.xpos[obj].copy()

    # Zenoh's callbacks only queue; the main thread owns MuJoCo's data.
    inbox = queue.Queue()

    def on_torque(sample):
        inbox.put((time.monotonic(), bytes(sample.payload.to_bytes())))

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

    summary = {
        "cycles": 0, "late_cycles": 0, "longest_stall_s": 0.0, "object_travel_max_m": 0.0,
        "object_drop_max_m": 0.0, "grasp_force_max_n": 0.0, "brake_events": 0,
        "peak_torque_ratio": 0.0, "max_torque_step_ratio": 0.0, "torques_refused": 0,
    }
    # Steps of the current period taken (none is under way before the first).
    done = substeps

    def integrate_until(steps):
        nonlocal done
        while done < steps:
            # Positions and velocities of this step first, so the spring and a braked
            # arm's hold are of the state they act on.
            mujoco.mj_step1(model, data)
            data.xfrc_applied[:] = 0.0
            for a in arms:
                data.qfrc_applied[a.dofs] = data.qfrc_bias[a.dofs] if a.braked else a.applied
                grasp.apply(model, data, a, obj)
            held = [(a, data.qpos[a.qpos].copy()) for a in arms if a.braked]
            mujoco.mj_step2(model, data)
            for a, q in held:
                # Braked: frozen where it is, whatever pulls on it (the box it holds).
                data.qpos[a.qpos] = q
                data.qvel[a.dofs] = 0.0
            done += 1

    def take(at, raw, started):
        try:
            msg = cbor2.loads(raw)
            i = int(msg["arm"])
        except Exception:  # a malformed message is refused, never applied
            i = None
        if i is None or not 0 <= i < len(arms):
            summary["torques_refused"] += 1
            return
        a = arms[i]
        before = a.tau.copy()
        if not a.take(msg, at):
            summary["torques_refused"] += 1
            return
        # The steps before its arrival ran with the old torques.
        integrate_until(min(int((at - started) / step) + 1, substeps))
        if not a.braked:
            step_ratio = float(np.max(np.abs(a.tau - before) / a.effort))
            summary["max_torque_step_ratio"] = max(summary["max_torque_step_ratio"], step_ratio)
        a.applied[:] = np.clip(a.tau, -a.effort, a.effort)
        a.peak_applied = max(a.peak_applied, float(np.abs(a.applied).max()))

    # `sim launch` stops its children with SIGTERM: end at a period's boundary and
    # write the summary, as `sim world` does.
    stop = {"asked": False}

    def on_stop(_signum, _frame):
        stop["asked"] = True

    signal.signal(signal.SIGTERM, on_stop)
    signal.signal(signal.SIGINT, on_stop)
    began_at = time.monotonic()
    next_start = began_at
    cycles = 0
    cycle_s = []
    while time.monotonic() - began_at < args.seconds and not stop["asked"]:
        # Between periods: torques that come early wait for the period's start.
        while True:
            wait = next_start - time.monotonic()
            if wait <= 0:
                break
            try:
                at, raw = inbox.get(timeout=wait)
                take(at, raw, next_start - period)
            except queue.Empty:
                break
        started = time.monotonic()
        late = started - next_start
        if late > period:
            summary["late_cycles"] += 1
            summary["longest_stall_s"] = max(summary["longest_stall_s"], late)
        t0 = time.perf_counter()
        for a in arms:
            brake = a.last_at is None or started - a.last_at > args.brake_after
            summary["brake_events"] += int(brake and not a.braked)
            a.braked = brake
            a.answered = False
            ratio = float(np.max(np.abs(a.tau) / a.effort))
            summary["peak_torque_ratio"] = max(summary["peak_torque_ratio"], ratio)
        for a in arms:
            grip(model, data, a, obj, obj_geom, capture)
        mujoco.mj_forward(model, data)
        t_ns = time.monotonic_ns()
        wrenches = []
        for a, pub in zip(arms, pubs):
            local = tool_wrench(data, a)
            r = data.site_xmat[a.site].reshape(3, 3)
            h = np.concatenate([r @ local[:3], r @ local[3:]])
            wrenches.append((h, local))
            summary["grasp_force_max_n"] = max(summary["grasp_force_max_n"], float(np.linalg.norm(h[:3])))
            pub.put(cbor2.dumps({
                "arm": a.index, "time_ns": t_ns, "q": data.qpos[a.qpos].tolist(),
                "qd": data.qvel[a.dofs].tolist(), "wrench": local.tolist(),
            }))
        if cycles % job["truth_every"] == 0:
            truth_pub.put(cbor2.dumps(truth(model, data, obj, obj_geoms, support_geoms, arms, wrenches, t_ns)))
        cycle_s.append(time.perf_counter() - t0)
        # Collecting: until every arm that is not braked answered, or the deadline.
        done = 0
        deadline = started + period - min(step, period / 4)
        expecting = [a for a in arms if not a.braked]
        while expecting and not all(a.answered for a in expecting):
            wait = deadline - time.monotonic()
            if wait <= 0:
                break
            try:
                at, raw = inbox.get(timeout=wait)
                take(at, raw, started)
            except queue.Empty:
                break
        t1 = time.perf_counter()
        integrate_until(substeps)
        cycle_s[-1] += time.perf_counter() - t1
        p = data.xpos[obj]
        # MuJoCo resets a simulation whose accelerations blew up (and warns): that is
        # a divergence, as a non-finite box is.
        if not np.all(np.isfinite(p)) or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            raise SystemExit(f"world.py: the simulation diverged at {started - began_at:.3f} s")
        summary["object_travel_max_m"] = max(summary["object_travel_max_m"], float(np.linalg.norm(p - start_pos)))
        summary["object_drop_max_m"] = max(summary["object_drop_max_m"], float(start_pos[2] - p[2]))
        cycles += 1
        summary["cycles"] = cycles
        next_start = next_start + period if late <= period else time.monotonic()

    sub.undeclare()
    session.close()
    # Nothing is injected into the world's own traffic (as in `sim launch`'s world).
    summary["traffic"] = {"refused": summary["torques_refused"], "dropped_in": 0, "dropped_out": 0, "blacked_out": 0}
    if args.summary:
        pathlib.Path(args.summary).write_text(json.dumps(summary))
    cycle_us = np.array(cycle_s) * 1e6
    print(json.dumps({
        "cycles": cycles,
        "late": summary["late_cycles"],
        "cycle_us_p50": float(np.percentile(cycle_us, 50)) if cycles else 0.0,
        "cycle_us_p99": float(np.percentile(cycle_us, 99)) if cycles else 0.0,
        "arms": [{"torques": a.torques, "refused": a.refused, "peak_applied_nm": a.peak_applied,
                  "q": data.qpos[a.qpos].tolist()} for a in arms],
        "object": data.xpos[obj].tolist(),
        "torques_refused": summary["torques_refused"],
    }), flush=True)


def truth(model, data, obj, obj_geoms, support_geoms, arms, wrenches, t_ns):
    """The WorldTruth of now (docs/protocol.md)."""
    resting = any(
        (c.geom1 in obj_geoms and c.geom2 in support_geoms)
        or (c.geom2 in obj_geoms and c.geom1 in support_geoms)
        for c in data.contact[: data.ncon]
    )
    twist = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, obj, twist, 0)
    return {
        "time_ns": t_ns,
        "object_pose": {"position": data.xpos[obj].tolist(), "orientation": data.xquat[obj].tolist()},
        # MuJoCo gives [ω; v]; coop's twist is [v; ω].
        "object_twist": twist[3:].tolist() + twist[:3].tolist(),
        "arms": [
            {
                "q": data.qpos[a.qpos].tolist(),
                "qd": data.qvel[a.dofs].tolist(),
                "tau_command": a.tau.tolist(),
                "tau_applied": (data.qfrc_bias[a.dofs] if a.braked else a.applied).tolist(),
                "grasp_wrench": h.tolist(),
                "tool_wrench": local.tolist(),
                "grasp_gap": 0.0,
                "gripper_closed": a.gripper_closed,
                "holding": a.engaged,
            }
            for a, (h, local) in zip(arms, wrenches)
        ],
        "object_resting": resting,
    }


if __name__ == "__main__":
    main()
