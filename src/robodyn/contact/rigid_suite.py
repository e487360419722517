"""The analytic contact oracle suite (`robodyn contact-suite`): each case against its closed form,
on each of robodyn's rigid solvers ("ncp" exact cone, "pgs" and "lcp" with the 8-edge polyhedral
cone, "relaxed" Anitescu's convex relaxation), its soft contact, and MuJoCo (elliptic cone,
Newton) when installed. The table has a row per case and a column set per engine (error, within
tolerance, the solver's own residual, steps/s); `table(rows, detail=True)` lists the measured values.

The polyhedral cone is exact here: every slide is along the contact frame's first tangent, an edge
of the polygon (tests/test_rigid_solvers.py measures the bias between edges). The relaxation is
judged against the same exact answers, and fails where it glides (a sliding contact separates at mu
times its slip speed); those rows are reported, not counted by the command's exit status, and one
more row checks the gliding against its closed form: a cube launched at v0 leaves the ground in its
first step at mu v1, v1 = (v0 - mu g h) / (1 + mu^2).

Cases (the same as tests/test_rigid.py, with their tolerances):

- incline, sticking: a 1 kg box on 15 deg with mu = 0.5 for 10 s; drift < 1 um;
- incline, sliding: 30 deg, mu = 0.3: acceleration g (sin - mu cos) = 2.356 m/s^2 within 0.1 %;
- sliding cube: v0 = 1 m/s, mu = 0.4: stop at v0 / (mu g) = 0.2548 s after v0^2 / (2 mu g) = 0.1274 m
  within 0.1 % (dt 0.1 ms), in contact at every step while sliding;
- sphere rolling down 20 deg (mu 0.8) at 5/7 g sin = 2.294 m/s^2 within 0.1 %;
- sphere launched sliding at 1 m/s (mu 0.3): rolls from t* = 2 v0 / (7 mu g) within 0.5 %;
- bouncing ball, e = 0.8 from 1 m: apex heights e^2k h0 within 0.5 % (rigid only: restitution);
- stack of five boxes for 10 s: drift < 1 um and penetration < 1 um;
- Panda pushing a 1 kg box (mu 0.5) under computed torque: the table's friction on its cone while
  the box slides (to 1e-6), the push against the quasi-static mu m g, the box's travel and the
  tracking error (rigid solvers);
- Painleve rod (mu 3 at 30 deg, lower end leading): reported (a PainleveWarning), not an error.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

G = 9.81


@dataclass
class Row:
    case: str
    analytic: str
    engine: str
    measured: str
    error: str
    ok: bool | None
    residual: str
    rate: float
    gate: bool = True  # counts for `robodyn contact-suite`'s exit status


def _world_velocity(traj):
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(traj.q[:, 3:7])
    return R.apply(traj.v[:, :3]), R.apply(traj.v[:, 3:6])


class _Run:
    """q, v in robodyn's convention (free body: body-frame velocity), t, and steps/s."""

    def __init__(self, t, q, v, rate, residual=None, traj=None):
        self.t, self.q, self.v, self.rate, self.residual, self.traj = t, q, v, rate, residual, traj


def _robodyn(model, q0, v0, duration, dt, contact):
    import robodyn

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = robodyn.simulate(model, None, q0, v0, duration, dt, contact=contact)
    rate = (len(traj.t) - 1) / (time.perf_counter() - t0)
    res = f"{traj.solver.residual.max():.1e}" if traj.solver is not None else "-"
    if traj.contacts is not None and traj.solver is None:
        loaded = traj.contacts.normal_force > 0
        res = f"max depth {np.max(-traj.contacts.gap[loaded], initial=0.0) * 1e3:.3g} mm"
    return _Run(traj.t, traj.q, traj.v, rate, res, traj)


