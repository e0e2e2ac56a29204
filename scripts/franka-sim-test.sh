#!/usr/bin/env bash
# The FR3 tests against franka-sim (a server that speaks the robot's own protocol, FCI
# v10, over a MuJoCo FR3): sets up target/franka-sim with franka-sim on first use, then
# runs the driver tests (franka/tests) and the agent test (nodes/tests/processes/fr3.rs).
# Exits 0 only when they pass; 2 when franka-sim cannot be installed here. The model
# is config/models/fr3/fr3v2.xml (mesh-less Menagerie FR3): nothing is downloaded.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/franka-sim
if ! "$venv/bin/python" -c "import franka_sim, zenoh, cbor2" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check franka-sim==1.1.7 eclipse-zenoh==1.10.2 cbor2==5.7.1 || exit 2
fi
"$venv/bin/python" -c "import franka_sim, zenoh, cbor2" || exit 2
if [ "${1:-}" = "--install-only" ]; then
  exit 0
fi
cargo test -p coop-franka --test against_franka_sim -- --test-threads 1
cargo test -p coop-nodes --test processes -- fr3 python_driver
