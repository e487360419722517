"""Trajectory optimisation (robodyn.planning): direct collocation and Posa's method through contact.

Oracles independent of the planner's own code: robodyn.inverse_dynamics and frame_pose for the
symbolic graph; defects recomputed here with robodyn.forward_dynamics and the collocation rules
written out inline; closed forms for a 1-DoF double integrator (minimum effort and minimum time);
contact gaps from robodyn.detect_contacts and frame_pose, contact forces mapped with
robodyn.contact_jacobian; replays in robodyn.simulate.
"""

import os
import sys

import casadi  # the `plan` and `test` extras install it
import numpy as np
import pytest

import robodyn
from robodyn.errors import DataError, ModelError, PlanningError
from robodyn.planning import Limits, Plan, plan_motion, replay
from robodyn.planning.callback import InverseDynamicsCallback
from robodyn.planning.scenes import BoxPush
from robodyn.planning.symbolic import frame_position, inverse_dynamics_function

EXAMPLES = os.path.join(os.path.dirname(__file__), os.pardir, "examples")


def cart(mass: float = 2.0) -> robodyn.Model:
    """A 1-DoF double integrator: a cart of `mass` kg on a horizontal prismatic joint."""
    b = robodyn.ModelBuilder("cart")
    b.add_link("world")
    b.add_link("cart", mass=mass, inertia=np.eye(3) * 0.01)
    b.add_joint("x", "prismatic", "world", "cart", axis=(1, 0, 0), effort=100.0, velocity=100.0)
    return b.build()


def example(name):
    sys.path.insert(0, EXAMPLES)
    try:
        return __import__(name)
    finally:
        sys.path.remove(EXAMPLES)


# ------------------------------------------------------------------ the symbolic dynamics
@pytest.mark.parametrize("name", ["panda", "planar2", "puma560", "push_box"])
def test_symbolic_rnea_and_kinematics_match_robodyn(name, rng):
    m = BoxPush().model() if name == "push_box" else robodyn.load(name)
    f = inverse_dynamics_function(m)
    q = m.random_configuration(4, seed=1)
    q = np.where(np.isfinite(q), q, rng.normal(size=q.shape))
    v, a = rng.normal(size=(2, 4, m.nv))
    tau = np.asarray(f.map(4)(q.T, v.T, a.T)).T
    np.testing.assert_allclose(tau, robodyn.inverse_dynamics(m, q, v, a), atol=1e-10, rtol=1e-12)
    qs = casadi.SX.sym("q", m.nv)
    frame = m.frame_names[-1]
    pos = casadi.Function("p", [qs], [frame_position(m, qs, frame)])
    for k in range(4):
        np.testing.assert_allclose(np.asarray(pos(q[k])).ravel(), robodyn.frame_pose(m, q[k], frame)[:3, 3], atol=1e-12)


def test_callback_jacobian_is_robodyns_analytical_derivative(rng):
    m = robodyn.load("panda")
    cb, f = InverseDynamicsCallback(m), inverse_dynamics_function(m)
    q, v, a = (casadi.MX.sym(s, m.nv) for s in "qva")
    x = casadi.vertcat(q, v, a)
    J_cb = casadi.Function("j", [q, v, a], [casadi.jacobian(cb(q, v, a), x)])
    J_sym = casadi.Function("j", [q, v, a], [casadi.jacobian(f(q, v, a), x)])
    args = (m.random_configuration(seed=3), rng.normal(size=m.nv), rng.normal(size=m.nv))
    J = np.asarray(J_cb(*args))
    np.testing.assert_allclose(J, np.asarray(J_sym(*args)), atol=1e-9)
    np.testing.assert_allclose(J[:, 2 * m.nv:], robodyn.mass_matrix(m, args[0]), atol=1e-12)


