#!/usr/bin/env python3
"""coop's cell in MuJoCo, served over Zenoh as `sim world` serves coop's own world.

    world.py --job runs/NAME/NAME.world.json --cell C --listen tcp/127.0.0.1:7447 \
             [--prefix coop] [--seconds 30] [--brake-after 0.02] [--rt-priority 20] \
             [--physics-step 0.001] [--grasp contact|spring] [--summary FILE] [--trace FILE]

The job is what `sim mjcf` writes beside the model: the MJCF file, the control
period, the grasp's capture distance, stiffness and damping, the fingers, the
sensors' imperfections, whether the box starts held, and each arm's joint-name
prefix, start joints, effort limits and tool. Every control period the world
publishes each arm's `SimSensors` (CBOR: arm, time_ns, q, qd, wrench) on
`<prefix>/<cell>/sim/arm/<i>/sensors`, takes each arm's `SimTorque`s from
`.../torque` (refusing, and counting, a malformed, non-finite, wrongly sized, another
arm's or an out-of-order one: docs/hardware.md), and every `truth_every` periods
publishes its `WorldTruth` on `<prefix>/<cell>/sim/truth` (docs/protocol.md). Its
schedule is `sim world`'s (sim/src/world_core.rs): the sensors go out at a period's
start; the physics steps before a torque's arrival run with the old torques, the
rest with the new; the period ends once every arm that is not braked answered, or at
its deadline (one physics step before its end). An arm is braked — held where it is
— until its torques come, and again when they stop for `--brake-after` s.

The wrist wrench is MuJoCo's force/torque sensor between the last link and the
massless tool body, turned into what the box exerts on the tool (tool frame, moment
about the tip), the gripper's weight taken out, the scenario's `[sensors]` applied.
A closed gripper holds the box by its fingers' friction (`--grasp contact`, the
default: sim/src/mjcf/fingers.rs), or, closing within the capture distance, by
coop's grasp spring (`--grasp spring`: the scenario's `[grasp]` stiffness and
damping, grasp-frame axes, as sim/src/world.rs has it) applied to the tool and,
opposite, to the box at every physics step; opening lets go. The world reads
MuJoCo's contacts every truth period: the grasps' true wrenches, each arm's slip and
the collisions go into the truth and the summary (docs/worlds.md).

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


# A braked joint's inertia, kg·m² (or kg): what no load in the cell accelerates.
BRAKE_ARMATURE = 1.0e5


class Arm:
    """One arm of the model: its joints' addresses, its tip site and tool geoms."""

    def __init__(self, model, index, spec):
        self.index = index
        prefix = spec["prefix"]
        fingers = {prefix + "finger_a", prefix + "finger_b"}
        # The arm's own joints: not the gripper's (its compliant mount, its fingers).
        gripper = (prefix + "finger_", prefix + "grasp_")
        joints = [
            model.joint(j) for j in range(model.njnt)
            if model.joint(j).name.startswith(prefix) and not model.joint(j).name.startswith(gripper)
        ]
        # Slices where the joints are consecutive (an arm's chain is): numpy's basic
        # indexing gives views, ten times cheaper than an index array's copies.
        self.qpos = contiguous([j.qposadr[0] for j in joints])
        self.dofs = contiguous([j.dofadr[0] for j in joints])
        self.n = len(joints)
        if self.n != len(spec["q_start"]):
            raise SystemExit(f"{prefix}: {self.n} joints in the model, {len(spec['q_start'])} in the job")
        self.effort = np.array(spec["effort"], dtype=float)
        self.site = model.site(prefix + "tip").id
        self.pad = model.geom(prefix + "pad").id
        self.tool = model.body(prefix + "tool").id
        self.offset = None  # the grasp frame in the box's frame, while held
        # The fingers: actuators, joints' qpos addresses, pads; their bodies (whose
        # weight the sensor reads, compensated as a gripper's known mass is).
        self.finger_act = [model.actuator(n).id for n in sorted(fingers)]
        self.finger_qpos = [model.joint(n).qposadr[0] for n in sorted(fingers)]
        # The compliant mount's joints: positions (the trace's), velocities.
        mount = [model.joint(prefix + "grasp_" + n) for n in ("x", "y", "z", "rx", "ry", "rz")]
        self.mount = [j.qposadr[0] for j in mount]
        self.mount_dofs = [j.dofadr[0] for j in mount]
        self.finger_pads = [model.geom(n + "_pad").id for n in sorted(fingers)]
        # Every body behind the sensor (the palm, the fingers): the sensor reads their
        # weight, which the driver takes out.
        self.gripper_bodies = [
            b for b in range(model.nbody) if b != self.tool and self._under(model, b, self.tool)
        ]
        # What of them weighs on the sensor: not a gripper the model compensates for
        # gravity (`gravcomp`, one the arm's model has no tool to take it from).
        self.gripper_masses = (model.body_mass * (1.0 - model.body_gravcomp))[self.gripper_bodies]
        self.gripper_mass = float(self.gripper_masses.sum())
        self.gripper_weight = self.gripper_mass * np.array(model.opt.gravity)
        self._views = None
        self.pad_normal = [0.0, 0.0]  # each pad's normal force on the box, N
        self.touching = False  # both pads press on the box
        self.contact_wrench = np.zeros(6)  # the box on the tool through the pads
        self.slip_ref = None  # the tool in the box's frame when the pads took hold
        self.slip_max = 0.0
        self.force = model.sensor(prefix + "force").adr[0]
        self.torque = model.sensor(prefix + "torque").adr[0]
        self.armature = model.dof_armature[self.dofs].copy()
        self.tau = np.zeros(self.n)
        self.applied = np.zeros(self.n)
        # The actuators as the scenario's [plant] has them: a first-order lag behind
        # the (saturated) command, and a ripple that scales it with the joint angle.
        act = spec.get("actuation", {})
        self.lag_s = float(act.get("lag_s", 0.0))
        self.ripple = float(act.get("ripple", 0.0))
        self.ripple_periods = float(act.get("ripple_periods", 0.0))
        self.motor = np.zeros(self.n)
        self.imperfect = self.lag_s > 0.0 or self.ripple != 0.0
        self._lag_step, self._lag_alpha = None, 1.0
        # The joints' friction as the scenario's [plant] gives it (viscous, Coulomb
        # through a smooth sign, breakaway), applied by the world in place of the
        # model's own approximation (`frictionloss`, a dry friction that sticks).
        self.friction = spec.get("friction")
        self.seq = 0
        self.last_at = None
        self.braked = True
        self.answered = False
        self.gripper_closed = False
        self.torques = 0
        self.refused = 0
        self.peak_applied = 0.0

    def actuated(self, data, step):
        """The torque the joints feel over the next `step` s: the applied command
        through the actuator's lag, times its ripple at the joints' angles."""
        if self.lag_s > 0.0:
            if self._lag_step != step:
                self._lag_step, self._lag_alpha = step, 1.0 - math.exp(-step / self.lag_s)
            self.motor += (self.applied - self.motor) * self._lag_alpha
        else:
            self.motor[:] = self.applied
        if self.ripple == 0.0:
            return self.motor
        return self.motor * (1.0 + self.ripple * np.sin(self.ripple_periods * data.qpos[self.qpos]))

    def views(self, data):
        """This arm's parts of `data`'s arrays, made once (MjData's arrays never move):
        its wrist sensor's force and torque, its tip site's position and axes, the
        bodies' centres of mass."""
        if self._views is None or self._views[0] is not data:
            s = data.sensordata
            self._views = (data, s[self.force : self.force + 3], s[self.torque : self.torque + 3],
                           data.site_xpos[self.site], data.site_xmat[self.site].reshape(3, 3), data.xipos)
        return self._views

    @staticmethod
    def _under(model, b, root):
        while b > 0:
            if b == root:
                return True
            b = model.body_parentid[b]
        return False

    @property
    def engaged(self):
        """The gripper holds the box: the spring is on, or both pads press on it."""
        return self.offset is not None or self.touching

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


