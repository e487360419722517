"""Benchmark: steps per second of robodyn's soft contact against MuJoCo on contact scenes, same run.

    python benchmarks/contact.py [--repeat 5] [--quick] [--rigid-only]

Scenes: the package MJCF scenes box_on_plane, box_stack and box_pile (robodyn loads them with
Model.from_mjcf, MuJoCo with MjModel.from_xml_path, its time step set to 2 ms), and the Panda
(capsule links, box hand) over a ground plane with a 1 kg box in front of it
(robots.scenes.panda_push(), exported to MuJoCo with Model.to_mjcf). Both sides passive: no
controller, no actuators; the Panda starts at its "home" configuration and falls under gravity
onto the box and the ground (joint limits on both sides: robodyn clamps, MuJoCo solves limit
constraints).

dt = 2 ms on both sides. robodyn: simulate(model, None, q0, None, duration, 2e-3,
contact=SoftContact(stiffness=k, damping=0.5 sqrt(k), record=False)), semi-implicit Euler, with the
stiffest k whose contact advisor's stable step is at least 2 ms (printed). A second table runs a
stiff law (k = 1e5 N/m, b = 100 N s/m) at 0.95 of its advisor's step and compares simulated
seconds per wall-clock second with MuJoCo's at 2 ms. MuJoCo: its defaults (Newton
solver, Euler integrator, pyramidal cone, condim 3) as the reference; a second line with only the
cone changed to elliptic (robodyn's Coulomb cone |f_t| <= mu f_n is round, as MuJoCo's elliptic
one). MuJoCo's loop: the fastest of a Python loop over mj_step, mj_step(nstep=n) (a C loop) and
mujoco.rollout (a C loop that also records the state every step, as robodyn's run records q, v, a
and tau); all three are printed.

Rigid table: RigidContact(solver=s) for each solver s in RIGID_SOLVERS (tolerance 1e-10 m/s on
each solver's own residual: "ncp" the exact cone's de Saxce residual, "pgs" and "lcp" the 8-edge
polyhedral LCP's natural residual, "relaxed" the cone QP's) on the same scenes, each beside MuJoCo
elliptic and default in the same run, with the max residual, the share of steps that converged,
iterations per step (sweeps; Lemke: pivots) and penetration; plus the Panda pushing the box under
computed torque (robots.scenes.panda_push_motion; MuJoCo's figure there is the same scene
passive). On the pile only "ncp" is run, over a 0.6 s trial (the others stall there: see the table).

Steady state: robodyn's call also runs setup (packing the scene, the stability advisor, output
arrays): its median time for a 1-step run is subtracted and printed. Medians of `repeat` runs.
Contact counts and the sanity figures come from one more run per side (robodyn with the contact
log on: contacts per step as detected, and those carrying force).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402
from _common import machine  # noqa: E402

import robodyn  # noqa: E402
from robodyn.contact import SoftContact, advise  # noqa: E402
from robodyn.info import markdown_table  # noqa: E402
from robodyn.io.mjcf_writer import mujoco_qpos  # noqa: E402
from robodyn.robots import scenes  # noqa: E402

DT = 2e-3
STIFF = (1e5, 100.0)  # N/m, N s/m: a stiff law (sub-mm penetration) run at the step its advisor allows


def stable_law(model, q0, dt: float = DT) -> SoftContact:
    """The stiffest law k (damping 0.5 sqrt(k) N s/m) whose advisor's stable step is at least dt."""
    k = 1e5
    while k > 100.0:
        law = SoftContact(stiffness=k, damping=0.5 * np.sqrt(k), record=False)
        if advise(model, law, q0).stable_dt >= dt:
            return law
        k /= 1.25
    raise RuntimeError("no stiffness above 100 N/m is stable at this step")
SCENE_DIR = Path(robodyn.__file__).parent / "robots" / "data" / "scenes"