# ------------------------------------------------------------------ free motion: closed forms
@pytest.mark.parametrize("midpoint_torque", ["free", "linear"])
def test_hermite_simpson_finds_the_minimum_effort_double_integrator(midpoint_torque):
    """min int u^2 dt, m x'' = u, rest to rest over d in T: u = m d (6 - 12 t/T) / T^2, cost 12 m^2 d^2 / T^3
    (linear in t, so both quadratic and first-order-hold torques represent it exactly)."""
    m, d, T = 2.0, 0.7, 1.5
    plan = plan_motion(cart(m), [0.0], [d], duration=T, knots=7, method="hermite-simpson",
                       midpoint_torque=midpoint_torque)
    s = plan.t / T
    np.testing.assert_allclose(plan.tau[:, 0], m * d * (6 - 12 * s) / T**2, atol=1e-6)
    np.testing.assert_allclose(plan.q[:, 0], d * (3 * s**2 - 2 * s**3), atol=1e-8)
    assert plan.cost == pytest.approx(12 * m**2 * d**2 / T**3, rel=1e-7)


def test_trapezoidal_converges_to_the_closed_form_at_second_order():
    m, d, T = 2.0, 0.7, 1.5
    exact = 12 * m**2 * d**2 / T**3
    errors = [abs(plan_motion(cart(m), [0.0], [d], duration=T, knots=K).cost / exact - 1) for K in (6, 11, 21)]
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5  # halving h: a quarter
    assert errors[2] < 0.01


def test_minimum_time_under_a_force_limit_is_bang_bang():
    """|u| <= u_max, minimum T: T* = 2 sqrt(m d / u_max)."""
    m, d, umax = 2.0, 0.5, 4.0
    model = cart(m)
    plan = plan_motion(model, [0.0], [d], duration=(0.2, 5.0), knots=21, effort_weight=0.0, time_weight=1.0,
                       limits=Limits.of(model, effort=[umax]))
    assert plan.duration == pytest.approx(2 * np.sqrt(m * d / umax), rel=0.03)
    assert np.abs(plan.tau).max() <= umax * (1 + 1e-8)
    assert np.mean(np.abs(plan.tau[:, 0]) > 0.99 * umax) > 0.7  # mostly at the limit


# ------------------------------------------------------------------ free motion: defects, limits, replay
def _defects_trapezoid(model, plan):
    h = plan.duration / (len(plan.t) - 1)
    acc = robodyn.forward_dynamics(model, plan.q, plan.v, plan.tau)
    dq = plan.q[1:] - plan.q[:-1] - h / 2 * (plan.v[1:] + plan.v[:-1])
    dv = plan.v[1:] - plan.v[:-1] - h / 2 * (acc[1:] + acc[:-1])
    return max(np.abs(dq).max(), np.abs(dv).max())


def _defects_simpson(model, plan):
    h = plan.duration / (len(plan.t) - 1)
    q, v, mid = plan.q, plan.v, plan.midpoints
    acc = robodyn.forward_dynamics(model, q, v, plan.tau)
    qc = (q[1:] + q[:-1]) / 2 + h / 8 * (v[:-1] - v[1:])
    vc = (v[1:] + v[:-1]) / 2 + h / 8 * (acc[:-1] - acc[1:])
    acc_c = robodyn.forward_dynamics(model, qc, vc, mid["tau"])
    dq = q[1:] - q[:-1] - h / 6 * (v[:-1] + 4 * vc + v[1:])
    dv = v[1:] - v[:-1] - h / 6 * (acc[:-1] + 4 * acc_c + acc[1:])
    return max(np.abs(dq).max(), np.abs(dv).max(), np.abs(vc - mid["v"]).max())