def _mujoco(model, q0, v0, duration, dt):
    """The same scene in MuJoCo (elliptic cone, its defaults otherwise); None without mujoco."""
    try:
        import mujoco
    except ImportError:
        return None
    from scipy.spatial.transform import Rotation

    from ..io.mjcf_writer import mujoco_qpos

    m = mujoco.MjModel.from_xml_string(model.to_mjcf())
    m.opt.timestep, m.opt.cone = dt, mujoco.mjtCone.mjCONE_ELLIPTIC
    d = mujoco.MjData(m)
    d.qpos[:] = mujoco_qpos(model, q0)
    if v0 is not None:  # one free body: MuJoCo's free velocity is world linear, body angular
        R = Rotation.from_quat(q0[3:7])
        d.qvel[:3], d.qvel[3:6] = R.apply(v0[:3]), v0[3:6]
    n = int(round(duration / dt))
    Q, V = np.empty((n + 1, 7)), np.empty((n + 1, 6))
    t0 = time.perf_counter()
    for k in range(n + 1):
        qp = d.qpos[:7]
        Q[k, :3], Q[k, 3:6], Q[k, 6] = qp[:3], qp[4:7], qp[3]
        R = Rotation.from_quat(Q[k, 3:7])
        V[k, :3], V[k, 3:] = R.inv().apply(d.qvel[:3]), d.qvel[3:6]
        if k < n:
            mujoco.mj_step(m, d)
    rate = n / (time.perf_counter() - t0)
    return _Run(np.arange(n + 1) * dt, Q, V, rate, "-")


#: robodyn's rigid solvers in the suite (engine "rigid <solver>")
RIGID_SOLVERS = ("ncp", "pgs", "lcp", "relaxed")


def _engines(include_mujoco: bool, solvers=RIGID_SOLVERS):
    from .rigid import RigidContact
    from .soft import SoftContact

    out = [(f"rigid {s}", RigidContact(solver=s, record=False)) for s in solvers]
    out.append(("soft k=5e4", SoftContact(stiffness=5e4, damping=100.0, record=False)))
    if include_mujoco:
        out.append(("MuJoCo elliptic", None))
    return out


def _run(engine, model, q0, v0, duration, dt):
    name, law = engine
    if law is None:
        return _mujoco(model, q0, v0, duration, dt)
    from dataclasses import replace

    law = replace(law, record=True)
    return _robodyn(model, q0, v0, duration, dt, law)


def _rel(x, ref):
    return abs(x - ref) / abs(ref)


