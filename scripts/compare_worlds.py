#!/usr/bin/env python3
"""One scenario in both worlds, side by side: `sim launch FILE` in coop's world and
with `--world mujoco`, and the same table for each (docs/worlds.md).

    python3 scripts/compare_worlds.py config/scenarios/two-arm-pick-place.toml \
        [--sim target/release/sim] [--duration 30]

Prints a markdown table: tracking (the coordinator's absolute error, the object's
true error), the internal force measured and true, the peak torque against the
limits, the world's late periods, and per task its outcome, when it ended and where
it placed the box. Stock Python 3.11+ only; `--world mujoco` needs the Python of
scripts/franka-sim-test.sh (docs/worlds.md).
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent


def launch(sim, scenario, duration, out, world):
    cmd = [sim, "launch", str(scenario), "--quiet", "--no-record", "--duration", str(duration),
           "--out", str(out), "--world", world]
    run = subprocess.run(cmd, capture_output=True, text=True)
    metrics = out / "metrics.json"
    if not metrics.exists():
        sys.exit(f"{' '.join(cmd)} wrote no metrics:\n{run.stderr}")
    return json.loads(metrics.read_text())


def rows(m):
    r = m.get("run", m)
    true = r.get("internal_force_true_rms_n")
    out = {
        "absolute position RMS (mm)": f"{r['absolute_position_rms_m'] * 1e3:.3f}",
        "object position RMS, truth (mm)": f"{r['object_position_rms_m'] * 1e3:.3f}",
        "internal force RMS, measured / true (N)": f"{r['internal_force_rms_n']:.3f} / "
        + (f"{true:.3f}" if true is not None else "—"),
        "internal force max, measured (N)": f"{r['internal_force_max_n']:.2f}",
        "peak torque / limit": f"{r['peak_torque_ratio']:.3f}",
        "tripped": r.get("trip") or "no",
        "missed deadlines (agents)": str(m.get("missed_deadlines", "—")),
        "world periods late": str(m.get("world", {}).get("late_cycles", "—")),
    }
    for t in r.get("tasks", []):
        place = t.get("place_position_error_m")
        where = f", placed {place * 1e3:.3f} mm" if place is not None else ""
        out[f"task {t['id']}"] = f"{t['outcome']} at {t['ended_s']:.1f} s{where}"
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--sim", default=str(ROOT / "target/release/sim"))
    ap.add_argument("--duration", type=float, default=30.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        coop = rows(launch(args.sim, args.scenario, args.duration, pathlib.Path(tmp) / "coop", "coop"))
        mujoco = rows(launch(args.sim, args.scenario, args.duration, pathlib.Path(tmp) / "mujoco", "mujoco"))
    print(f"| {pathlib.Path(args.scenario).stem} | coop's world | MuJoCo |")
    print("|---|---|---|")
    for key in list(coop) + [k for k in mujoco if k not in coop]:
        print(f"| {key} | {coop.get(key, '—')} | {mujoco.get(key, '—')} |")


if __name__ == "__main__":
    main()