@pytest.mark.parametrize("method", ["trapezoidal", "hermite-simpson"])
def test_planar_arm_defects_limits_and_replay(method):
    model = robodyn.load("planar2")
    limits = Limits.of(model, effort=[22.0, 6.0], velocity=[4.0, 2.5])
    q0, qf = np.array([-np.pi / 2, 0.0]), np.array([0.3, 0.6])
    plan = plan_motion(model, q0, qf, duration=1.2, knots=21, method=method, limits=limits)
    assert plan.success and plan.iterations > 0
    defect = (_defects_trapezoid if method == "trapezoidal" else _defects_simpson)(model, plan)
    assert defect < 1e-6
    np.testing.assert_allclose(plan.q[[0, -1]], [q0, qf], atol=1e-9)
    np.testing.assert_allclose(plan.v[[0, -1]], 0.0, atol=1e-9)
    assert np.all(np.abs(plan.tau) <= limits.effort * (1 + 1e-7))
    assert np.all(np.abs(plan.v) <= limits.velocity * (1 + 1e-7))
    assert np.any(np.abs(plan.tau) >= limits.effort * (1 - 1e-4))  # a torque limit binds
    r = replay(model, plan, substeps=20)
    assert r.final_q_error < (0.15 if method == "trapezoidal" else 3e-3)  # rad; measured 0.08 and 7e-4


def test_end_effector_target_and_the_callback_agree():
    model = robodyn.load("planar2")
    goal = np.array([1.2, 0.9, 0.0])
    kw = dict(duration=1.0, knots=11, target=("tool", goal))
    plan = plan_motion(model, [-np.pi / 2, 0.2], **kw)
    assert np.linalg.norm(robodyn.frame_pose(model, plan.q[-1], "tool")[:3, 3] - goal) < 1e-8
    other = plan_motion(model, [-np.pi / 2, 0.2], dynamics="callback", max_iterations=1000, **kw)
    assert other.cost == pytest.approx(plan.cost, rel=1e-4)
    np.testing.assert_allclose(other.q, plan.q, atol=1e-3)
    soft = plan_motion(model, [-np.pi / 2, 0.2], target_weight=1e4, **{**kw, "target": ("tool", goal)})
    assert 1e-6 < np.linalg.norm(robodyn.frame_pose(model, soft.q[-1], "tool")[:3, 3] - goal) < 1e-2
    assert soft.cost < plan.cost  # a cost, not a constraint


# ------------------------------------------------------------------ free motion: bad input, failures
def test_bad_inputs_raise_named_errors():
    model = robodyn.load("planar2")
    q0, qf = [0.0, 0.0], [0.5, 0.5]
    with pytest.raises(DataError, match="step 2 is"):
        plan_motion(model, q0, qf, knots=5, duration=1.0, t=[0, 0.25, 0.5, 0.8, 1.0])
    with pytest.raises(DataError, match="3 values for 5 knots"):
        plan_motion(model, q0, qf, knots=5, duration=1.0, t=[0, 0.5, 1.0])
    with pytest.raises(DataError, match="span 2 s but duration is 1"):
        plan_motion(model, q0, qf, knots=3, duration=1.0, t=[0, 1.0, 2.0])
    with pytest.raises(DataError, match="knots must be an integer >= 3"):
        plan_motion(model, q0, qf, knots=2)
    with pytest.raises(DataError, match="2 finite numbers"):
        plan_motion(model, q0, [0.5, 0.5, 0.5])
    with pytest.raises(DataError, match="method must be one of"):
        plan_motion(model, q0, qf, method="euler")
    with pytest.raises(DataError, match="needs a goal"):
        plan_motion(model, q0)
    limits = Limits.of(model, lower=[-1, -1], upper=[1, 1], velocity=[0.2, 5.0])
    with pytest.raises(DataError, match=r"joint 'joint1'.*velocity limit 0.2"):
        plan_motion(model, q0, qf, duration=1.0, limits=limits)
    with pytest.raises(DataError, match=r"qf puts joint 'joint2' at 1.5.*outside its position limits"):
        plan_motion(model, q0, [0.1, 1.5], limits=limits)
    with pytest.raises(DataError, match="limits: velocity must be 2 numbers"):
        Limits.of(model, velocity=[1.0, 2.0, 3.0])
    with pytest.raises(ModelError, match="free joints"):
        plan_motion(robodyn.load("box_on_plane"), np.zeros(7), np.zeros(7))