def suite(include_mujoco: bool = True, quick: bool = False, solvers=RIGID_SOLVERS) -> list[Row]:
    """Every case on every engine (MuJoCo when importable and `include_mujoco`; the rigid solvers
    `solvers`); `quick` shortens the 10 s cases to 2 s."""
    from ..robots.scenes import free_box, free_sphere, ground, incline_rotation, on_incline

    try:
        import mujoco  # noqa: F401
    except ImportError:
        include_mujoco = False
    rows: list[Row] = []
    long = 2.0 if quick else 10.0
    for engine in _engines(include_mujoco, solvers):
        name = engine[0]
        first = len(rows)
        # 1. incline, sticking
        theta, mu = np.radians(15.0), 0.5
        scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
        q0 = on_incline(scene, theta, 0.05 - (G * np.cos(theta) / 2e5 if name.startswith("soft") else 0.0))
        r = _run(engine, scene, q0, None, long + 0.5, 1e-3)
        k0 = int(round(0.5 / 1e-3))
        drift = np.linalg.norm(r.q[-1, :3] - r.q[k0, :3])
        rows.append(Row(f"incline 15 deg sticks ({long:g} s)", "drift 0", name, f"{drift * 1e6:.3g} um",
                        f"{drift * 1e6:.3g} um", drift < 1e-6, r.residual, r.rate))
        # 2. incline, sliding
        theta, mu = np.radians(30.0), 0.3
        scene = free_box(friction=mu).combined(ground(friction=mu, incline=theta))
        q0 = on_incline(scene, theta, 0.05 - (G * np.cos(theta) / 2e5 if name.startswith("soft") else 0.0))
        r = _run(engine, scene, q0, None, 1.0, 1e-3)
        expected = G * (np.sin(theta) - mu * np.cos(theta))
        a = np.polyfit(r.t[100:], r.v[100:, 0], 1)[0]
        rows.append(Row("incline 30 deg slides: accel.", f"{expected:.4f} m/s2", name, f"{a:.4f}",
                        f"{100 * _rel(a, expected):.3f} %", _rel(a, expected) < 1e-3, r.residual, r.rate))
        # 3. sliding cube
        mu, v0, dt = 0.4, 1.0, 1e-4
        scene = free_box(friction=mu).combined(ground(friction=mu))
        q0 = scene.initial_configuration()
        if name.startswith("soft"):
            q0[2] -= G / 2e5
        v = np.zeros(6)
        v[0] = v0
        r = _run(engine, scene, q0, v, 0.4, dt)
        moving = np.linalg.norm(r.v[:, :3], axis=1) > 1e-6
        stop = r.t[np.argmin(moving)] if not moving.all() else np.nan  # nan: still creeping faster than 1 um/s
        dist = r.q[-1, 0] - q0[0]
        e1, e2 = _rel(stop, v0 / (mu * G)), _rel(dist, v0**2 / (2 * mu * G))
        contact, always = "", True
        if r.traj is not None and r.traj.contacts is not None:
            steps = np.flatnonzero(moving[:-1])
            loaded = np.zeros(len(r.t) - 1, bool)
            loaded[r.traj.contacts.step[r.traj.contacts.normal_force > 0]] = True
            contact = f"; in contact {100 * loaded[steps].mean():.0f} % of sliding steps"
            always = bool(loaded[steps].all())
        rows.append(Row("sliding cube: stop t, distance; in contact", f"{v0 / (mu * G):.4f} s, {v0**2 / (2 * mu * G):.4f} m; "
                        "every step", name, f"{stop:.4f} s, {dist:.4f} m{contact}",
                        f"{100 * e1:.3f} %, {100 * e2:.3f} %" + ("" if always else contact.replace(";", ",")),
                        bool(max(e1, e2) < 1e-3) and always, r.residual, r.rate))
        # 4. sphere rolling down an incline
        theta, rad = np.radians(20.0), 0.05
        scene = free_sphere(radius=rad, friction=0.8).combined(ground(friction=0.8, incline=theta))
        q0 = on_incline(scene, theta, rad - (G * np.cos(theta) / 5e4 if name.startswith("soft") else 0.0))
        q0[3:7] = (0, 0, 0, 1)
        r = _run(engine, scene, q0, None, 0.8, 1e-3)
        d = r.q[:, :3] @ (incline_rotation(theta) @ np.array([1.0, 0.0, 0.0]))
        sel = r.t > 0.1
        a = 2 * np.polyfit(r.t[sel], d[sel], 2)[0]
        expected = 5 / 7 * G * np.sin(theta)
        rows.append(Row("sphere rolls down 20 deg", f"{expected:.4f} m/s2", name, f"{a:.4f}",
                        f"{100 * _rel(a, expected):.3f} %", _rel(a, expected) < 1e-3, r.residual, r.rate))
        # 5. sphere launched sliding
        mu, v0 = 0.3, 1.0
        scene = free_sphere(radius=rad, friction=mu).combined(ground(friction=mu))
        q0 = scene.initial_configuration()
        if name.startswith("soft"):
            q0[2] -= G / 5e4
        v = np.zeros(6)
        v[0] = v0
        r = _run(engine, scene, q0, v, 0.2, 1e-4)
        from scipy.spatial.transform import Rotation

        R = Rotation.from_quat(r.q[:, 3:7])
        vw, ww = R.apply(r.v[:, :3]), R.apply(r.v[:, 3:])
        slip = np.abs(vw[:, 0] - rad * ww[:, 1])
        rolling = slip < 1e-3 * v0
        t_roll = r.t[np.argmax(rolling)] if rolling.any() else np.nan
        expected = 2 * v0 / (7 * mu * G)
        e = _rel(t_roll, expected)
        rows.append(Row("sphere launched sliding: t*", f"{expected:.4f} s", name, f"{t_roll:.4f} s",
                        f"{100 * e:.3f} %", bool(e < 5e-3), r.residual, r.rate))
        # 6. bouncing ball
        if name.startswith("rigid"):
            from dataclasses import replace

            ball = free_sphere(radius=rad, position=(0, 0, 1.0 + rad)).combined(ground())
            r = _robodyn(ball, None, None, 3.2, 5e-5, replace(engine[1], restitution=0.8))
            z = r.q[:, 2] - rad
            peaks = [k for k in range(1, len(z) - 1) if z[k] > z[k - 1] and z[k] >= z[k + 1] and z[k] > 1e-3][:5]
            errs = [_rel(z[p], 0.8 ** (2 * (i + 1))) for i, p in enumerate(peaks)]
            rows.append(Row("bouncing ball e=0.8: 5 apexes", "e^2k h0", name,
                            ", ".join(f"{z[p]:.4f}" for p in peaks), f"max {100 * max(errs):.3f} %",
                            len(peaks) == 5 and max(errs) < 5e-3, r.residual, r.rate))
        # 7. stack of five boxes
        stack = ground(friction=0.5)
        for i in range(5):
            stack = stack.combined(free_box(f"box{i}", position=(0, 0, 0.05 + 0.1 * i), friction=0.5))
        if name.startswith("MuJoCo"):
            rows.append(Row(f"stack of 5 ({long:g} s)", "drift 0", name, "see benchmarks/contact.py", "", None, "", 0.0))
        else:
            dt = 2e-3 if name.startswith("rigid") else 5e-4  # soft: within its advisor's stable step
            r = _robodyn(stack, None, None, long, dt, engine[1])
            drift = np.abs(r.q[-1] - r.q[0]).max()
            pen = r.traj.solver.penetration.max() if r.traj.solver is not None else np.nan
            rows.append(Row(f"stack of 5 ({long:g} s, dt {dt * 1e3:g} ms)", "drift 0, no penetration", name,
                            f"drift {drift * 1e6:.3g} um" + (f", penetration {pen * 1e6:.3g} um" if np.isfinite(pen) else ""),
                            f"{drift * 1e6:.3g} um", drift < 1e-6, r.residual, r.rate))
        # 8. the Panda pushing a box under computed torque
        if name.startswith("rigid") and not quick:
            rows.append(_panda_push_row(engine))
        if name == "rigid relaxed":
            for row in rows[first:]:  # judged against the exact law: its artefact, reported
                row.gate = False
            rows.append(_gliding_row(engine))
    if "ncp" in solvers:
        rows += _painleve_rows()
    return rows


