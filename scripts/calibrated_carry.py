#!/usr/bin/env python3
"""Each imperfection of an uncalibrated cell, with and without the cell's calibration.

For two-arm-uncalibrated with no imperfection, with each of its `[plant]` errors
alone (as scripts/imperfections.py makes them), and with all of them:
  1. the scenario as shipped: its calibration tasks (wrist, bases, payload) write
     OUT/two-arm-uncalibrated.calibration.toml;
  2. its two carries alone, the controller uncalibrated;
  3. the same carries, the controller believing that file (`sim run --calibration`).
Prints the table docs/control.md shows: absolute error and internal force, measured
and true, before and after.

    python3 scripts/calibrated_carry.py --sim target/debug/sim

Stock Python 3.11+ only. Each variant takes a few seconds.
"""

import argparse
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from imperfections import plant_section, run, variants  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "config/scenarios/two-arm-uncalibrated.toml"
CARRIES = """[[tasks]]
at = 0.5
carry = [{ xyz = [0.60, 0.0, 0.35], rpy = [0.0, 0.0, 0.5235987755982988] }]

[[tasks]]
at = 8.0
carry = [{ xyz = [0.30, 0.0, 0.35] }]

"""


def carries_only(text):
    """The scenario with its two carries as its only tasks, 30 s long."""
    start = text.index("# The calibrations (docs/calibration.md)")
    end = text.index("# The UR5")
    text = text[:start] + CARRIES + text[end:]
    return text.replace("duration = 120.0", "duration = 30.0", 1)


def cells(m):
    return (
        f"{m['absolute_position_rms_m'] * 1e3:.3f} / {m['object_position_rms_m'] * 1e3:.3f} "
        f"| {m['internal_force_rms_n']:.2f} / {m['internal_force_true_rms_n']:.2f}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", default=str(ROOT / "target/debug/sim"))
    args = ap.parse_args()
    text = SCENARIO.read_text()
    plant = plant_section(text)
    base = text[: text.index("\n[plant]")]
    print(
        "| imperfection | uncalibrated: absolute RMS, measured / true (mm) | internal force "
        "RMS, measured / true (N) | calibrated: absolute RMS (mm) | internal force RMS (N) |"
    )
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, extra) in enumerate(variants(plant)):
            label = label.replace("two-arm-pick-place", "two-arm-uncalibrated's sensors only")
            full = base + "\n" + extra
            out = pathlib.Path(tmp) / f"v{k}"
            run(args.sim, full, out)
            calibration = out / "two-arm-uncalibrated.calibration.toml"
            before = run(args.sim, carries_only(full), pathlib.Path(tmp) / f"b{k}")
            after = run(
                args.sim,
                carries_only(full),
                pathlib.Path(tmp) / f"a{k}",
                ["--calibration", str(calibration)],
            )
            print(f"| {label} | {cells(before)} | {cells(after)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