def test_unreachable_target_reports_ipopt_status_and_the_last_iterate(tmp_path):
    model = robodyn.load("planar2")  # reach 2 m
    with pytest.raises(PlanningError) as err:
        plan_motion(model, [0.0, 0.0], duration=1.0, knots=7, target=("tool", [3.0, 0.0, 0.0]), max_iterations=200)
    e = err.value
    assert e.status and e.status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert e.status in str(e) and "end-effector target missed by" in str(e)
    assert isinstance(e.plan, Plan) and not e.plan.success and e.plan.q.shape == (7, 2)
    assert e.plan.metrics["target_error_m"] > 0.9  # the tool can get no closer than 1 m
    back = Plan.load(e.plan.save(tmp_path / "failed.npz"))
    np.testing.assert_array_equal(back.q, e.plan.q)
    assert back.status == e.status


def test_infeasible_torque_limits_name_the_limit():
    """Too weak to hold the arm against gravity: IPOPT fails, and the report names the active limits."""
    model = robodyn.load("planar2")
    limits = Limits.of(model, effort=[0.5, 0.5])
    with pytest.raises(PlanningError, match=r"effort limit of 'joint1' on \d+% of knots") as err:
        plan_motion(model, [0.0, 0.0], [0.1, 0.0], duration=1.0, knots=7, limits=limits, max_iterations=100)
    assert err.value.plan is not None


# ------------------------------------------------------------------ through contact (examples/plan_push_box.py)
@pytest.fixture(scope="module")
def pushed():
    return example("plan_push_box").main(verbose=False)


def _world_jacobian(model, q, ga, gb, point):
    """(3, nv) world-axes Jacobian of geometry gb's velocity relative to ga's at `point`, row by row
    from robodyn.contact_jacobian (its first row is along the normal given)."""
    return np.array([robodyn.contact_jacobian(model, q, ga, gb, point, e)[0] for e in np.eye(3)])


def test_push_box_obeys_the_dynamics_with_robodyns_contact_jacobians(pushed):
    model, plan = pushed.model, pushed.plan
    scene, (ground, box, finger) = BoxPush(), range(3)
    h = plan.duration / (len(plan.t) - 1)
    worst = 0.0
    for k in range(1, len(plan.t)):
        q, T = plan.q[k], robodyn.frame_pose(model, plan.q[k], "box")
        tau = plan.tau[k].copy()
        for j, sx in enumerate((-1, 1)):  # corners on the ground: force on the box
            corner = T[:3, :3] @ [sx * scene.width / 2, 0, -scene.height / 2] + T[:3, 3]
            F = plan.normal_force[k, j] * np.array([0, 0, 1.0]) + plan.friction_force[k, j] * np.array([1.0, 0, 0])
            tau += _world_jacobian(model, q, ground, box, corner).T @ F
        n, t = -T[:3, 0], T[:3, 2]  # the left face's outward normal and its tangent
        c = robodyn.frame_pose(model, q, "finger")[:3, 3] - scene.finger_radius * n
        F = plan.normal_force[k, 2] * n + plan.friction_force[k, 2] * t
        tau += _world_jacobian(model, q, box, finger, c).T @ F
        acc = robodyn.forward_dynamics(model, q, plan.v[k], tau)
        worst = max(worst, np.abs(plan.v[k] - plan.v[k - 1] - h * acc).max(),
                    np.abs(plan.q[k] - plan.q[k - 1] - h * plan.v[k]).max())
    assert worst < 1e-6
    assert plan.q[-1, model.joint_id("box_x")] == pytest.approx(0.3, abs=1e-9)
    np.testing.assert_allclose(plan.v[-1], 0.0, atol=1e-9)


