"""Example specs, one per built-in scenario (`robodyn randomise --example NAME` prints one)."""

from __future__ import annotations

EXAMPLES = {
    "panda-tracking": """\
# The Panda tracking a fast reference: model error, an unknown payload, sensor noise and latency.
seed = 1
scenario = "panda-tracking"
design = "random"

[parameters."mass.*"]
distribution = "uniform"
low = 0.9
high = 1.1
mode = "scale"

[parameters."inertia.panda_link4"]
distribution = "normal"
mean = 0.0
std = 0.05

[parameters."payload.mass"]
distribution = "uniform"
low = 0.0
high = 3.0

[parameters.latency]
distribution = "choice"
values = [0, 1, 2, 3, 4]

[parameters."noise.q"]
distribution = "uniform"
low = 0.0
high = 5e-4

[parameters."noise.v"]
distribution = "uniform"
low = 0.0
high = 0.05
""",
    "incline": """\
# A box released on an incline: does it slide? mu of the box and the incline angle vary.
seed = 2
scenario = "incline"
design = "saltelli"

[parameters."geometry.box.mu"]
distribution = "uniform"
low = 0.2
high = 0.6

[parameters."scenario.incline"]
distribution = "uniform"
low = 0.2
high = 0.45

[parameters."mass.box"]
distribution = "log-uniform"
low = 0.5
high = 2.0
""",
    "panda-push": """\
# The Panda pushing a box: its mass, friction and where it starts.
seed = 3
scenario = "panda-push"

[parameters."mass.box"]
distribution = "uniform"
low = 0.5
high = 2.0

[parameters."geometry.box.mu"]
distribution = "truncated-normal"
mean = 0.5
std = 0.15
low = 0.2
high = 0.9

[parameters."pose.box.y"]
distribution = "uniform"
low = -0.02
high = 0.02
""",
}