def _timed(fn, repeat: int) -> float:
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def scene_list(quick: bool):
    """(name, robodyn model, q0, MuJoCo model, qpos0, simulated seconds, sanity(positions) -> (label, value))."""
    out = []
    for name, duration in (("box_on_plane", 5.0), ("box_stack", 5.0), ("box_pile", 5.0)):
        path = SCENE_DIR / f"{name}.xml"
        model = robodyn.Model.from_mjcf(path)
        m = mujoco.MjModel.from_xml_path(str(path))
        out.append((name, model, model.initial_configuration(), m, m.qpos0.copy(), duration))
    push = scenes.panda_push()
    q0 = push.named_configurations["home"]
    m = mujoco.MjModel.from_xml_string(push.to_mjcf())
    out.append(("panda_push (passive, from home)", push, q0, m, mujoco_qpos(push, q0), 3.0))
    if quick:
        out = [(n, rd, q, mm, qp, d / 5) for n, rd, q, mm, qp, d in out]
    for _, _, _, mm, _, _ in out:
        mm.opt.timestep = DT
    return out


SANITY = {
    "box_on_plane": ("box z (m), start 0.05", lambda pos: f"{pos['box'][2]:.5f}"),
    "box_stack": ("top box z (m), start 0.45", lambda pos: f"{pos['box4'][2]:.5f}"),
    "box_pile": ("box z max / mean (m)", lambda pos: "{:.4f} / {:.4f}".format(
        max(p[2] for k, p in pos.items() if k.startswith("box")),
        np.mean([p[2] for k, p in pos.items() if k.startswith("box")]))),
    "panda_push (passive, from home)": ("box x, z; hand (link7) z (m)", lambda pos: "{:.4f}, {:.4f}; {:.4f}".format(
        pos["box"][0], pos["box"][2], pos["panda_link7"][2])),
}


def robodyn_side(model, q0, duration, repeat, law, dt=DT):
    n = int(round(duration / dt))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the advisor must not warn: dt is stable
        run = lambda steps: robodyn.simulate(model, None, q0, None, steps * dt, dt, contact=law,  # noqa: E731
                                             friction=True)  # joint damping as in MuJoCo
        t_full = _timed(lambda: run(n), repeat)
        t_setup = _timed(lambda: run(1), repeat)
    rate = n / max(t_full - t_setup, 1e-12)
    traj = robodyn.simulate(model, None, q0, None, duration, dt, contact=SoftContact(
        stiffness=law.stiffness, damping=law.damping), friction=True)
    c = traj.contacts
    last = c.step.max() if len(c) else -1
    final = c.step == last
    loaded = c.normal_force > 0
    poses = robodyn.forward_kinematics(model, traj.q[-1]).bodies
    pos = {name: poses[i][:3, 3] for i, name in enumerate(model.body_names)}
    return dict(rate=rate, whole=n / t_full, setup=t_setup, contacts=len(c) / n, loaded=loaded.sum() / n,
                penetration=float(np.max(-c.gap[final & loaded], initial=0.0)),
                max_penetration=float(np.max(-c.gap[loaded], initial=0.0)), pos=pos, final_t=traj.t[-1])


def mujoco_loops(m, qpos0, n, repeat):
    """steps/s of the three loops over the same n steps from qpos0."""
    d = mujoco.MjData(m)

    def reset():
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos0

    def python_loop():
        reset()
        step = mujoco.mj_step
        for _ in range(n):
            step(m, d)

    def c_loop():
        reset()
        mujoco.mj_step(m, d, nstep=n)

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    reset()
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    states = np.empty((1, n, state0.size))

    def rollout():
        mujoco.rollout.rollout(m, d, state0[None], nstep=n, state=states)

    return {"Python loop over mj_step": n / _timed(python_loop, repeat), "mj_step(nstep=n)": n / _timed(c_loop, repeat),
            "mujoco.rollout": n / _timed(rollout, repeat)}


def mujoco_stats(m, qpos0, n):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    ncon = 0
    deepest = 0.0
    for _ in range(n):
        mujoco.mj_step(m, d)
        ncon += d.ncon
        if d.ncon:
            deepest = max(deepest, float(-d.contact.dist[: d.ncon].min()))
    mujoco.mj_forward(m, d)
    final = float(-d.contact.dist[: d.ncon].min()) if d.ncon else 0.0
    pos = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): d.xpos[b].copy() for b in range(1, m.nbody)}
    return dict(contacts=ncon / n, penetration=max(final, 0.0), max_penetration=deepest, pos=pos)