def test_push_box_complementarity_and_friction_from_independent_gaps(pushed):
    model, plan = pushed.model, pushed.plan
    scene = BoxPush()
    for k in range(1, len(plan.t)):
        contacts = robodyn.detect_contacts(model, plan.q[k], margin=1.0)
        pair = [tuple(g) for g in contacts.geometry.tolist()]
        finger_gap = min(g for p, g in zip(pair, contacts.gap, strict=True) if p == (1, 2))
        T = robodyn.frame_pose(model, plan.q[k], "box")
        corner_z = [(T[:3, :3] @ [sx * scene.width / 2, 0, -scene.height / 2] + T[:3, 3])[2] for sx in (-1, 1)]
        ground_gap = min(g for p, g in zip(pair, contacts.gap, strict=True) if p == (0, 1))
        assert min(corner_z) == pytest.approx(ground_gap, abs=1e-9)  # robodyn's box-plane detection agrees
        gaps = np.array(corner_z + [finger_gap])
        assert np.all(gaps > -1e-7) and np.all(plan.normal_force[k] > -1e-7)
        assert np.all(np.abs(gaps * plan.normal_force[k]) < 1e-6)  # complementarity after the relaxation
        mu = np.array([scene.mu_ground, scene.mu_ground, scene.mu_finger])
        assert np.all(np.abs(plan.friction_force[k]) <= mu * plan.normal_force[k] + 1e-7)  # inside the cone
        slide = plan.v[k, model.joint_id("box_x")]
        if abs(slide) > 1e-3 and abs(plan.v[k, model.joint_id("box_pitch")]) < 1e-6:  # sliding flat: opposes it
            for j in (0, 1):
                assert plan.friction_force[k, j] == pytest.approx(-np.sign(slide) * mu[j] * plan.normal_force[k, j],
                                                                  abs=1e-5)
    assert plan.metrics["complementarity"] < 1e-6
    assert [s.eps for s in plan.solves] == sorted((s.eps for s in plan.solves), reverse=True)
    assert all(s.success for s in plan.solves)


def test_push_box_discovers_the_contact_and_replays_in_the_rigid_simulator(pushed):
    plan = pushed.plan
    touching = plan.normal_force[:, 2] > 1e-3
    assert not touching[:2].any() and touching[-1]  # the finger starts 0.1 m away and ends holding the box
    assert 1 < np.argmax(touching) < len(touching) // 2
    box_moving = np.abs(plan.v[:, 0]) > 1e-3
    assert box_moving.any() and not (box_moving & ~touching).any()  # the box moves only when pushed
    same_step = next(r for label, r in pushed.replays.items() if "0.1 s" in label)
    assert same_step.final_q_error < 1e-5  # robodyn's rigid contact, the plan's step: the same motion
    finer = next(r for label, r in pushed.replays.items() if "0.01 s" in label)
    assert finer.final_q_error < 0.1  # m: a tenth of the step; the coarse plan's box slides 4 cm further


def test_arm_push_example_finds_its_own_contact_schedule():
    """Example (c): a two-link arm pushes the box; recomputed gaps (robodyn.detect_contacts) and
    forces are complementary, and the replays land near the plan."""
    ex = example("plan_arm_push").main(verbose=False)
    model, plan = ex.model, ex.plan
    assert plan.success and plan.metrics["max_defect"] < 1e-6 and plan.metrics["complementarity"] < 1e-6
    names = list(plan.contact_names)
    tip_box, tip_ground = names.index("tip-box"), names.index("tip-ground")
    for k in range(1, len(plan.t)):
        c = robodyn.detect_contacts(model, plan.q[k], margin=1.0)
        gaps = {tuple(g): d for g, d in zip(c.geometry.tolist(), c.gap, strict=True)}
        for j, pair in ((tip_box, (1, 2)), (tip_ground, (0, 2))):
            assert abs(gaps[pair] * plan.normal_force[k, j]) < 1e-6
            assert gaps[pair] > -1e-7
    touched = plan.normal_force[:, tip_box] > 1e-3
    assert not touched[:3].any() and touched.any()  # the tip reaches the box only after a while
    assert plan.q[-1, model.joint_id("box_x")] == pytest.approx(0.3, abs=1e-9)
    assert abs(plan.metrics["replay_tracked_final_box_x"] - 0.3) < 0.05  # m, measured 0.002
    assert plan.metrics["replay_open_loop_final_q_error"] < 0.3  # measured 0.08: impacts resolved at 7.5 ms


