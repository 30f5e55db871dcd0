"""Golden ROS 1 wire bytes for every message type the appliance speaks, made by an independent ROS 1
implementation: rosbags (PyPI, pure Python; its ROS 1 serialiser and its MD5 generator from the .msg
definitions). The Rust codecs (tasks/transport/src/ros1.rs) are tested against the output in
tasks/transport/tests/ros1_golden.rs: they decode these bytes to these values, and encode these values
to these bytes.

    pip install rosbags==0.11.9
    python3 tools/golden/ros1_golden.py > tasks/transport/tests/data/ros1_golden.json

control_msgs is not in rosbags' built-in ROS 1 store, so its .msg definitions (the published
interface, control_msgs 1.5 as on the Fetch's ROS Melodic/Noetic) are registered here; the MD5 sums
rosbags derives from them are checked against the codecs' constants.
"""
import json
import struct
import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

CONTROL_MSGS = {
    "control_msgs/msg/JointTolerance": "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n",
    "control_msgs/msg/FollowJointTrajectoryGoal": (
        "trajectory_msgs/JointTrajectory trajectory\n"
        "control_msgs/JointTolerance[] path_tolerance\n"
        "control_msgs/JointTolerance[] goal_tolerance\n"
        "duration goal_time_tolerance\n"
    ),
    "control_msgs/msg/FollowJointTrajectoryResult": (
        "int32 error_code\n"
        "int32 SUCCESSFUL = 0\n"
        "int32 INVALID_GOAL = -1\n"
        "int32 INVALID_JOINTS = -2\n"
        "int32 OLD_HEADER_TIMESTAMP = -3\n"
        "int32 PATH_TOLERANCE_VIOLATED = -4\n"
        "int32 GOAL_TOLERANCE_VIOLATED = -5\n"
        "string error_string\n"
    ),
    "control_msgs/msg/FollowJointTrajectoryActionGoal": (
        "std_msgs/Header header\nactionlib_msgs/GoalID goal_id\ncontrol_msgs/FollowJointTrajectoryGoal goal\n"
    ),
    "control_msgs/msg/FollowJointTrajectoryActionResult": (
        "std_msgs/Header header\nactionlib_msgs/GoalStatus status\ncontrol_msgs/FollowJointTrajectoryResult result\n"
    ),
    "control_msgs/msg/GripperCommand": "float64 position\nfloat64 max_effort\n",
    "control_msgs/msg/GripperCommandGoal": "control_msgs/GripperCommand command\n",
    "control_msgs/msg/GripperCommandResult": "float64 position\nfloat64 effort\nbool stalled\nbool reached_goal\n",
    "control_msgs/msg/GripperCommandActionGoal": (
        "std_msgs/Header header\nactionlib_msgs/GoalID goal_id\ncontrol_msgs/GripperCommandGoal goal\n"
    ),
    "control_msgs/msg/GripperCommandActionResult": (
        "std_msgs/Header header\nactionlib_msgs/GoalStatus status\ncontrol_msgs/GripperCommandResult result\n"
    ),
    "control_msgs/msg/PointHeadGoal": (
        "geometry_msgs/PointStamped target\ngeometry_msgs/Vector3 pointing_axis\nstring pointing_frame\n"
        "duration min_duration\nfloat64 max_velocity\n"
    ),
    "control_msgs/msg/PointHeadResult": "",
    "control_msgs/msg/PointHeadActionGoal": (
        "std_msgs/Header header\nactionlib_msgs/GoalID goal_id\ncontrol_msgs/PointHeadGoal goal\n"
    ),
    "control_msgs/msg/PointHeadActionResult": (
        "std_msgs/Header header\nactionlib_msgs/GoalStatus status\ncontrol_msgs/PointHeadResult result\n"
    ),
}

ts = get_typestore(Stores.ROS1_NOETIC)
types = {}
for name, text in CONTROL_MSGS.items():
    types.update(get_types_from_msg(text, name))
ts.register(types)
T = ts.types