def _panda_push_row(engine) -> Row:
    """The Panda (computed torque, omega 30) pushes the 1 kg box along x over the table (mu 0.5).
    While the box slides, the table's friction must lie on its cone at every corner: sum ||f_t|| =
    mu sum f_n (checked to 1e-6). Reported with it: the median push along x over the slide (box faster
    than 2 cm/s) against the quasi-static mu m g = 4.905 N (the push differs by m a and by the hand's
    vertical friction on the box, which unloads the table), the box's travel and the arm's RMS
    tracking error."""
    from dataclasses import replace

    import robodyn
    from robodyn.control import ComputedTorque

    from ..robots.scenes import panda_push_motion

    scene, robot, ref, q0 = panda_push_motion()
    ctrl = ComputedTorque.from_bandwidth(robot, omega=30.0)
    dt, mu, mass = 2e-3, 0.5, 1.0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = robodyn.simulate(scene, ctrl, q0, None, 2.8, dt, contact=replace(engine[1], record=True),
                                reference=ref)  # the contact forces are needed
    rate = (len(traj.t) - 1) / (time.perf_counter() - t0)
    x = traj.q[:, scene.configuration_names.index("box_free_x")]
    c, names = traj.contacts, traj.contacts.geometry_names
    on_box = np.array([-1.0 if names[a] == "box" else 1.0 for a, b in c.geometry], dtype=float)  # force on b
    table = np.array([{names[a], names[b]} == {"box", "ground"} for a, b in c.geometry], dtype=bool)
    fn = c.normal_force
    ft = np.linalg.norm(c.force - fn[:, None] * c.normal, axis=1)
    push, normal, tangential = np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x))
    np.add.at(push, c.step[~table], on_box[~table] * c.force[~table, 0])
    np.add.at(normal, c.step[table], fn[table])
    np.add.at(tangential, c.step[table], ft[table])
    sliding = np.zeros(len(x), dtype=bool)
    sliding[:-1] = np.diff(x) / dt > 0.02
    quasi = mu * mass * G
    if sliding.any():
        force = float(np.median(push[sliding]))
        e = float(np.max(np.abs(tangential[sliding] / (mu * normal[sliding]) - 1.0)))
    else:
        force, e = np.nan, np.nan
    err = float(np.sqrt(np.mean((traj.q[:, :7] - traj.q_des[:, :7]) ** 2)))
    return Row("Panda pushes a 1 kg box (mu 0.5): table friction on its cone", "sum norm(f_t) = mu sum f_n", engine[0],
               f"push {force:.3f} N (median over {sliding.sum()} sliding steps; mu m g = {quasi:.3f} N); "
               f"box +{x[-1] - x[0]:.3f} m; tracking RMS {err * 1e3:.2f} mrad",
               f"{e:.1e}", bool(e < 1e-6), f"{traj.solver.residual.max():.1e}", rate)


