#!/usr/bin/env python3
"""franka-sim's FR3 server on loopback only, for coop's FR3 tests.

The package's own command (`run-franka-sim-server`) listens on every interface and
does not stop on SIGINT; this starts its server class bound to 127.0.0.1 (or --host),
without the gripper server, and stops it cleanly on SIGTERM. As the robot does, it
aborts a motion that breaks the FCI's limits (torque, torque rate, …) or loses
consecutive commands; --lenient only reports them. The FR3 model comes from
$FR3_MJCF, by default the mesh-less copy of MuJoCo Menagerie's fr3v2.xml that coop
ships in config/models/fr3/ (so nothing is downloaded).

    franka_sim_server.py [--host 127.0.0.1] [--port 1337] [--comm-constraints]
"""

import argparse
import os
import pathlib
import signal
import sys

HERE = pathlib.Path(__file__).resolve().parent
os.environ.setdefault("FR3_MJCF", str(HERE.parent / "config" / "models" / "fr3" / "fr3v2.xml"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=1337)
    parser.add_argument("--q0", default=None,
                        help="the arm's joint positions at start, comma-separated (default: "
                             "franka-sim's [0, 0, 0, -1.57, 0, 1.57, 0.785])")
    parser.add_argument("--lenient", action="store_true",
                        help="report broken limits and lost commands without aborting")
    args = parser.parse_args()

    from franka_sim import FrankaSimServer

    if args.q0:
        import franka_sim.mujoco_franka_sim as arm

        q0 = [float(x) for x in args.q0.split(",")]
        if len(q0) != 7:
            parser.error(f"--q0: 7 joint positions, got {len(q0)}")
        arm.ARM_INITIAL_Q[:] = q0

    server = FrankaSimServer(host=args.host, port=args.port, enable_vis=False,
                             enable_gripper=False,
                             enforce_comm_constraints=not args.lenient,
                             enforce_motion_limits=not args.lenient)

    def terminate(_signum, _frame):
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, terminate)
    print(f"franka-sim: FR3 on {args.host}:{args.port} (model {os.environ['FR3_MJCF']})",
          flush=True)
    try:
        server.start()
    except (SystemExit, KeyboardInterrupt):
        pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
