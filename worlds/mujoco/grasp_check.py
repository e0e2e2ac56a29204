#!/usr/bin/env python3
"""The MuJoCo world's grasp and wrist sensor, checked on a generated cell.

    grasp_check.py --job runs/NAME/NAME.world.json

Puts the arms where they start, closes every gripper with the capture distance
opened to 1 m (so each takes hold where its tool is), moves the box by `dx` m along
world y and turns it by `dth` rad about world z, then computes the grasp springs
once and reads the wrist sensors after MuJoCo's forward pass. Prints one JSON
object: per arm the spring's wrench on the tool and the sensor's (world frame,
moment about the tip), the box's move.

Needs: mujoco, numpy.
"""

import argparse
import json
import pathlib
import sys

import mujoco
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import world  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--job", required=True)
    p.add_argument("--dx", type=float, default=1e-3)
    p.add_argument("--dth", type=float, default=1e-3)
    args = p.parse_args()
    job_path = pathlib.Path(args.job)
    job = json.loads(job_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    data = mujoco.MjData(model)
    arms = [world.Arm(model, i, a) for i, a in enumerate(job["arms"])]
    world.lock_mounts(model, arms)
    # Braked arms: the gripper behind the sensor does not accelerate, so the sensor
    # reads the spring and the gripper's weight, which the world takes out.
    for a in arms:
        model.dof_armature[a.dofs] = world.BRAKE_ARMATURE
    for a, spec in zip(arms, job["arms"]):
        data.qpos[a.qpos] = spec["q_start"]
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    for a in arms:
        a.gripper_closed = True
        world.grip(model, data, a, obj, model.geom("object").id, 1.0)
    # The box's free joint: position, then quaternion (w x y z).
    j = model.joint("object")
    adr = j.qposadr[0]
    data.qpos[adr + 1] += args.dx
    turn = np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), args.dth)
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, turn, data.qpos[adr + 3 : adr + 7].copy())
    data.qpos[adr + 3 : adr + 7] = q
    mujoco.mj_forward(model, data)
    grasp = world.Spring(job["grasp_stiffness"], job["grasp_damping"])
    data.xfrc_applied[:] = 0.0
    springs = [grasp.apply(model, data, a, obj) for a in arms]
    mujoco.mj_forward(model, data)
    out = []
    for a, h in zip(arms, springs):
        local = world.tool_wrench(model, data, a)
        r = data.site_xmat[a.site].reshape(3, 3)
        sensed = np.concatenate([r @ local[:3], r @ local[3:]])
        out.append({"spring": h.tolist(), "sensor": sensed.tolist(), "held": a.engaged})
    json.dump({"arms": out}, sys.stdout)


if __name__ == "__main__":
    main()
