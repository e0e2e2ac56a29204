#!/usr/bin/env python3
"""What each kinematic imperfection of an uncalibrated cell does to its carry.

Runs two-arm-pick-place (both tasks: pick, carry 0.3 m turning 30°, place; and back)
with no imperfection, with each of two-arm-uncalibrated's `[plant]` errors alone,
and with all of them, and prints the table docs/control.md shows: the absolute
error as the controller measures it and as the world has it, the internal force as
measured and true, and how far from its goal each task placed the box.

    python3 scripts/imperfections.py --sim target/debug/sim

Stock Python 3.11+ only (tomllib). Every run is `sim run --no-record` (about 2 s).
"""

import argparse
import json
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
BASE = ROOT / "config/scenarios/two-arm-pick-place.toml"
UNCALIBRATED = ROOT / "config/scenarios/two-arm-uncalibrated.toml"


def plant_section(text):
    """two-arm-uncalibrated's `[plant]` lines, from `[plant]` to the end."""
    return text[text.index("\n[plant]") :]


def variants(plant):
    """(label, the `[plant]` text to append) for each imperfection alone, then all."""
    arms = re.findall(r"\[\[plant\.arms\]\][^\n]*\n((?:[a-z_]+ = [^\n]*\n)+)", plant)
    first = re.search(r"\[plant\]\n((?:[a-z_]+ = [^\n]*\n)+)", plant).group(1)
    scalar = dict(line.split(" = ", 1) for line in first.strip().splitlines())

    def arm_lines(key):
        out = ""
        for body in arms:
            lines = [l for l in body.splitlines() if l.startswith(key + " ")]
            out += "[[plant.arms]]\n" + "\n".join(lines) + "\n"
        return out

    yield "none (two-arm-pick-place)", ""
    yield "bases (≈2 mm, 1–2 mrad)", "[plant]\n" + arm_lines("base")
    yield "grasps (1 mm)", "[plant]\n" + arm_lines("grasp")
    yield "tool centres of mass (5 mm)", "[plant]\n" + arm_lines("tool_com")
    yield "tool masses (+10 %)", f"[plant]\ntool_mass_error = {scalar['tool_mass_error']}\n"
    yield (
        "payload (+20 % mass and inertia)",
        "[plant]\n"
        f"payload_mass_error = {scalar['payload_mass_error']}\n"
        f"payload_inertia_error = {scalar['payload_inertia_error']}\n",
    )
    yield "object pose (2 mm, 10 mrad)", f"[plant]\nobject = {scalar['object']}\n"
    yield "all (two-arm-uncalibrated)", plant


def run(sim, text, out, extra=()):
    """`sim run` of a scenario's `text` (`extra`: more arguments) into `out`; its
    metrics."""
    # Relative model paths resolve against the scenario's folder: keep it there.
    scenario = BASE.parent / f".imperfections-{out.name}.toml"
    scenario.write_text(text)
    try:
        subprocess.run(
            [sim, "run", str(scenario), "--no-record", "--out", str(out), *extra],
            check=True,
            capture_output=True,
        )
    finally:
        scenario.unlink()
    return json.loads((out / "metrics.json").read_text())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", default=str(ROOT / "target/debug/sim"))
    args = ap.parse_args()
    base = BASE.read_text()
    plant = plant_section(UNCALIBRATED.read_text())
    print(
        "| imperfection | absolute RMS, measured / true (mm) "
        "| internal force RMS, measured / true (N) | placed off, task 1 / 2 (mm, mrad) |"
    )
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, extra) in enumerate(variants(plant)):
            m = run(args.sim, base + "\n" + extra, pathlib.Path(tmp) / f"v{k}")
            placed = []
            for t in m["tasks"]:
                placed.append(
                    f"{t['place_position_error_m'] * 1e3:.2f}, "
                    f"{t['place_orientation_error_rad'] * 1e3:.2f}"
                )
            print(
                f"| {label} "
                f"| {m['absolute_position_rms_m'] * 1e3:.3f} / {m['object_position_rms_m'] * 1e3:.3f} "
                f"| {m['internal_force_rms_n']:.2f} / {m['internal_force_true_rms_n']:.2f} "
                f"| {' · '.join(placed)} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