def test_contact_solver_failure_keeps_the_status_and_the_last_iterate():
    from robodyn.planning import plan_through_contact

    scene = BoxPush()
    model = scene.model()
    with pytest.raises(PlanningError, match=r"Maximum_Iterations_Exceeded at eps = 0.1 \(solve 1 of 7\)") as err:
        plan_through_contact(model, scene.contacts(), scene.start(model), actuated=["finger_x", "finger_z"],
                             goal={"box_x": 0.3}, knots=7, max_iterations=3)
    plan = err.value.plan
    assert err.value.status == "Maximum_Iterations_Exceeded" and not plan.success
    assert len(plan.solves) == 1 and plan.solves[0].iterations == 3 and plan.normal_force.shape == (7, 3)


def test_contact_bad_inputs():
    from robodyn.planning import PointOnPlane, plan_through_contact

    scene = BoxPush()
    model = scene.model()
    q0 = scene.start(model)
    kw = dict(actuated=["finger_x", "finger_z"], goal={"box_x": 0.3}, knots=5)
    with pytest.raises(DataError, match="non-increasing"):
        plan_through_contact(model, scene.contacts(), q0, eps_schedule=(1e-3, 1e-1), **kw)
    sunk = q0.copy()
    sunk[model.joint_id("box_z")] = 0.03
    with pytest.raises(DataError, match="left_corner-ground' in penetration"):
        plan_through_contact(model, scene.contacts(), sunk, **kw)
    with pytest.raises(ModelError, match="finger_y"):
        plan_through_contact(model, scene.contacts(), q0, **{**kw, "actuated": ["finger_y"]})
    bad = PointOnPlane("bad", "box", (0, 0, 0), None, (0, 0, 0), (0, 0, 2.0), (1, 0, 0), 0.5)
    with pytest.raises(DataError, match="orthogonal unit vectors"):
        plan_through_contact(model, [bad], q0, **kw)


# ------------------------------------------------------------------ the Panda example and the command line
def test_panda_example_minimum_effort_under_limits():
    ex = example("plan_panda").main(verbose=False)
    model, plan = ex.model, ex.plan
    assert plan.success and plan.method == "hermite-simpson"
    assert _defects_simpson(model, plan) < 1e-6
    effort = 0.25 * model.effort_limit
    assert np.all(np.abs(plan.tau) <= effort * (1 + 1e-7)) and np.any(np.abs(plan.tau) >= effort * (1 - 1e-4))
    assert plan.metrics["replay_final_q_error"] < 1e-3  # rad, RK4 replay of the optimised torques


def test_cli_plan_writes_the_folder_and_reports_failure(tmp_path, monkeypatch, capsys):
    from robodyn.cli import main
    from robodyn.planning import examples

    out = tmp_path / "plan"
    assert main(["plan", "push-box", "--knots", "11", "-o", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"plan.npz", "report.md", "states.png", "torques.png",
                                                "contact_forces.png"}
    plan = Plan.load(out / "plan.npz")
    assert len(plan.t) == 11 and plan.metrics["complementarity"] < 1e-6 and plan.contact_names
    assert "Solve_Succeeded" in (out / "report.md").read_text()

    def fail(**_):
        raise PlanningError("IPOPT stopped with status Infeasible_Problem_Detected", "Infeasible_Problem_Detected",
                            plan)

    monkeypatch.setitem(examples.EXAMPLES, "push-box", fail)
    assert main(["plan", "push-box", "-o", str(out)]) == 1
    assert (out / "failed-plan.npz").exists() and not (out / "plan.npz").exists()
    assert "FAILED" in (out / "report.md").read_text()
    assert "Infeasible_Problem_Detected" in capsys.readouterr().out