#: the rigid solvers benchmarked, one row set each
RIGID_SOLVERS = ("ncp", "pgs", "lcp", "relaxed")
#: scenes only the ncp solver is run on, over a shorter trial (s), and why the others are not
RIGID_NCP_ONLY = {"box_pile": (0.6, "not run: they stall once the boxes land (0.6 s trials at 2 ms, ~47 contacts: "
                                    "pgs 14 steps/s with 52 % of steps converged, relaxed 2 steps/s / 45 %, lcp (470 "
                                    "unknowns > LEMKE_MAX: PGS) 20 steps/s / 54 %)")}


def rigid_side(model, q0, duration, repeat, dt=DT, controller=None, reference=None, solver="ncp", soft_rate=None):
    """steps/s of RigidContact(solver) at dt, its residuals and iterations, and a soft run's steps/s at the
    same dt (detection + cheap forces: the difference is the Delassus assembly and the solver; measured
    unless soft_rate is given)."""
    n = int(round(duration / dt))
    law = robodyn.RigidContact(solver=solver, record=False)
    kw = {} if reference is None else {"reference": reference}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = lambda steps, c=law: robodyn.simulate(model, controller, q0, None, steps * dt, dt, contact=c, **kw)  # noqa: E731
        t_full, t_setup = _timed(lambda: run(n), repeat), _timed(lambda: run(1), repeat)
        if soft_rate is None:
            soft = SoftContact(stiffness=1e3, damping=10.0, record=False)  # any law: only the stage cost matters
            t_soft = _timed(lambda: run(n, soft), repeat)
            t_soft_run = t_soft - _timed(lambda: run(1, soft), repeat)
            soft_rate = n / t_soft_run if t_soft_run > 0.1 * t_soft else float("nan")  # nan: lost in the setup's noise
        traj = run(n)
    s = traj.solver
    return dict(rate=n / max(t_full - t_setup, 1e-12), soft_rate=soft_rate, residual=s.residual.max(),
                converged=s.converged.mean(), sweeps=s.iterations.mean(), sweeps_max=s.iterations.max(),
                contacts=s.contacts.mean(), penetration=s.penetration.max(), duration=duration, solver=solver)


def rigid_rows(name, model, q0, duration, repeat, mj_default, mj_elliptic, **kw):
    """One row per solver in RIGID_SOLVERS (the soft stage rate measured once); on the scenes of
    RIGID_NCP_ONLY, the ncp row over its trial and a note for the others."""
    out, soft_rate = [], None
    if name in RIGID_NCP_ONLY:
        trial, note = RIGID_NCP_ONLY[name]
        rg = rigid_side(model, q0, trial, min(repeat, 2), solver="ncp", **kw)
        return [rigid_row(name, rg, mj_default, mj_elliptic),
                [name, ", ".join(s for s in RIGID_SOLVERS if s != "ncp"), note] + ["-"] * 11]
    for solver in RIGID_SOLVERS:
        rg = rigid_side(model, q0, duration, repeat, solver=solver, soft_rate=soft_rate, **kw)
        soft_rate = rg["soft_rate"]
        out.append(rigid_row(name, rg, mj_default, mj_elliptic))
    return out


def rigid_motion_row(repeat: int):
    """The Panda pushing the box under computed torque (robots.scenes.panda_push_motion, omega 30),
    2.8 s, against MuJoCo running the same scene passive from the same q0 (MuJoCo has no computed-torque
    loop here; its passive rate bounds its controlled one from above)."""
    from robodyn.control import ComputedTorque

    scene, robot, ref, q0 = scenes.panda_push_motion()
    ctrl = ComputedTorque.from_bandwidth(robot, omega=30.0)
    m = mujoco.MjModel.from_xml_string(scene.to_mjcf())
    m.opt.timestep = DT
    n = int(round(2.8 / DT))
    qpos = mujoco_qpos(scene, q0)
    mj = mujoco_loops(m, qpos, n, repeat)
    best = max(mj, key=mj.get)
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    mj_elliptic = mujoco_loops(m, qpos, n, repeat)[best]
    return rigid_rows("panda_push_motion (computed torque; MuJoCo passive)", scene, q0, 2.8, repeat, mj[best],
                      mj_elliptic, controller=ctrl, reference=ref)