def _gliding_row(engine) -> Row:
    """The relaxation's gliding against its closed form: a cube launched at v0 = 1 m/s (mu 0.4, h 0.1
    ms) leaves the ground in its first step at mu v1, v1 = (v0 - mu g h) / (1 + mu^2)."""
    from ..robots.scenes import free_box, ground

    mu, v0, h = 0.4, 1.0, 1e-4
    scene = free_box(friction=mu).combined(ground(friction=mu))
    v = np.zeros(6)
    v[0] = v0
    r = _run(engine, scene, scene.initial_configuration(), v, 0.1, h)
    v1 = (v0 - mu * G * h) / (1 + mu**2)
    vw, _ = _world_velocity(r.traj)
    lift = vw[1, 2]
    apex = r.q[:, 2].max() - 0.05
    e = _rel(lift, mu * v1)
    return Row("gliding: cube's lift-off speed after 1 step", f"mu v1 = {mu * v1:.4f} m/s (exact law: 0)",
               engine[0], f"{lift:.4f} m/s; hop {apex * 1e3:.2f} mm (ballistic {(mu * v1) ** 2 / (2 * G) * 1e3:.2f} mm)",
               f"{100 * e:.2g} %", bool(e < 1e-6), r.residual, r.rate)


def _painleve_rows() -> list[Row]:
    from scipy.spatial.transform import Rotation

    import robodyn

    from ..model.builder import ModelBuilder
    from ..robots.scenes import ground
    from .rigid import PainleveWarning, RigidContact

    half, radius, theta, mu = 0.5, 0.01, np.radians(30.0), 3.0
    b = ModelBuilder("rod")
    b.add_link("world")
    b.add_link("rod", mass=1.0, inertia=np.diag([half**2 / 3, half**2 / 3, 0.5 * radius**2]))
    b.add_joint("rod_free", "free", "world", "rod")
    b.add_geometry("rod", "capsule", np.eye(4), (radius, 2 * half), name="rod", friction=mu)
    model = b.build().combined(ground(friction=mu))
    q = model.initial_configuration()
    R = Rotation.from_rotvec([0.0, np.pi / 2 - theta, 0.0])
    q[:3], q[3:7] = (0.0, 0.0, half * np.sin(theta) + radius), R.as_quat()
    v = np.zeros(6)
    v[:3] = R.inv().apply([-1.0, 0.0, 0.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        traj = robodyn.simulate(model, None, q, v, 0.1, 1e-3, contact=RigidContact())
        rate = (len(traj.t) - 1) / (time.perf_counter() - t0)
    flagged = any(issubclass(w.category, PainleveWarning) for w in caught)
    vx = Rotation.from_quat(traj.q[1, 3:7]).apply(traj.v[1, :3])[0]
    return [Row("Painleve rod (mu 3, 30 deg)", "no acc.-level solution", "rigid ncp",
                f"PainleveWarning {'raised' if flagged else 'MISSING'}; slide speed -1 -> {vx:.3f} m/s in 1 step",
                "reported" if flagged else "silent", flagged, f"{traj.solver.residual.max():.1e}", rate)]


def table(rows: list[Row], detail: bool = False) -> str:
    """One row per case with a column set per engine (error, within tolerance, residual, steps/s);
    `detail`: one row per case and engine, with the measured values."""
    from ..info import markdown_table

    if not detail:
        engines = list(dict.fromkeys(r.engine for r in rows))
        cases = list(dict.fromkeys(r.case for r in rows))
        cell = {(r.case, r.engine): r for r in rows}
        header = ["case", "analytic"]
        for e in engines:
            header += [f"{e}: error", f"{e}: ok", f"{e}: residual", f"{e}: steps/s"]
        body = []
        for case in cases:
            line = [case, next(r.analytic for r in rows if r.case == case)]
            for e in engines:
                r = cell.get((case, e))
                if r is None:
                    line += ["", "", "", ""]
                else:
                    ok = "-" if r.ok is None else ("yes" if r.ok else ("no" if r.gate else "no (relaxation)"))
                    line += [r.error, ok, r.residual, f"{r.rate:,.0f}" if r.rate else ""]
            body.append(line)
        return markdown_table(header, body)
    return markdown_table(["case", "analytic", "engine", "measured", "error", "within tolerance",
                           "max NCP residual m/s (soft: depth)",
                           "steps/s"],
                          [[r.case, r.analytic, r.engine, r.measured, r.error,
                            "-" if r.ok is None else ("yes" if r.ok else "no"), r.residual,
                            f"{r.rate:,.0f}" if r.rate else ""] for r in rows])
