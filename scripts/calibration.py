#!/usr/bin/env python3
"""Each calibration of two-arm-uncalibrated against the world's truth, over seeds.

Runs `sim run config/scenarios/two-arm-uncalibrated.toml --no-record` once per seed
(its first tasks are `calibrate wrist`, a pick that holds the box, `calibrate
bases`, `calibrate payload`) and prints the table docs/calibration.md shows: each
estimate's error against the truth (`metrics.json`'s `calibration`) and each
procedure's duration (from its task's end and the one before).

    python3 scripts/calibration.py --sim target/debug/sim --seeds 1 2 3

Stock Python 3.11+ only (tomllib). Each run takes a few seconds.
"""

import argparse
import pathlib
import re
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from imperfections import run  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "config/scenarios/two-arm-uncalibrated.toml"


def run_seed(sim, seed, out):
    text = SCENARIO.read_text()
    text = re.sub(r"(?m)^seed = \d+$", f"seed = {seed}", text, count=1)
    return run(sim, text, out)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim", default=str(ROOT / "target/debug/sim"))
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    a = p.parse_args()
    print(
        "| seed | wrist bias, N · N·m (worst arm) | tool mass, % | tool com, mm "
        "| bases, mm · mrad | payload mass, % | payload com, mm | inertias, % "
        "| durations wrist · bases · payload, s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for seed in a.seeds:
        with tempfile.TemporaryDirectory() as d:
            m = run_seed(a.sim, seed, pathlib.Path(d))
        c = m.get("calibration")
        if c is None:
            sys.exit(f"seed {seed}: no calibration in metrics.json: {m.get('tasks')}")
        w, b, pl = c["wrist"], c["bases"][0], c["payload"]
        ends = [0.0] + [t["ended_s"] for t in m["tasks"]]
        # Tasks 1, 3, 4 are the calibrations; each starts when the one before ends.
        dur = [ends[1] - 0.5, ends[3] - ends[2], ends[4] - ends[3]]
        worst = lambda k: max(x[k] for x in w)
        print(
            f"| {seed} | {worst('bias_force_error_n'):.3f} · {worst('bias_moment_error_nm'):.4f} "
            f"| {100 * worst('tool_mass_error_rel'):.3f} | {1e3 * worst('tool_com_error_m'):.3f} "
            f"| {1e3 * b['position_error_m']:.4f} · {1e3 * b['rotation_error_rad']:.4f} "
            f"| {100 * pl['mass_error_rel']:.3f} | {1e3 * pl['com_error_m']:.2f} "
            f"| {100 * pl['inertia_error_rel']:.1f} "
            f"| {dur[0]:.1f} · {dur[1]:.1f} · {dur[2]:.1f} |"
        )


if __name__ == "__main__":
    main()
