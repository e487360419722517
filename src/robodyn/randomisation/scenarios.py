"""Scenarios: a nominal world, a controller, a metric and a success criterion.

    class MyScenario(Scenario):          # user scenarios are plain Python
        name = "my-scenario"
        def nominal(self) -> World: ...
        def evaluate(self, world, traj) -> Outcome: ...

`run(world, gains)` simulates the world under `controller(gains)` and evaluates it. The
controller is built from the nominal world (what the engineer knows), the plant from the drawn
world, so randomisation is model error. A world whose simulation diverges is a failure (metric
inf); any other exception is the runner's business (recorded with the world's seed).

Built in: "panda-tracking" (computed torque on a fast Fourier reference with a payload; RMS
error, success below 5 mrad), "incline" (a box released on an incline: slid or stuck against
the analytic tan(theta) <= mu), "panda-push" (the Panda pushes a box to a goal; final box
position error, success below 3 cm).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numba import njit

from ..contact.soft import SoftContact
from ..control import ComputedTorque
from ..control.references import Reference
from ..dynamics import inverse_dynamics
from ..errors import SimulationError, suggest
from ..simulation.simulator import simulate
from .spec import SpecError
from .world import Payload, World, patched_model

Array = np.ndarray


@dataclass
class Outcome:
    """One world's result: `metric` (scenario units), `success`, and named extra numbers."""

    metric: float
    success: bool
    extra: dict[str, float] = field(default_factory=dict)


class Delayed:
    """Computed torque acting on measurements `latency` control steps old (a Python controller).

    tau = ID_model(q_m, v_m, a_d + Kd (v_d - v_m) + Kp (q_d - q_m)) on the first n joints, with
    (q_m, v_m) the (noisy) measurement of `latency` control periods ago. Reference sampled at
    the control instants k * control_dt (k < samples).
    """

    def __init__(self, controller: ComputedTorque, reference: Reference | None, q0: Array, nv: int,
                 latency: int, control_dt: float, duration: float):
        self.model, self.kp, self.kd = controller.model, controller.kp, controller.kd
        self.n, self.nv, self.latency, self.period = controller.model.nv, nv, int(latency), control_dt
        self.name = f"{controller.name}+latency{self.latency}"
        times = np.arange(int(round(duration / control_dt)) + 2) * control_dt
        if reference is None:
            self.ref = (np.tile(q0[: self.n], (len(times), 1)), np.zeros((len(times), self.n)),
                        np.zeros((len(times), self.n)))
        else:
            self.ref = reference.evaluate(times)
        self.buffer: list[tuple[Array, Array]] = []

    def __call__(self, t, q, v, q_d, v_d, a_d) -> Array:
        n = self.n
        self.buffer.append((np.array(q[:n]), np.array(v[:n])))
        if len(self.buffer) > self.latency + 1:
            self.buffer.pop(0)
        qm, vm = self.buffer[0]
        k = min(int(round(t / self.period)), len(self.ref[0]) - 1)
        a_cmd = self.ref[2][k] + self.kd * (self.ref[1][k] - vm) + self.kp * (self.ref[0][k] - qm)
        tau = np.zeros(self.nv)
        tau[:n] = inverse_dynamics(self.model, qm, vm, a_cmd, friction=True)
        return tau


