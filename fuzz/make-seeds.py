#!/usr/bin/env python3
"""Seed corpora for the fuzz targets, from the repository's own files: the ROS 1 golden messages
(rosbags' bytes, tasks/transport/tests/data/ros1_golden.json), every config file, plan inputs,
requests and answers, the weights manifest and the smallest weight file. Each seed starts with the
selector byte its target reads first. Writes fuzz/seeds/<target>/; run from the repository root."""
import json
import os
import sys

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
out = os.path.join(root, "fuzz", "seeds")


def seed(target, name, data):
    d = os.path.join(out, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def read(path):
    with open(os.path.join(root, path), "rb") as f:
        return f.read()


golden = json.loads(read("tasks/transport/tests/data/ros1_golden.json"))["messages"]
# The selector of fuzz_targets/ros1.rs for each golden message.
ros1 = {"goal_id": 0, "trajectory_goal": 1, "trajectory_result": 2, "gripper_goal": 3,
        "gripper_result": 4, "string": 5, "joint_state": 6, "image": 7, "point_cloud": 8,
        "point_cloud_fetch": 8}
for m in golden:
    if "hex" not in m:
        continue
    b = bytes.fromhex(m["hex"])
    seed("ros1", m["name"], bytes([ros1[m["name"]]]) + b)
    if m["name"] == "image":
        seed("camera", "image", b"\x00" + b)
    if m["name"].startswith("point_cloud"):
        seed("camera", m["name"], b"\x01" + b)

for i, (path, which) in enumerate([
    ("config/appliance.toml", 0), ("config/robot.toml", 0), ("config/planner.toml", 1),
    ("config/observation-model.json", 2), ("config/observation-model-camera.json", 2),
    ("config/fetch.toml", 3), ("config/sim.toml", 4),
]):
    seed("config", os.path.basename(path), bytes([which]) + read(path))

plans = [
    {"policy": "full"},
    {"policy": "greedy", "seed": 3, "percept": {"objects": [1, 2],
        "grounding": [{"object": 1, "score": 0.9}, {"object": 2, "score": 0.4}],
        "relations": [{"a": 1, "b": 2, "scores": [0.8, 0.1, 0.1]}]}},
    {"policy": "full", "seed": 7, "percept": {"objects": [1, 2, 3],
        "grounding": [{"object": 1, "score": 0.9}, {"object": 2, "score": 0.4}, {"object": 3, "score": 0.2}],
        "relations": [{"a": 1, "b": 2, "scores": [0.8, 0.1, 0.1]}]},
     "answer": {"question": {"object": 2, "pointing": True}, "response": "no", "extra": "the one on the left"},
     "interpretations": {"1": [{"object": 1, "p": 0.7}, {"object": 2, "p": 0.3}]}},
]
for i, p in enumerate(plans):
    seed("plan_input", f"plan{i}.json", json.dumps(p).encode())

said = ["pass me the remote under the book", "the red cup", "the lower can", "the metal one",
        "the cup closest to me", "the blue box under the knife", "that thing", "?!", ""]
answers = ["yes", "yeah, that one", "correct", "that's it", "No.", "not that one", "wrong",
           "no, the red one on the left", "the blue box", "it isn't here", "maybe"]
for i, t in enumerate(said):
    for which in (0, 1, 2):
        seed("language", f"said{i}-{which}", bytes([which]) + t.encode())
for i, t in enumerate(answers):
    seed("language", f"answer{i}", b"\x03" + t.encode())

seed("weights", "manifest", b"\x00" + read("weights/manifest.toml"))
seed("weights", "rnet", b"\x01" + read("weights/rnet.safetensors"))
seed("weights", "rnet-words", b"\x02" + read("weights/rnet.safetensors"))

# The episode log: a small whole log, if the tests or a demo left one (`--log` of any size works).
log = sys.argv[1] if len(sys.argv) > 1 else None
if log:
    seed("mcap_log", "episode.mcap", open(log, "rb").read())
print("seeds in", out, ":", {t: len(os.listdir(os.path.join(out, t))) for t in sorted(os.listdir(out))})