def rigid_row(name, rg, mj_default, mj_elliptic):
    return [name, rg["solver"], f"{rg['duration']:g}", f"{rg['rate']:,.0f}", f"{mj_elliptic:,.0f}", f"{rg['rate'] / mj_elliptic:.2f}",
            f"{mj_default:,.0f}", f"{rg['rate'] / mj_default:.2f}", f"{rg['soft_rate']:,.0f}" if np.isfinite(rg["soft_rate"]) else "-",
            f"{rg['residual']:.1e}", f"{100 * rg['converged']:.1f}", f"{rg['sweeps']:.1f} / {rg['sweeps_max']}",
            f"{rg['contacts']:.1f}", f"{rg['penetration'] * 1e6:.3g}"]


RIGID_HEADER = ["scene", "solver", "rigid simulated s", "rigid steps/s", "MuJoCo elliptic steps/s", "ratio",
                "MuJoCo default steps/s", "ratio", "soft steps/s (same dt)", "max residual m/s", "steps converged %",
                "iterations mean / max (sweeps, +1 per direct solve; lcp: pivots)", "contacts / step",
                "max penetration um"]
RIGID_CAPTION = ("Rigid contact (RigidContact(solver=...), tolerance 1e-10 m/s on each solver's own residual) at dt = 2 ms "
                 "against MuJoCo elliptic; soft steps/s = the same run's detection and cheap forces (the rigid - soft gap "
                 "is Delassus assembly and solver)")


