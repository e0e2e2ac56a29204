#!/usr/bin/env python3
"""MuJoCo's view of a model coop generated: mass matrix, bias forces, tip Jacobians.

Reads one JSON object on stdin:
  {"mjcf": "<mujoco …>", "sites": ["arm0_tip", …], "states": [{"q": […], "qd": […]}, …]}
(q and qd over every joint of the model, in MuJoCo's order: the arms' joints in
their order), and prints one JSON object per state, in order, on one line:
  {"M": [[…]], "bias": […], "sites": [{"pos": […], "xmat": [9], "jacp": [[…]], "jacr": [[…]]}]}
M includes the joints' armature; bias is qfrc_bias = C(q, q̇) q̇ + g(q). The
cross-check (sim/tests/offline/mujoco_dynamics.rs) compares them with arm-dynamics.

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
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in job["sites"]]
    if any(s < 0 for s in sites):
        sys.exit(f"no site named {job['sites'][sites.index(-1)]}")
    nv = model.nv
    out = []
    for state in job["states"]:
        if len(state["q"]) != model.nq or len(state["qd"]) != nv:
            sys.exit(f"a state of {len(state['q'])} positions for a model of {model.nq}")
        data.qpos[:] = state["q"]
        data.qvel[:] = state["qd"]
        mujoco.mj_forward(model, data)
        m = np.zeros((nv, nv))
        mujoco.mj_fullM(model, m, data.qM)
        tips = []
        for s in sites:
            jacp = np.zeros((3, nv))
            jacr = np.zeros((3, nv))
            mujoco.mj_jacSite(model, data, jacp, jacr, s)
            tips.append(
                {
                    "pos": data.site_xpos[s].tolist(),
                    "xmat": data.site_xmat[s].tolist(),
                    "jacp": jacp.tolist(),
                    "jacr": jacr.tolist(),
                }
            )
        out.append({"M": m.tolist(), "bias": data.qfrc_bias.tolist(), "sites": tips})
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
