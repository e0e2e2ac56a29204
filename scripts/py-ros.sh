#!/usr/bin/env bash
# The Python environment of the ROS 2 tests (ros/tests): rosbags (an independent ROS 2
# serializer) and zenoh-ros2-sdk (a ROS 2 node over Zenoh that is not ours), in
# target/py-ros. Idempotent; exits non-zero when the packages cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/py-ros
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -c "import rosbags, zenoh_ros2_sdk" 2>/dev/null && exit 0
"$venv/bin/pip" install -q --disable-pip-version-check rosbags==0.11.9 zenoh-ros2-sdk==0.1.8
"$venv/bin/python" -c "import rosbags, zenoh_ros2_sdk"
