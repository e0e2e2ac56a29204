"""A ROS 2 node that is not coop's: zenoh-ros2-sdk (ROS 2 over Zenoh, no ROS install).

It connects to coop-ros's ROS side, subscribes to each arm's joint states, /tf and
the task outcomes, publishes one goal pose once it hears the cell, and waits until
the goal's task ends (or the time is up). It prints one JSON line: what it heard.

usage: ros_node.py PORT NAMESPACE ARMS GOAL_X,GOAL_Y,GOAL_Z SECONDS MSG_DIR

The SDK finds message definitions as .msg files; they are written to MSG_DIR from
rosbags' Jazzy type store (the SDK would otherwise fetch them from GitHub), and the
SDK computes the type hashes in its keys from them itself.
"""
import json
import sys
import threading
import time
from pathlib import Path

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

port, namespace, arms, goal, seconds, msg_dir = sys.argv[1:7]
arms = arms.split(",")
goal = [float(v) for v in goal.split(",")]
seconds = float(seconds)
store = get_typestore(Stores.ROS2_JAZZY)


def short(name):
    """`pkg/msg/T` as a .msg file names it: `pkg/T`."""
    pkg, _, ty = name.split("/")
    return f"{pkg}/{ty}"


def field_type(desc):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return detail[0]
    if kind == Nodetype.NAME:
        return short(detail)
    if kind == Nodetype.ARRAY:
        return f"{field_type(detail[0])}[{detail[1]}]"
    if kind == Nodetype.SEQUENCE:
        return f"{field_type(detail[0])}[]"
    raise ValueError(desc)


def write_msg(name, done):
    if name in done:
        return
    done.add(name)
    consts, fields = store.fielddefs[name]
    lines = [f"{t} {n}={v}" for n, t, v in consts]
    for fname, desc in fields:
        lines.append(f"{field_type(desc)} {fname}")
        inner = desc
        while inner[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            inner = inner[1][0]
        if inner[0] == Nodetype.NAME:
            write_msg(inner[1], done)
    pkg, _, ty = name.split("/")
    path = Path(msg_dir) / pkg / "msg" / f"{ty}.msg"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


done = set()
for t in ["sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage", "std_msgs/msg/String",
          "geometry_msgs/msg/PoseStamped"]:
    write_msg(t, done)

from zenoh_ros2_sdk import ROS2Publisher, ROS2Subscriber, get_message_class, get_registry  # noqa: E402

get_registry(msg_dir)
lock = threading.Lock()
heard = {"joint_states": {a: [] for a in arms}, "tf": 0, "object": None, "outcomes": []}


def on_joints(arm):
    def cb(msg):
        with lock:
            heard["joint_states"][arm].append(
                {"name": list(msg.name), "position": [float(x) for x in msg.position]})
    return cb


def on_tf(msg):
    with lock:
        heard["tf"] += 1
        for t in msg.transforms:
            if t.child_frame_id == "object/estimated" and t.header.frame_id == "world":
                v = t.transform.translation
                heard["object"] = [v.x, v.y, v.z]


def on_outcome(msg):
    with lock:
        heard["outcomes"].append(json.loads(msg.data))


common = dict(router_ip="127.0.0.1", router_port=int(port), node_name="probe")
subs = [ROS2Subscriber(f"{namespace}/{a}/joint_states", "sensor_msgs/msg/JointState",
                       on_joints(a), **common) for a in arms]
subs.append(ROS2Subscriber("/tf", "tf2_msgs/msg/TFMessage", on_tf, **common))
subs.append(ROS2Subscriber(f"{namespace}/task_outcome", "std_msgs/msg/String", on_outcome,
                           **common))
goal_pub = ROS2Publisher(f"{namespace}/goal_pose", "geometry_msgs/msg/PoseStamped", **common)
cancel_pub = ROS2Publisher(f"{namespace}/cancel", "std_msgs/msg/String", **common)

Header = get_message_class("std_msgs/msg/Header")
Time = get_message_class("builtin_interfaces/msg/Time")
Pose = get_message_class("geometry_msgs/msg/Pose")
Point = get_message_class("geometry_msgs/msg/Point")
Quaternion = get_message_class("geometry_msgs/msg/Quaternion")

def send_goal(x, y, z):
    now = time.time()
    goal_pub.publish(
        header=Header(stamp=Time(sec=int(now), nanosec=int((now % 1) * 1e9)), frame_id="world"),
        pose=Pose(position=Point(x=x, y=y, z=z),
                  orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))


def accepted_ids():
    return [o["goal"]["id"] for o in heard["outcomes"]
            if isinstance(o.get("goal"), dict) and o["goal"].get("outcome") == "accepted"]


start = time.time()
sent = False
second = None  # the second goal: queued behind the first, then cancelled
while time.time() - start < seconds:
    time.sleep(0.1)
    with lock:
        ready = all(heard["joint_states"][a] for a in arms) and heard["object"] is not None
        ended = any("ended" in o for o in heard["outcomes"] if sent)
    if ready and not sent:
        send_goal(*goal)
        sent = True
        heard["goal_sent_after_s"] = time.time() - start
    with lock:
        ids = accepted_ids()
    if len(ids) == 1 and second is None:
        send_goal(0.30, 0.0, 0.35)
        second = "sent"
    if len(ids) == 2 and second == "sent":
        cancel_pub.publish(data=str(ids[1]))
        second = ids[1]
    mine = ids[0] if ids else None
    with lock:
        ends = {o["ended"]["id"] for o in heard["outcomes"] if "ended" in o}
    if mine is not None and mine in ends and second in ends:
        break


def late_description(arm):
    """A transient-local subscriber joining late, as rmw_zenoh's is: Zenoh's advanced
    subscriber detecting late publishers and querying their caches (zenoh-python's
    own implementation), on the data key of the arm's robot description."""
    import zenoh
    import zenoh.ext
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{port}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    key = (f"0/{namespace.strip('/')}/{arm}/robot_description/std_msgs::msg::dds_::String_/"
           + store.hash_rihs01("std_msgs/msg/String"))
    got = []
    with zenoh.open(conf) as s:
        sub = zenoh.ext.declare_advanced_subscriber(
            s, key, lambda sample: got.append(sample.payload.to_bytes()),
            history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=1))
        deadline = time.time() + 5
        while not got and time.time() < deadline:
            time.sleep(0.05)
        sub.undeclare()
    if not got:
        return None
    text = store.deserialize_cdr(got[0], "std_msgs/msg/String").data
    return {"chars": len(text), "head": text[:60]}


with lock:
    out = dict(heard)
    out["late_description"] = late_description(arms[0])
    out["joint_states"] = {
        a: {"count": len(v), "names": v[0]["name"] if v else [],
            "moved_rad": max((max(abs(p - q) for p, q in zip(s["position"], v[0]["position"]))
                              for s in v), default=0.0)}
        for a, v in heard["joint_states"].items()}
    out["goal_sent"] = sent
print(json.dumps(out))
sys.stdout.flush()
# The SDK's sessions keep threads alive: leave at once.
import os  # noqa: E402
os._exit(0)
