"""Identifiability: the parameters removed are exactly those whose effect the kept ones reproduce,
checked through robodyn's forward kinematics, and the counts are the known minimal numbers."""

import numpy as np
import pytest

import robodyn
from robodyn.calibration import analyse, error_model, identification_jacobian

TOOL = [0.05, 0.03, 0.1]


def measurements_of(em, p, Q):
    """The measurement vector through robodyn.frame_pose of the corrected Model (the oracle)."""
    k = em.apply(p)
    T = k.base @ robodyn.frame_pose(k.model, Q, em.frame) @ k.tool
    if em.measure == "position":
        return T[:, :3, 3].ravel()
    return np.concatenate([T[:, :3, 3].ravel(), T[:, :3, :3].ravel()])


@pytest.fixture(scope="module", params=[("panda", "position"), ("panda", "pose"), ("ur5", "position"),
                                        ("ur5", "pose"), ("puma560", "position"), ("puma560", "pose")],
                ids=lambda c: f"{c[0]}-{c[1]}")
def case(request):
    robot, measure = request.param
    model = robodyn.load(robot)
    em = error_model(model, measure=measure, tool_reference=TOOL)
    Q = model.random_configuration(30, np.random.default_rng(7))
    return model, em, Q, analyse(em, Q)


def test_counts_are_the_minimal_parameter_numbers(case):
    """4 per revolute joint plus 6 (pose) or 3 (position): Everett, Driels and Mooring (1987)."""
    model, em, Q, ident = case
    assert len(ident.kept) == 4 * model.nq + (6 if em.measure == "pose" else 3)
    assert len(ident.kept) + len(ident.removed) == int(em.default_free().sum())
    assert all(r.structural for r in ident.removed)
    assert np.isfinite(ident.condition_number) and ident.condition_number > 1
    assert all(abs(r) > 0.9 for _, _, r in ident.correlations)


def test_removed_parameters_have_no_effect_and_kept_ones_do(case):
    """Perturb one parameter and let the kept parameters compensate as well as they can (least
    squares on the Jacobian); then evaluate the measurements with the forward kinematics. A
    removed parameter leaves them unchanged (to second order, ~1e-12 m); a kept one cannot be
    compensated."""
    model, em, Q, ident = case
    J = identification_jacobian(em, np.zeros(em.n), Q)
    kept = [em.index(n) for n in ident.kept]
    y0 = measurements_of(em, np.zeros(em.n), Q)
    eps = 1e-6
    for name in ident.removed_names + ident.kept:
        j = em.index(name)
        others = [k for k in kept if k != j]
        c = np.linalg.lstsq(J[:, others], J[:, j], rcond=None)[0]
        p = np.zeros(em.n)
        p[j] = eps
        p[others] = -eps * c
        change = np.abs(measurements_of(em, p, Q) - y0).max()
        if name in ident.removed_names:
            assert change < 1e-11, f"{name} (removed) changes the measurements by {change:.3g} m"
        else:
            assert change > 1e-4 * eps, f"{name} (kept) can be compensated by the others ({change:.3g} m)"


def test_first_joint_offset_duplicates_the_base_rotation():
    model = robodyn.load("panda")
    em = error_model(model, measure="position", tool_reference=TOOL)
    Q = model.random_configuration(30, np.random.default_rng(8))
    ident = analyse(em, Q)
    removed = {r.name: r for r in ident.removed}
    r = removed["panda_joint1.offset"]
    assert "base.rz" in r.reason and dict(r.combination) == pytest.approx({"base.rz": 1.0})
    # the same statement through the kinematics: turning joint 1 by +e and the base by -e changes nothing
    p = em.vector({"panda_joint1.offset": 0.01, "base.rz": -0.01})
    assert np.abs(measurements_of(em, p, Q) - measurements_of(em, np.zeros(em.n), Q)).max() < 1e-14
    # the last joint's offset only turns a point about the last axis: the tool position absorbs it
    assert set(dict(removed["panda_joint7.offset"].combination)) == {"tool.x", "tool.y"}
    # with the base rotation fixed (a surveyed base), joint 1's offset becomes identifiable
    ident = analyse(em, Q, em.free_mask(fixed=("base.rz",)))
    assert "panda_joint1.offset" in ident.kept


def test_target_on_the_last_axis_hides_that_joint():
    model = robodyn.load("panda")
    em = error_model(model, measure="position", tool_reference=[0.0, 0.0, 0.1])  # on panda_joint7's axis
    ident = analyse(em, model.random_configuration(30, np.random.default_rng(9)))
    r = {x.name: x for x in ident.removed}["panda_joint7.offset"]
    assert "no effect" in r.reason


def test_poses_that_do_not_move_a_joint_are_reported():
    model = robodyn.load("puma560")
    em = error_model(model, measure="pose", tool_reference=TOOL)
    Q = model.random_configuration(30, np.random.default_rng(10))
    Q[:, 5] = 0.3  # joint 6 never moves
    ident = analyse(em, Q)
    data = [r for r in ident.removed if not r.structural]
    assert data and all("not excited by these 30 poses" in r.reason for r in data)
    assert any(r.name.startswith("joint5.") for r in data)


@pytest.mark.parametrize("kind", ["dh", "joint"])
@pytest.mark.parametrize("measure", ["position", "pose"])
def test_prismatic_joints_count_two(kind, measure):
    """The Stanford arm (joint 3 prismatic): 4 R + 2 P + 6 (pose) or + 3 (position) parameters."""
    rows = [(0.0, -np.pi / 2, 0.412, 0.0, "revolute"), (0.0, np.pi / 2, 0.154, 0.0, "revolute"),
            (0.0, 0.0, 0.3, -np.pi / 2, "prismatic"), (0.0, -np.pi / 2, 0.0, 0.0, "revolute"),
            (0.0, np.pi / 2, 0.0, 0.0, "revolute"), (0.0, 0.0, 0.263, 0.0, "revolute")]
    model = robodyn.Model.from_dh([dict(a=a, alpha=al, d=d, theta=t, joint=j, lower=-2.5 if j == "revolute" else 0.0,
                                        upper=2.5 if j == "revolute" else 0.5) for a, al, d, t, j in rows])
    em = error_model(model, measure=measure, kind=kind, tool_reference=TOOL)
    ident = analyse(em, model.random_configuration(60, np.random.default_rng(11)))
    assert len(ident.kept) == 4 * 5 + 2 * 1 + (6 if measure == "pose" else 3)
    if kind == "dh":
        assert em.parameters[em.index("joint3.d")].free  # the prismatic joint's offset stays free