class Scenario:
    """Base of scenarios. Subclasses set `name`, `metric_name` and give `nominal` and `evaluate`;
    `tunable` lists the controller gains robust tuning may choose: {gain: (low, high, log)}."""

    name = "scenario"
    metric_name = "metric"
    description = ""
    tunable: dict[str, tuple[float, float, bool]] = {"omega": (5.0, 200.0, True), "zeta": (0.3, 2.0, False)}
    default_gains: dict[str, float] = {"omega": 20.0, "zeta": 1.0}

    _CACHES = ("_nominal", "_reference", "_controllers", "_reference_cache", "_last_controller")  # per process

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._CACHES}

    def nominal(self) -> World:
        """The nominal World (model, start state, duration, step) that a spec's parameters perturb."""
        raise NotImplementedError

    def evaluate(self, world: World, traj) -> Outcome:
        """The Outcome (metric, success, extra values) of `world`'s simulated trajectory `traj`."""
        raise NotImplementedError

    def finalise(self, world: World) -> World:
        """The world after its parameters are drawn (scenario values in world.data moved): default as is."""
        return world

    def reference(self, world: World) -> Reference | None:
        """The reference trajectory the controller tracks in `world` (None: the scenario has none)."""
        return None

    @cached_property
    def _nominal(self) -> World:
        return self.nominal()

    def controller(self, gains: dict | None = None):
        """The controller for `gains` (default_gains filled in), built on the nominal plant once per
        gains and process (a built-in controller is stateless between runs: simulate resets it)."""
        last = self.__dict__.get("_last_controller")  # a sweep asks for the same gains world after world
        if last is not None and last[0] is gains and (gains is None or gains == last[1]):
            return last[2]
        g = {**self.default_gains, **(gains or {})}
        key = tuple(sorted(g.items()))
        cache = self.__dict__.setdefault("_controllers", {})
        if key not in cache:
            if len(cache) >= 64:  # a tuning study visits many gains: keep the cache small
                cache.clear()
            cache[key] = self.build_controller(g)
        self.__dict__["_last_controller"] = (gains, None if gains is None else dict(gains), cache[key])
        return cache[key]

    def build_controller(self, gains: dict):
        """A new controller for the complete `gains` (override for another controller): computed
        torque on the nominal robot (world.data["robot"], else the nominal plant)."""
        nominal = self._nominal
        robot = nominal.data.get("robot", nominal.plant)  # the plant is cached on the world
        return ComputedTorque.from_bandwidth(robot, gains["omega"], gains["zeta"], friction=True)

    def run(self, world: World, gains: dict | None = None) -> Outcome:
        """Simulate `world` under `gains` and evaluate it; a diverged run is an infinite metric and a failure."""
        traj, diverged = self.simulate(world, gains)
        if diverged:
            return Outcome(math.inf, False, {"diverged": 1.0})
        out = self.evaluate(world, traj)
        solver = getattr(traj, "solver", None)
        if solver is not None and len(solver):  # rigid contact: how closely the solver met its tolerance
            out.extra.setdefault("solver_unconverged_steps", float(np.count_nonzero(~solver.converged)))
            out.extra.setdefault("solver_worst_residual", float(np.max(solver.residual)))
        return out

    def simulate(self, world: World, gains: dict | None = None):
        """(trajectory, diverged?) of one world under the controller for `gains`."""
        plant = world.plant
        ctrl = self.controller(gains) if self.tunable else None
        ref = self.reference(world)
        if ctrl is not None and world.latency > 0:
            ctrl = Delayed(ctrl, ref, world.q0, plant.nv, world.latency, world.control_dt or world.dt, world.duration)
            ref = None
        limits = True if world.torque_limits is None else world.torque_limits
        try:
            traj = simulate(plant, ctrl, world.q0, world.v0, world.duration, world.dt, reference=ref,
                            control_dt=world.control_dt, noise=world.noise, torque_limits=limits,
                            contact=world.contact_law(), friction=True, advise=False)  # the family checked dt
        except SimulationError as e:
            return e.result, True
        if traj.meta.get("interrupted"):  # simulate returns a partial run on Ctrl-C; a sweep stops
            raise KeyboardInterrupt
        return traj, False


class PandaTracking(Scenario):
    """The Panda tracking a fast Fourier reference (2 s, 1 ms steps) under computed torque with a
    1 kg payload at the flange that the controller knows nominally. Metric: RMS joint error (rad)
    over all joints; success below `threshold`."""

    name = "panda-tracking"
    metric_name = "rms_error_rad"
    description = "Panda, computed torque, Fourier reference, 1 kg payload; RMS error < 5 mrad"

    def __init__(self, duration: float = 2.0, dt: float = 1e-3, threshold: float = 5e-3, payload: float = 1.0):
        self.duration, self.dt, self.threshold, self.payload_mass = duration, dt, threshold, payload

    def nominal(self) -> World:
        from ..robots import load

        model = load("panda")
        q0 = model.home_configuration()
        return World(model, q0, self.duration, self.dt, payload=Payload(model.frame_names[-1], self.payload_mass))

    @cached_property
    def _reference(self) -> Reference:
        from ..control.study import make_reference

        w = self._nominal
        return make_reference(w.model, "fourier", w.q0, amplitude=0.5, duration=self.duration, seed=1)

    def reference(self, world: World) -> Reference:
        return self._reference

    def _reference_at(self, t: Array) -> Array:
        """The reference positions at the trajectory's times (evaluated once per time grid: a
        simulation's grid k dt is fixed by its length, first step and end)."""
        n = len(t)
        key = (n, float(t[1]) if n > 1 else 0.0, float(t[-1]) if n else 0.0)
        cache = self.__dict__.setdefault("_reference_cache", {})
        if key not in cache:
            cache.clear()
            cache[key] = self._reference.evaluate(t)[0]
        return cache[key]

    def evaluate(self, world: World, traj) -> Outcome:
        q_ref = self._reference_at(traj.t)  # the reference itself: a delayed controller's run has none
        if q_ref.shape != traj.q.shape:
            raise ValueError(f"trajectory positions {traj.q.shape} do not match the reference's {q_ref.shape}")
        # one compiled pass (a dozen numpy calls cost ~100 us between simulations, this ~35 us)
        squares, worst, peak, finite = _tracking_errors(q_ref, traj.q, traj.tau)
        if squares != squares:  # some error is NaN
            worst = math.nan
        if finite != 0.0:  # some applied torque is not finite: the largest of all that is not NaN
            peak = float(np.nanmax(np.abs(traj.tau)))
        rms = math.sqrt(squares / traj.q.size)
        return Outcome(rms, rms < self.threshold, {"max_error_rad": worst, "peak_torque_nm": peak})