def time(ns):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def duration(ns):
    return T["builtin_interfaces/msg/Duration"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(seq, ns, frame):
    return T["std_msgs/msg/Header"](seq=seq, stamp=time(ns), frame_id=frame)


def goal_id(ns, id_):
    return T["actionlib_msgs/msg/GoalID"](stamp=time(ns), id=id_)


def status(ns, id_, code, text):
    return T["actionlib_msgs/msg/GoalStatus"](goal_id=goal_id(ns, id_), status=code, text=text)


STAMP = 1767225600_123456789  # 2026-01-01T00:00:00.123456789Z
out = []


def add(name, ros_name, msg, values):
    data = ts.serialize_ros1(msg, ros_name)
    _, md5 = ts.generate_msgdef(ros_name)
    out.append({"name": name, "type": ros_name.replace("/msg/", "/"), "md5": md5, "values": values, "hex": bytes(data).hex()})


# sensor_msgs/JointState (effort empty, as the codec writes it)
js = dict(stamp_ns=STAMP, name=["shoulder_pan_joint", "torso_lift_joint"], position=[1.32, 0.38], velocity=[0.0, -0.015625])
add("joint_state", "sensor_msgs/msg/JointState",
    T["sensor_msgs/msg/JointState"](header=header(0, STAMP, ""), name=js["name"],
        position=np.array(js["position"]), velocity=np.array(js["velocity"]), effort=np.array([], dtype=np.float64)), js)

# sensor_msgs/Image, 2 x 3 rgb8
pixels = list(range(18))
im = dict(seq=7, stamp_ns=STAMP, frame_id="head_camera_rgb_optical_frame", height=2, width=3, encoding="rgb8", is_bigendian=0, step=9, data=pixels)
add("image", "sensor_msgs/msg/Image",
    T["sensor_msgs/msg/Image"](header=header(7, STAMP, im["frame_id"]), height=2, width=3, encoding="rgb8",
        is_bigendian=0, step=9, data=np.array(pixels, dtype=np.uint8)), im)


def cloud(name, fields, point_step, points, frame):
    F = T["sensor_msgs/msg/PointField"]
    raw = b""
    for p in points:
        rec = bytearray(point_step)
        for (fname, off) in fields:
            if fname in "xyz":
                struct.pack_into("<f", rec, off, p["xyz".index(fname)])
            elif fname == "rgb":
                struct.pack_into("<I", rec, off, 0x00FF8000)
        raw += bytes(rec)
    values = dict(stamp_ns=STAMP, frame_id=frame, height=2, width=2, points=points)
    add(name, "sensor_msgs/msg/PointCloud2",
        T["sensor_msgs/msg/PointCloud2"](header=header(0, STAMP, frame), height=2, width=2,
            fields=[F(name=n, offset=o, datatype=7, count=1) for (n, o) in fields], is_bigendian=False,
            point_step=point_step, row_step=point_step * 2, data=np.frombuffer(raw, dtype=np.uint8), is_dense=False),
        values)


pts = [[0.5, -0.25, 0.75], [0.625, -0.25, 0.75], [0.5, 0.125, 0.8125], [float("nan"), float("nan"), float("nan")]]
# As the codec writes it: x, y, z, 16-byte points; and as the Fetch's registered cloud comes: x, y, z
# and rgb in 32-byte points (PCL's padding).
cloud("point_cloud", [("x", 0), ("y", 4), ("z", 8)], 16, pts, "base_link")
cloud("point_cloud_fetch", [("x", 0), ("y", 4), ("z", 8), ("rgb", 16)], 32, pts, "head_camera_rgb_optical_frame")

add("string", "std_msgs/msg/String", T["std_msgs/msg/String"](data="Do you mean the red cup?"), dict(data="Do you mean the red cup?"))

# actionlib_msgs/GoalID: a cancel of every goal (stamp 0, empty id) and of one goal
add("goal_id", "actionlib_msgs/msg/GoalID", goal_id(STAMP, "invigorate-3"), dict(stamp_ns=STAMP, id="invigorate-3"))

# control_msgs/FollowJointTrajectoryActionGoal, two points; the second 1.999999999 s in
P = T["trajectory_msgs/msg/JointTrajectoryPoint"]
points = [dict(positions=[0.1, 0.2], velocities=[0.0, 0.0], accelerations=[0.5, -0.5], time_from_start_ns=0),
          dict(positions=[0.3, 0.4], velocities=[0.25, 0.0], accelerations=[0.0, 0.0], time_from_start_ns=1_999_999_999)]
traj = T["trajectory_msgs/msg/JointTrajectory"](header=header(0, 0, ""), joint_names=["head_pan_joint", "head_tilt_joint"],
    points=[P(positions=np.array(p["positions"]), velocities=np.array(p["velocities"]), accelerations=np.array(p["accelerations"]),
              effort=np.array([], dtype=np.float64), time_from_start=duration(p["time_from_start_ns"])) for p in points])
G = T["control_msgs/msg/FollowJointTrajectoryGoal"](trajectory=traj, path_tolerance=[], goal_tolerance=[], goal_time_tolerance=duration(0))
add("trajectory_goal", "control_msgs/msg/FollowJointTrajectoryActionGoal",
    T["control_msgs/msg/FollowJointTrajectoryActionGoal"](header=header(0, STAMP, ""), goal_id=goal_id(STAMP, "invigorate-3"), goal=G),
    dict(stamp_ns=STAMP, id="invigorate-3", joint_names=["head_pan_joint", "head_tilt_joint"], points=points))

# control_msgs/FollowJointTrajectoryActionResult: ABORTED (4), PATH_TOLERANCE_VIOLATED (-4)
R = T["control_msgs/msg/FollowJointTrajectoryResult"](error_code=-4, error_string="path tolerance violated")
add("trajectory_result", "control_msgs/msg/FollowJointTrajectoryActionResult",
    T["control_msgs/msg/FollowJointTrajectoryActionResult"](header=header(0, STAMP, ""), status=status(STAMP, "invigorate-3", 4, "path tolerance violated"), result=R),
    dict(stamp_ns=STAMP, id="invigorate-3", status=4, text="path tolerance violated", error_code=-4))

# control_msgs/GripperCommandActionGoal / Result: a close that stalls on an object (the Fetch's answer)
add("gripper_goal", "control_msgs/msg/GripperCommandActionGoal",
    T["control_msgs/msg/GripperCommandActionGoal"](header=header(0, STAMP, ""), goal_id=goal_id(STAMP, "invigorate-4"),
        goal=T["control_msgs/msg/GripperCommandGoal"](command=T["control_msgs/msg/GripperCommand"](position=0.0, max_effort=60.0))),
    dict(stamp_ns=STAMP, id="invigorate-4", position=0.0, max_effort=60.0))
add("gripper_result", "control_msgs/msg/GripperCommandActionResult",
    T["control_msgs/msg/GripperCommandActionResult"](header=header(0, STAMP, ""), status=status(STAMP, "invigorate-4", 3, ""),
        result=T["control_msgs/msg/GripperCommandResult"](position=0.043, effort=58.5, stalled=True, reached_goal=False)),
    dict(stamp_ns=STAMP, id="invigorate-4", status=3, position=0.043, effort=58.5, stalled=True, reached_goal=False))

# Only the MD5 sums of PointHead (the codec has no PointHead messages yet)
for n in ["control_msgs/msg/PointHeadActionGoal", "control_msgs/msg/PointHeadActionResult"]:
    out.append({"name": n.split("/")[-1], "type": n.replace("/msg/", "/"), "md5": ts.generate_msgdef(n)[1]})


def nan_to_null(v):
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, list):
        return [nan_to_null(x) for x in v]
    if isinstance(v, dict):
        return {k: nan_to_null(x) for k, x in v.items()}
    return v


json.dump({"source": "rosbags 0.11.9, tools/golden/ros1_golden.py", "messages": nan_to_null(out)}, sys.stdout, indent=1)
print()
