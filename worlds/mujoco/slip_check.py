#!/usr/bin/env python3
"""How hard the fingers must grip for the box not to slip: a scripted carry's box
held in the air by every arm's closed fingers, the arms braked (nothing moves but
the box, the fingers and their compliant mounts), for each grip force asked.

    slip_check.py --job runs/NAME/NAME.world.json --grip 10 12 15 [--seconds 1]

Prints one JSON object: the box's weight, N, the fingers' μ and count, the grip at
which Coulomb's law says the pads just hold it (`theory_n`: weight / (fingers × μ),
each pad pressing with the grip force), and per grip force how far the box slid in
the fingers over the run (`slip_m`, the largest of the arms' slips: how far each
tool moved on the box) and how far it fell (`drop_m`).

Needs: mujoco, numpy (the venv of scripts/franka-sim-test.sh).
"""

import argparse
import json
import pathlib

import mujoco
import numpy as np

import world


def hold(job_path, grip, seconds):
    """The box in the fingers at `grip` N each, braked arms, for `seconds`: the
    largest slip of any arm's tool on the box and the box's drop, m."""
    job = json.loads(job_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    model.opt.timestep = 0.001
    data = mujoco.MjData(model)
    arms = [world.Arm(model, i, a) for i, a in enumerate(job["arms"])]
    fingers = job["fingers"]
    for a, spec in zip(arms, job["arms"]):
        data.qpos[a.qpos] = spec["q_start"]
        data.qpos[a.finger_qpos] = fingers["touching"]
        data.ctrl[a.finger_act] = fingers["closed"]
        for u in a.finger_act:
            model.actuator_forcerange[u] = [-grip, grip]
        a.gripper_closed = True
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    obj_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj}
    geoms = world.ContactMap(model, arms, obj_geoms, set())
    # The grip builds up before the box is let go: it starts at rest in the fingers.
    world.settle_held(model, data, arms, 0.05)
    start = data.xpos[obj].copy()
    for a in arms:
        model.dof_armature[a.dofs] = world.BRAKE_ARMATURE
    held = [data.qpos[a.qpos].copy() for a in arms]
    for k in range(int(round(seconds / model.opt.timestep))):
        world.braked_step(model, data, arms, held)
        if k % 10 == 0:
            mujoco.mj_forward(model, data)
            world.read_contacts(data, arms, geoms, {}, data.time)
            for a in arms:
                world.hold_by_contact(data, a, obj, fingers["closed"], 0.0)
    return max(a.slip_max for a in arms), float(start[2] - data.xpos[obj][2])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--job", required=True)
    p.add_argument("--grip", type=float, nargs="+", required=True)
    p.add_argument("--seconds", type=float, default=1.0)
    args = p.parse_args()
    job_path = pathlib.Path(args.job)
    job = json.loads(job_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    mass = model.body_mass[model.body("object").id]
    weight = float(mass * np.linalg.norm(model.opt.gravity))
    count = 2 * len(job["arms"])
    mu = job["fingers"]["friction"]
    out = {"weight_n": weight, "friction": mu, "fingers": count, "theory_n": weight / (count * mu), "runs": []}
    for grip in args.grip:
        slip, drop = hold(job_path, grip, args.seconds)
        out["runs"].append({"grip_n": grip, "slip_m": slip, "drop_m": drop})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
