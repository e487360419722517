"""Joint types: names, kernel codes and the sizes of their configuration and velocity."""

from __future__ import annotations

REVOLUTE, PRISMATIC, FREE = 0, 1, 2

#: joint type name -> (kernel code, nq, nv)
JOINT_TYPES = {
    "revolute": (REVOLUTE, 1, 1),
    "continuous": (REVOLUTE, 1, 1),  # a revolute joint without position limits
    "prismatic": (PRISMATIC, 1, 1),
    "free": (FREE, 7, 6),  # position (3) then unit quaternion (x, y, z, w); body-frame twist
}


def joint_code(type_name: str) -> int:
    return JOINT_TYPES[type_name][0]
