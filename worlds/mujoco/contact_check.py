#!/usr/bin/env python3
"""What MuJoCo's contacts say of a cell posed still: each arm at the joints given,
the fingers open, one forward pass, the contacts read as the world reads them.

    contact_check.py --job runs/NAME/NAME.world.json < {"q": [[…arm 0…], […arm 1…]]}

Prints one JSON object: `collisions`, as the world's summary has them (every
contact but a pad on the box or the box on a support, by pair of geoms).

Needs: mujoco, numpy (the venv of scripts/franka-sim-test.sh).
"""

import argparse
import json
import pathlib
import sys

import mujoco

import world


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--job", required=True)
    args = p.parse_args()
    job_path = pathlib.Path(args.job)
    job = json.loads(job_path.read_text())
    q = json.load(sys.stdin)["q"]
    model = mujoco.MjModel.from_xml_path(str(job_path.parent / job["mjcf"]))
    data = mujoco.MjData(model)
    arms = [world.Arm(model, i, a) for i, a in enumerate(job["arms"])]
    for a, qa in zip(arms, q):
        data.qpos[a.qpos] = qa
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    obj_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj}
    supports = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0} - {model.geom("floor").id}
    collisions = {}
    world.read_contacts(data, arms, world.ContactMap(model, arms, obj_geoms, supports), collisions, 0.0)
    print(json.dumps({"collisions": sorted(collisions.values(), key=lambda c: (c["a"], c["b"]))}))


if __name__ == "__main__":
    main()