@njit(cache=True, nogil=True)
def _tracking_errors(q_ref, q, tau):
    """(sum of squared errors, largest |error|, peak |torque| over every sample but the last (whose
    torque is never applied), a number that is 0 when those torques are finite and NaN otherwise)
    of a tracking run; four partial sums and maxima break the loops' dependency chains."""
    a, b = q_ref.ravel(), q.ravel()
    s0 = s1 = s2 = s3 = w0 = w1 = w2 = w3 = 0.0
    k, n = 0, a.size
    while k + 4 <= n:
        e0, e1, e2, e3 = abs(a[k] - b[k]), abs(a[k + 1] - b[k + 1]), abs(a[k + 2] - b[k + 2]), abs(a[k + 3] - b[k + 3])
        s0, s1, s2, s3 = s0 + e0 * e0, s1 + e1 * e1, s2 + e2 * e2, s3 + e3 * e3
        w0, w1, w2, w3 = max(w0, e0), max(w1, e1), max(w2, e2), max(w3, e3)
        k += 4
    while k < n:
        e0 = abs(a[k] - b[k])
        s0, w0 = s0 + e0 * e0, max(w0, e0)
        k += 1
    t = tau.ravel()
    m = (tau.shape[0] - 1 if tau.shape[0] > 1 else tau.shape[0]) * tau.shape[1]
    p0 = p1 = p2 = p3 = f0 = f1 = f2 = f3 = 0.0
    k = 0
    while k + 4 <= m:
        x0, x1, x2, x3 = abs(t[k]), abs(t[k + 1]), abs(t[k + 2]), abs(t[k + 3])
        p0, p1, p2, p3 = max(p0, x0), max(p1, x1), max(p2, x2), max(p3, x3)
        f0, f1, f2, f3 = f0 + 0.0 * x0, f1 + 0.0 * x1, f2 + 0.0 * x2, f3 + 0.0 * x3  # NaN once one is not finite
        k += 4
    while k < m:
        x0 = abs(t[k])
        p0, f0 = max(p0, x0), f0 + 0.0 * x0
        k += 1
    return (s0 + s1) + (s2 + s3), max(max(w0, w1), max(w2, w3)), max(max(p0, p1), max(p2, p3)), f0 + f1 + f2 + f3