def rigid_only(args) -> None:
    """The rigid table alone: each scene's MuJoCo loops (default and elliptic) and every solver's rows."""
    table = []
    for name, model, q0, m, qpos0, duration in scene_list(args.quick):
        n = int(round(duration / DT))
        mj = mujoco_loops(m, qpos0, n, args.repeat)
        best = max(mj, key=mj.get)
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        mj_elliptic = mujoco_loops(m, qpos0, n, args.repeat)[best]
        table += rigid_rows(name, model, q0, duration, args.repeat, mj[best], mj_elliptic)
    table += rigid_motion_row(args.repeat)
    print(f"machine: {machine()}; median of {args.repeat} runs, one thread\n")
    print(RIGID_CAPTION + "\n")
    print(markdown_table(RIGID_HEADER, table))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="a fifth of the simulated time (a smoke run)")
    parser.add_argument("--rigid-only", action="store_true", help="only the rigid table (with its MuJoCo columns)")
    args = parser.parse_args()
    if args.rigid_only:
        return rigid_only(args)
    speed, loops, contact_rows, sanity_rows, stiff_rows, rigid_table = [], [], [], [], [], []
    for name, model, q0, m, qpos0, duration in scene_list(args.quick):
        n = int(round(duration / DT))
        law = stable_law(model, q0)
        advice = advise(model, law, q0)
        rd = robodyn_side(model, q0, duration, args.repeat, law)
        stiff = SoftContact(stiffness=STIFF[0], damping=STIFF[1], record=False)
        dt_stiff = float(f"{0.95 * advise(model, stiff, q0).stable_dt:.2g}")  # just inside the stable step
        rd_stiff = robodyn_side(model, q0, duration, args.repeat, stiff, dt_stiff)
        mj = mujoco_loops(m, qpos0, n, args.repeat)
        best = max(mj, key=mj.get)
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        mj_elliptic = mujoco_loops(m, qpos0, n, args.repeat)[best]
        st_elliptic = mujoco_stats(m, qpos0, n)
        m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        st = mujoco_stats(m, qpos0, n)
        stiff_rows.append([name, f"{dt_stiff * 1e3:.3f}", f"{rd_stiff['rate']:,.0f}",
                           f"{rd_stiff['rate'] * dt_stiff:.1f}", f"{mj[best] * DT:.1f}",
                           f"{rd_stiff['rate'] * dt_stiff / (mj[best] * DT):.2f}",
                           f"{rd_stiff['max_penetration'] * 1e3:.2f}", f"{st['max_penetration'] * 1e3:.2f}"])
        speed.append([name, f"{model.nbodies} / {model.nv}", f"{duration:g}", f"{law.stiffness:,.0f} / {law.damping:.0f}",
                      f"{advice.stable_dt * 1e3:.2f}",
                      f"{rd['rate']:,.0f}", f"{rd['setup'] * 1e3:.0f}", f"{mj[best]:,.0f}", f"{rd['rate'] / mj[best]:.2f}",
                      f"{mj_elliptic:,.0f}", f"{rd['rate'] / mj_elliptic:.2f}"])
        loops.append([name] + [f"{mj[k]:,.0f}" for k in mj] + [best])
        contact_rows.append([name, f"{rd['contacts']:.2f}", f"{rd['loaded']:.2f}", f"{st['contacts']:.2f}",
                             f"{st_elliptic['contacts']:.2f}", f"{rd['penetration'] * 1e3:.3f}",
                             f"{st['penetration'] * 1e3:.3f}", f"{rd['max_penetration'] * 1e3:.2f}",
                             f"{st['max_penetration'] * 1e3:.2f}"])
        rigid_table += rigid_rows(name, model, q0, duration, args.repeat, mj[best], mj_elliptic)
        label, fmt = SANITY[name]
        sanity_rows.append([name, label, fmt(rd["pos"]), fmt(st["pos"]), fmt(st_elliptic["pos"])])
    rigid_table += rigid_motion_row(args.repeat)
    print(f"machine: {machine()}")
    print(f"dt = {DT * 1e3:g} ms; robodyn soft contact (spring-damper, stiction friction) with the stiffest k whose "
          f"advisor allows 2 ms, b = 0.5 sqrt(k); semi-implicit Euler; median of {args.repeat} runs, one thread\n")
    print(markdown_table(["scene", "bodies / nv", "simulated s", "robodyn k N/m / b N s/m", "advisor stable dt ms",
                          "robodyn steps/s",
                          "robodyn setup ms", "MuJoCo default steps/s", "ratio rd/MuJoCo", "MuJoCo elliptic steps/s",
                          "ratio rd/elliptic"], speed))
    print(f"\nStiff soft contact (k = {STIFF[0]:g} N/m, b = {STIFF[1]:g} N s/m) at the step its advisor allows, "
          "against MuJoCo at 2 ms: simulated seconds per wall-clock second\n")
    print(markdown_table(["scene", "robodyn dt ms", "robodyn steps/s", "robodyn sim s / s", "MuJoCo sim s / s",
                          "ratio", "robodyn max depth mm", "MuJoCo max depth mm"], stiff_rows))
    print("\nMuJoCo (defaults) steps/s by loop; the fastest is the reference above\n")
    print(markdown_table(["scene", "Python loop over mj_step", "mj_step(nstep=n)", "mujoco.rollout", "fastest"], loops))
    print("\nContacts per step (robodyn: detected / carrying force; MuJoCo: d.ncon) and penetration (mm)\n")
    print(markdown_table(["scene", "robodyn contacts", "robodyn loaded", "MuJoCo contacts", "MuJoCo elliptic contacts",
                          "robodyn final depth", "MuJoCo final depth", "robodyn max depth", "MuJoCo max depth"],
                         contact_rows))
    print("\n" + RIGID_CAPTION + "\n")
    print(markdown_table(RIGID_HEADER, rigid_table))
    print("\nSanity at the end of the run\n")
    print(markdown_table(["scene", "figure", "robodyn", "MuJoCo default", "MuJoCo elliptic"], sanity_rows))


if __name__ == "__main__":
    main()