def tool_wrench(model, data, arm):
    """[f; m] the box exerts on the arm's tool, in the tool frame, moment about the
    tip, as the wrist sensor has it: the opposite of what MuJoCo's sensor reads (what
    the last link exerts on the tool body and the gripper behind it), the gripper's
    weight (palm, fingers) taken out as a driver takes out a gripper's known mass
    (what is left of it is its inertia: 0.14 kg times its acceleration); a weightless
    gripper's (gravcomp) has none to take out."""
    _, force, torque, tip, axes, xipos = arm.views(data)
    out = np.empty(6)
    out[:3] = force
    out[3:] = torque
    if arm.gripper_mass != 0.0:
        # The gripper's weight w at its centre c, about the tip p: [w; (c − p) × w]
        # in the world's axes, both turned into the tool's by one product.
        w = arm.gripper_weight
        lever = arm.gripper_masses @ xipos[arm.gripper_bodies] / arm.gripper_mass - tip
        both = np.array([w, cross(lever, w)])
        out += (both @ axes).ravel()
    return -out


def cross_rows(a, b):
    """Row-wise a × b of two (n, 3) arrays (numpy's cross costs ten times more)."""
    return np.stack(
        [a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
         a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


class ContactMap:
    """Which geoms are which, for reading contacts in arrays: each pad's arm and
    finger, the box's geoms, the supports'."""

    def __init__(self, model, arms, obj_geoms, support_geoms):
        self.arm = np.full(model.ngeom, -1)
        self.finger = np.zeros(model.ngeom, dtype=int)
        for a in arms:
            for k, g in enumerate(a.finger_pads):
                self.arm[g], self.finger[g] = a.index, k
        self.obj = np.zeros(model.ngeom, dtype=bool)
        self.obj[list(obj_geoms)] = True
        self.support = np.zeros(model.ngeom, dtype=bool)
        self.support[list(support_geoms)] = True
        self.names = [model.geom(g).name or f"geom{g}" for g in range(model.ngeom)]


def read_contacts(data, arms, geoms, collisions, now_s):
    """One scan of MuJoCo's contacts: each arm's pads on the box (each pad's normal
    force, and the wrench the box exerts through them on the tool — tool frame,
    moment about the tip: the grasp's true wrench), and every other contact that is
    not the box on a support: a collision, noted in `collisions` by its pair of
    names (first and last time, periods, largest normal force)."""
    for a in arms:
        a.pad_normal = [0.0, 0.0]
        a.contact_wrench = np.zeros(6)
    n = data.ncon
    if n == 0:
        return
    con = data.contact
    g1, g2 = con.geom1[:n], con.geom2[:n]
    adr, dim = con.efc_address[:n], con.dim[:n]
    # Elliptic cones: each contact's forces in its frame are its first efc rows
    # (normal, two tangents, the torsion), what mj_contactForce returns.
    f_c = np.zeros((n, 4))
    for k in range(4):
        ok = (dim > k) & (adr >= 0)
        f_c[ok, k] = data.efc_force[adr[ok] + k]
    frames = con.frame[:n].reshape(n, 3, 3)  # rows: the normal (geom1 → geom2), tangents
    pad1, pad2 = geoms.arm[g1] >= 0, geoms.arm[g2] >= 0
    on_box = (pad1 & geoms.obj[g2]) | (pad2 & geoms.obj[g1])
    if on_box.any():
        fr = frames[on_box]
        # What the box exerts on the pad (mj's force is geom1's on geom2), world frame.
        sign = np.where(pad1[on_box], -1.0, 1.0)[:, None]
        f = sign * np.einsum("nij,ni->nj", fr, f_c[on_box, :3])
        t = sign * fr[:, 0, :] * f_c[on_box, 3:4]
        pad = np.where(pad1[on_box], g1[on_box], g2[on_box])
        arm_of, finger_of = geoms.arm[pad], geoms.finger[pad]
        pos = con.pos[:n][on_box]
        normal = f_c[on_box, 0]
        for a in arms:
            sel = arm_of == a.index
            if not sel.any():
                continue
            p = data.site_xpos[a.site]
            r = data.site_xmat[a.site].reshape(3, 3)
            force = f[sel].sum(axis=0)
            moment = (t[sel] + cross_rows(pos[sel] - p, f[sel])).sum(axis=0)
            a.contact_wrench = np.concatenate([r.T @ force, r.T @ moment])
            a.pad_normal = [float(normal[sel & (finger_of == k)].sum()) for k in (0, 1)]
    resting = (geoms.obj[g1] & geoms.support[g2]) | (geoms.obj[g2] & geoms.support[g1])
    for i in np.flatnonzero(~on_box & ~resting):
        pair = tuple(sorted((geoms.names[g1[i]], geoms.names[g2[i]])))
        entry = collisions.setdefault(pair, {"a": pair[0], "b": pair[1], "first_s": now_s, "last_s": -1.0,
                                             "periods": 0, "max_normal_n": 0.0})
        if entry["last_s"] != now_s:
            entry["periods"] += 1
        entry["last_s"] = now_s
        entry["max_normal_n"] = max(entry["max_normal_n"], float(f_c[i, 0]))


class Friction:
    """The arms' joint friction as the scenario's [plant] gives it, τ_f = F_v q̇ +
    (F_c + F_s exp(−(q̇/v_s)²)) tanh(q̇/ε) (sim/src/plant.rs's law), applied in place
    of the model's own approximation (`frictionloss`, a dry friction that sticks) as
    the joints' damping τ_f(q̇)/q̇, which MuJoCo integrates implicitly: its slope at
    rest, (F_c + F_s)/ε, would ring on a light joint as an explicit torque. All the
    arms' joints in one pass (a step's budget is tens of µs)."""

    def __init__(self, model, arms):
        specs = [(a, a.friction) for a in arms if a.friction is not None]
        every = np.arange(model.nv)
        self.dofs = np.concatenate([every[a.dofs] for a, _ in specs]) if specs else np.zeros(0, dtype=int)
        pick = lambda key: np.concatenate([np.asarray(f[key], dtype=float) for _, f in specs]) if specs else np.zeros(0)
        each = lambda key: np.concatenate([np.full(a.n, float(f[key])) for a, f in specs]) if specs else np.zeros(0)
        self.viscous, self.coulomb, self.stiction = pick("viscous"), pick("coulomb"), pick("stiction")
        self.eps, self.v_s = each("smoothing_velocity"), each("stribeck_velocity")
        model.dof_frictionloss[self.dofs] = 0.0

    def update(self, model, data):
        """The next step's damping, of the velocities it starts from."""
        if len(self.dofs) == 0:
            return
        qd = data.qvel[self.dofs]
        small = np.abs(qd) < 1e-9 * self.eps
        safe = np.where(small, 1.0, qd)
        sign_over_v = np.where(small, 1.0 / self.eps, np.tanh(safe / self.eps) / safe)
        dry = self.coulomb + self.stiction * np.exp(-((qd / self.v_s) ** 2))
        model.dof_damping[self.dofs] = self.viscous + dry * sign_over_v


def holding(data, dofs):
    """The joint torques that hold `dofs` still: their bias forces, less what MuJoCo
    already gives a weightless gripper (`gravcomp`)."""
    return data.qfrc_bias[dofs] - data.qfrc_gravcomp[dofs]


def lock_mounts(model, arms):
    """The spring holds the box by the tool body: the fingers' compliant mount is
    locked (its palm would ring on its springs, and the sensor with it)."""
    for a in arms:
        model.dof_armature[a.mount_dofs] = BRAKE_ARMATURE


def braked_step(model, data, arms, held):
    """One MuJoCo step with every arm braked at its `held` joint positions (their
    inertia raised already): gravity balanced, the positions restored after it."""
    mujoco.mj_step1(model, data)
    for a in arms:
        data.qfrc_applied[a.dofs] = holding(data, a.dofs)
    mujoco.mj_step2(model, data)
    for a, q in zip(arms, held):
        data.qpos[a.qpos] = q
        data.qvel[a.dofs] = 0.0


def settle_held(model, data, arms, seconds=0.5):
    """A scripted carry's box at rest in the closed fingers before the world serves
    (coop's own world starts it at rest in its springs): the arms braked, the
    grippers' mounts damped hard, `seconds` of physics, then the clock back to 0."""
    mounts = [d for a in arms for d in a.mount_dofs]
    damping = model.dof_damping[mounts].copy()
    model.dof_damping[mounts] = damping * 50.0
    for a in arms:
        model.dof_armature[a.dofs] = BRAKE_ARMATURE
    held = [data.qpos[a.qpos].copy() for a in arms]
    for _ in range(int(seconds / model.opt.timestep)):
        braked_step(model, data, arms, held)
    model.dof_damping[mounts] = damping
    for a in arms:
        model.dof_armature[a.dofs] = a.armature
    data.time = 0.0


def hold_by_contact(data, arm, obj, closed, min_normal):
    """The fingers driven to the gripper's command; whether both pads press on the
    box (each with at least `min_normal` N); and the slip: how far the tool has moved
    on the box since the pads took hold (the largest so far kept)."""
    target = closed if arm.gripper_closed else 0.0
    for u in arm.finger_act:
        data.ctrl[u] = target
    arm.touching = arm.gripper_closed and min(arm.pad_normal) >= min_normal
    if not arm.touching:
        arm.slip_ref = None
        return
    r_o = data.xmat[obj].reshape(3, 3)
    on_box = r_o.T @ (data.site_xpos[arm.site] - data.xpos[obj])
    if arm.slip_ref is None:
        arm.slip_ref = on_box
    arm.slip_max = max(arm.slip_max, float(np.linalg.norm(on_box - arm.slip_ref)))


class SensorModel:
    """The scenario's `[sensors]` (docs/scenarios.md) on what MuJoCo measures, in
    sim/src/sensors.rs's order: the wrist's first-order low-pass of the true wrench,
    the tool's weight (`tool_weight`), the zero's bias and random-walk drift, noise;
    the encoders' noise and resolution; the velocities' noise, or none
    (`joint_velocity = false`). Without a `[sensors]` section, ideal."""

    def __init__(self, spec, period, seed, tools, gravity):
        noise = spec.get("force_noise", [0.0, 0.0])
        self.noise = np.array([noise[0]] * 3 + [noise[1]] * 3)
        self.bias = np.array(spec.get("force_bias", [0.0] * 6), dtype=float)
        rate = spec.get("force_drift", [0.0, 0.0])
        self.walk = np.array([rate[0]] * 3 + [rate[1]] * 3) * math.sqrt(period)
        hz = spec.get("force_lowpass_hz", 0.0)
        self.alpha = 1.0 if hz <= 0.0 else period / (1.0 / (2.0 * math.pi * hz) + period)
        self.tool_weight = spec.get("tool_weight", False)
        self.encoder_noise = spec.get("encoder_noise", 0.0)
        self.resolution = spec.get("encoder_resolution", 0.0)
        self.joint_velocity = spec.get("joint_velocity", True)
        self.velocity_noise = spec.get("velocity_noise", 0.0)
        self.tools = tools
        self.gravity = np.asarray(gravity, dtype=float)
        # Each tool's weight (world axes) and centre of mass (tip frame), once.
        self.weights = [None if t is None else (self.gravity * t["mass"], np.asarray(t["com"], dtype=float))
                        for t in tools]
        self.rng = np.random.default_rng(seed)
        self.drift = [np.zeros(6) for _ in tools]
        self.filtered = [None for _ in tools]
        self.drifting = bool(self.walk.any())
        self.noisy = bool(self.noise.any())

    def read(self, arm, q, qd, wrench, r_tip):
        """What arm `arm`'s sensors report of the true q, q̇ and wrist wrench (tool
        frame), its tip turned by `r_tip` (world from tool)."""
        prev = self.filtered[arm]
        w = wrench if prev is None else prev + self.alpha * (wrench - prev)
        self.filtered[arm] = w
        if self.tool_weight and self.weights[arm] is not None:
            weight, com = self.weights[arm]
            f = weight @ r_tip  # r_tipᵀ weight
            w = w + np.concatenate([f, cross(com, f)])
        d = self.drift[arm]
        if self.drifting:
            d += self.walk * self.rng.standard_normal(6)
        w = w + self.bias + d
        if self.noisy:
            w += self.noise * self.rng.standard_normal(6)
        q = q.copy()
        if self.encoder_noise > 0.0:
            q += self.encoder_noise * self.rng.standard_normal(q.shape)
        if self.resolution > 0.0:
            q = np.round(q / self.resolution) * self.resolution
        if not self.joint_velocity:
            return q, EMPTY, w
        qd = qd.copy()
        if self.velocity_noise > 0.0:
            qd += self.velocity_noise * self.rng.standard_normal(qd.shape)
        return q, qd, w


EMPTY = np.zeros(0)


def contiguous(indices):
    """`indices` as a slice when they are consecutive, else as an index array."""
    if len(indices) and list(indices) == list(range(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return np.array(indices, dtype=int)


def cross(a, b):
    """a × b for 3-vectors (numpy's cross costs ten times more at this size)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def grip(model, data, arm, obj, obj_geom, capture):
    """The gripper's state on the box: a closed gripper whose pad is within `capture`
    m of the box takes hold where the tool is; an open one lets go."""
    if arm.gripper_closed and arm.offset is None:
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
        if arm.offset is None:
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
        "--grasp",
        choices=["contact", "spring"],
        default="contact",
        help="how a closed gripper holds the box: its fingers by contact (the default; "
        "docs/worlds.md), or coop's grasp spring (as coop's own world holds it)",
    )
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
    p.add_argument("--trace", default=os.environ.get("COOP_WORLD_TRACE"), help="(or COOP_WORLD_TRACE) write each period's grasp state here (JSON lines: time, per arm its joints and applied torques, the "
                   "wrench through the pads and as measured, the mount's deflection, the slip)")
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
    by_contact = args.grasp == "contact"
    fingers = job["fingers"]
    # Both pads press with at least a quarter of the grip force: the fingers hold.
    min_normal = 0.25 * fingers["grip_force_n"]
    if job.get("start_held"):
        # A scripted carry: every gripper closed on the box where its tool is.
        for a in arms:
            a.gripper_closed = True
            if by_contact:
                data.qpos[a.finger_qpos] = fingers["touching"]
                data.ctrl[a.finger_act] = fingers["closed"]
            else:
                grip(model, data, a, obj, obj_geom, math.inf)
        if by_contact:
            settle_held(model, data, arms)
        mujoco.mj_forward(model, data)
    if not by_contact:
        lock_mounts(model, arms)
    support_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0}
    # The box on the floor is not on a support: it fell (a collision).
    supports = support_geoms - {model.geom("floor").id}
    collisions = {}
    geoms = ContactMap(model, arms, obj_geoms, supports)
    trace = open(args.trace, "w") if args.trace else None
    sensor = SensorModel(job.get("sensors", {}), period, job.get("seed", 1),
                         [a.get("tool") for a in job["arms"]], model.opt.gravity)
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
    friction = Friction(model, arms)
    friction.update(model, data)

    def integrate_until(steps):
        nonlocal done
        while done < steps:
            # Positions and velocities of this step first, so the spring and a braked
            # arm's hold are of the state they act on: the period's first step has
            # them from the period's mj_forward (its collisions are not found twice).
            if done > 0:
                mujoco.mj_step1(model, data)
            data.xfrc_applied[:] = 0.0
            for a in arms:
                # The actuator runs on while braked, as coop's world has it.
                tau = a.actuated(data, step) if a.imperfect else a.applied
                data.qfrc_applied[a.dofs] = holding(data, a.dofs) if a.braked else tau
                grasp.apply(model, data, a, obj)
            held = [(a, data.qpos[a.qpos].copy()) for a in arms if a.braked]
            mujoco.mj_step2(model, data)
            for a, q in held:
                # Braked: frozen where it is, whatever pulls on it (the box it holds).
                data.qpos[a.qpos] = q
                data.qvel[a.dofs] = 0.0
            friction.update(model, data)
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
        # The steps before its arrival ran with the old torques (at a 1 ms step, the
        # period's one step: a torque acts from the next period).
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
        # Whatever is still queued (a late period's, a burst's) is taken now: the
        # newest torques of each arm act, none waits behind its successors.
        while True:
            try:
                at, raw = inbox.get_nowait()
            except queue.Empty:
                break
            take(at, raw, next_start - period)
        started = time.monotonic()
        late = started - next_start
        if late > period:
            summary["late_cycles"] += 1
            summary["longest_stall_s"] = max(summary["longest_stall_s"], late)
        t0 = time.perf_counter()
        for a in arms:
            brake = a.last_at is None or started - a.last_at > args.brake_after
            if brake and not a.braked:
                summary["brake_events"] += 1
                gap = "none yet" if a.last_at is None else f"none for {1e3 * (started - a.last_at):.1f} ms"
                print(f"world.py: arm {a.index} braked at {started - began_at:.3f} s: torques {gap} (queued {inbox.qsize()}, seq {a.seq}, late {1e3*late:.1f} ms)", file=sys.stderr)
            a.braked = brake
            # A brake: joints that cannot accelerate (resetting the positions alone
            # would ratchet a box held by friction down, one step's sag at a time).
            model.dof_armature[a.dofs] = BRAKE_ARMATURE if brake else a.armature
            a.answered = False
            ratio = float(np.max(np.abs(a.tau) / a.effort))
            summary["peak_torque_ratio"] = max(summary["peak_torque_ratio"], ratio)
        if not by_contact:
            for a in arms:
                grip(model, data, a, obj, obj_geom, capture)
        mujoco.mj_forward(model, data)
        truth_now = cycles % job["truth_every"] == 0
        if truth_now:
            # The contacts at the truth's rate: the fingers' hold (a gripper takes far
            # longer to close), the slip, the collisions, the grasps' true wrenches.
            read_contacts(data, arms, geoms, collisions, started - began_at)
            if by_contact:
                for a in arms:
                    hold_by_contact(data, a, obj, fingers["closed"], min_normal)
        t_ns = time.monotonic_ns()
        if trace:
            trace.write(json.dumps({"t": started - began_at, "arms": [{
                "pads": a.contact_wrench.tolist(), "measured": tool_wrench(model, data, a).tolist(),
                "normal": a.pad_normal, "mount": data.qpos[a.mount].tolist(), "slip": a.slip_max,
                "braked": a.braked, "tip": data.site_xpos[a.site].tolist(),
                "q": data.qpos[a.qpos].tolist(), "tau": a.applied.tolist()} for a in arms],
                "box": data.xpos[obj].tolist()}) + "\n")
        wrenches = []
        for a, pub in zip(arms, pubs):
            measured = tool_wrench(model, data, a)
            r = data.site_xmat[a.site].reshape(3, 3)
            if truth_now:
                # The truth: through the pads (contact), or what the sensor reads (the
                # spring acts on the tool body alone).
                local = a.contact_wrench if by_contact else measured
                h = np.concatenate([r @ local[:3], r @ local[3:]])
                wrenches.append((h, local))
                summary["grasp_force_max_n"] = max(summary["grasp_force_max_n"], float(np.linalg.norm(h[:3])))
            q, qd, wrench = sensor.read(a.index, data.qpos[a.qpos], data.qvel[a.dofs], measured, r)
            pub.put(cbor2.dumps({
                "arm": a.index, "time_ns": t_ns, "q": q.tolist(), "qd": qd.tolist(), "wrench": wrench.tolist(),
            }))
        if truth_now:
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
    summary["grasp"] = args.grasp
    summary["slip_max_m"] = [a.slip_max for a in arms] if by_contact else []
    summary["collisions"] = sorted(collisions.values(), key=lambda c: c["first_s"])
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
        "grasp": args.grasp,
        "slip_max_m": summary["slip_max_m"],
        "collisions": summary["collisions"],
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
                "tau_applied": (holding(data, a.dofs) if a.braked else a.applied).tolist(),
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