class Incline(Scenario):
    """A 0.1 m box released at rest on a plane tilted by world.data["incline"] (rad, default 20 deg;
    randomise it as `scenario.incline`). Soft contact with stiction; 0.6 s at 0.5 ms. Metric: the
    distance slid along the slope (m); the box slides when it moves more than 2 mm. Success: slid or
    stuck as the analytic answer says (slides iff tan(theta) > mu, mu the larger of the two
    geometries' coefficients, as the contact law combines them)."""

    name = "incline"
    metric_name = "slide_m"
    description = "box on an incline: stick or slide against tan(theta) <= mu"
    tunable: dict = {}
    slide_threshold = 2e-3

    def __init__(self, incline_deg: float = 20.0, duration: float = 0.6, dt: float = 5e-4):
        self.incline, self.duration, self.dt = math.radians(incline_deg), duration, dt

    def nominal(self) -> World:
        from ..robots.scenes import free_box, ground

        scene = ground(friction=0.0, incline=0.0).combined(free_box("box", position=(0.0, 0.0, 0.05), friction=0.5))
        world = World(scene, scene.initial_configuration(), self.duration, self.dt,
                      contact=SoftContact(stiffness=2e4, damping=50.0), data={"incline": self.incline})
        return self.finalise(world)

    def finalise(self, world: World) -> World:
        """Tilt the plane and rest the box on it (its face on the slope, 0.1 mm deep)."""
        theta = float(world.data["incline"])
        c, s = math.cos(theta), math.sin(theta)
        R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        geoms = []
        for g in world.model.geometries:
            if g.kind == "plane":
                T = np.eye(4)
                T[:3, :3] = R
                g = replace(g, placement=T)
            geoms.append(g)
        box = next(g for g in world.model.geometries if g.kind == "box")
        q0 = np.array(world.q0, dtype=float)
        q0[:3] = R @ np.array([0.0, 0.0, 0.5 * box.size[2] - 1e-4])
        q0[3:7] = (0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2))
        return replace(world, model=patched_model(world.model, geometries=tuple(geoms)), q0=q0)

    def evaluate(self, world: World, traj) -> Outcome:
        theta = float(world.data["incline"])
        mu = max(g.friction for g in world.model.geometries)
        slid = float(np.linalg.norm(traj.q[-1, :3] - traj.q[0, :3]))
        predicted, analytic = slid > self.slide_threshold, math.tan(theta) > mu
        return Outcome(slid, predicted == analytic, {"mu": mu, "tan_theta": math.tan(theta),
                                                      "analytic_slides": float(analytic), "slides": float(predicted)})


class PandaPush(Scenario):
    """The Panda (capsules, computed torque) pushes a 1 kg box on the floor 0.24 m along +x
    (robodyn.robots.scenes.panda_push_motion); soft contact, 3 s at 0.5 ms. Metric: distance (m)
    from the box's final position to the goal (0.71, 0) in the plane; success below `threshold`."""

    name = "panda-push"
    metric_name = "box_error_m"
    description = "Panda pushes a box to a goal; final box position error < 3 cm"
    goal = (0.71, 0.0)

    def __init__(self, duration: float = 3.0, dt: float = 5e-4, threshold: float = 0.03):
        self.duration, self.dt, self.threshold = duration, dt, threshold

    def nominal(self) -> World:
        from ..robots.scenes import panda_push_motion

        scene, robot, ref, q0 = panda_push_motion()
        return World(scene, q0, self.duration, self.dt, contact=SoftContact(stiffness=2e4, damping=50.0),
                     data={"robot": robot, "reference": ref})

    def reference(self, world: World) -> Reference:
        return self._nominal.data["reference"]

    def evaluate(self, world: World, traj) -> Outcome:
        b = world.model.body_id("box")
        qi = int(world.model.q_index[b])
        xy = traj.q[-1, qi:qi + 2]
        err = float(np.hypot(xy[0] - self.goal[0], xy[1] - self.goal[1]))
        return Outcome(err, err < self.threshold, {"box_x_m": float(xy[0]), "box_y_m": float(xy[1])})


SCENARIOS: dict[str, type[Scenario]] = {"panda-tracking": PandaTracking, "incline": Incline, "panda-push": PandaPush}
"""The built-in scenarios by name (`--scenario`, get_scenario)."""


def get_scenario(name: str | Scenario) -> Scenario:
    """A scenario by built-in name, or "module:attribute" / "path/file.py:attribute" (a Scenario
    subclass or instance); unknown names suggest the nearest."""
    if isinstance(name, Scenario):
        return name
    if name in SCENARIOS:
        return SCENARIOS[name]()
    if ":" not in name:
        raise SpecError(suggest(name, SCENARIOS, "scenario") + " (or give module:attribute of your own)")
    where, attr = name.rsplit(":", 1)
    try:
        if where.endswith(".py"):
            spec = importlib.util.spec_from_file_location(f"robodyn_user_{abs(hash(where))}", where)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
        obj = getattr(module, attr)
    except (ImportError, AttributeError, FileNotFoundError) as e:
        raise SpecError(f"scenario {name!r} cannot be loaded: {e}") from None
    obj = obj() if isinstance(obj, type) else obj
    if not isinstance(obj, Scenario):
        raise SpecError(f"scenario {name!r} is a {type(obj).__name__}, not a robodyn.randomisation.Scenario")
    return obj
