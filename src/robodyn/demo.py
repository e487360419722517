"""`robodyn demo`: the library's pipeline on the built-in Panda, step by step."""

from __future__ import annotations

from .kinematics import frame_jacobian, frame_pose
from .robots import load


def section(title: str) -> None:
    print(f"\n== {title} " + "=" * max(0, 70 - len(title)))


def run_demo(out_dir: str = "out/demo") -> int:
    model = load("panda")
    section("model")
    print(model.summary())
    q = model.named_configurations["home"]
    section("kinematics at the home configuration")
    print("q =", q)
    print("end-effector (panda_hand_tcp) pose in the world frame:")
    print(frame_pose(model, q, "panda_hand_tcp"))
    print("frame Jacobian (world-aligned, rows [linear; angular]):")
    print(frame_jacobian(model, q, "panda_hand_tcp", reference="aligned"))
    return 0
