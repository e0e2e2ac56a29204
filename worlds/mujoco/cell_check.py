#!/usr/bin/env python3
"""A generated cell at rest in MuJoCo: the arms held where they start, the box left
to its support.

Reads one JSON object on stdin:
  {"mjcf": "<mujoco …>", "arms": [{"prefix": "arm0_", "q": […]}, …], "seconds": 1.0}
holds each arm at its q (its joints' bias forces applied as torques, less a weightless
gripper's gravity compensation: the arm is held by exactly what holds it still), steps MuJoCo for `seconds`, and prints one JSON
object: each arm's tip site at the start (`tips`: pos, xmat), the box's pose at the
start and at the end (`object_start`, `object_end`: pos, quat w x y z), and the
largest speed of any arm joint over the run.

Needs: mujoco, numpy (the venv of scripts/franka-sim-test.sh has both).
"""

import json
import sys

import mujoco
import numpy as np


def main() -> None:
    job = json.load(sys.stdin)
    model = mujoco.MjModel.from_xml_string(job["mjcf"])
    data = mujoco.MjData(model)
    dofs = []
    for arm in job["arms"]:
        names = [
            model.joint(j).name
            for j in range(model.njnt)
            if model.joint(j).name.startswith(arm["prefix"])
            # The arm's own joints, not its gripper's (mount, fingers).
            and not model.joint(j).name.startswith((arm["prefix"] + "finger_", arm["prefix"] + "grasp_"))
        ]
        if len(names) != len(arm["q"]):
            sys.exit(f"{arm['prefix']}: {len(names)} joints in the model, {len(arm['q'])} positions")
        for name, q in zip(names, arm["q"]):
            j = model.joint(name)
            data.qpos[j.qposadr[0]] = q
            dofs.append(j.dofadr[0])
    # The grippers' compliant mounts locked, as the spring world has them (a palm
    # settling on its springs would shake the arm it hangs on).
    for j in range(model.njnt):
        if "_grasp_" in model.joint(j).name:
            model.dof_armature[model.joint(j).dofadr[0]] = 1.0e5
    mujoco.mj_forward(model, data)
    obj = model.body("object")
    start = {"pos": data.xpos[obj.id].tolist(), "quat": data.xquat[obj.id].tolist()}
    tips = []
    for arm in job["arms"]:
        s = model.site(arm["prefix"] + "tip").id
        tips.append({"pos": data.site_xpos[s].tolist(), "xmat": data.site_xmat[s].tolist()})
    fastest = 0.0
    for _ in range(int(round(job["seconds"] / model.opt.timestep))):
        data.qfrc_applied[:] = 0.0
        # Less what MuJoCo gives a weightless gripper already (gravcomp).
        data.qfrc_applied[dofs] = data.qfrc_bias[dofs] - data.qfrc_gravcomp[dofs]
        mujoco.mj_step(model, data)
        fastest = max(fastest, float(np.abs(data.qvel[dofs]).max()))
    end = {"pos": data.xpos[obj.id].tolist(), "quat": data.xquat[obj.id].tolist()}
    json.dump(
        {"tips": tips, "object_start": start, "object_end": end, "arm_speed_max": fastest},
        sys.stdout,
    )


if __name__ == "__main__":
    main()
