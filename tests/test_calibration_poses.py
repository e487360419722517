"""Pose selection: candidates within limits and away from singularities; selected poses beat
random ones on every observability index."""

import numpy as np
import pytest

import robodyn
from robodyn.calibration import candidate_poses, error_model, observability_index, read_poses, select_poses
from robodyn.calibration.identifiability import analyse, identification_jacobian
from robodyn.errors import DataError

TOOL = [0.05, 0.03, 0.1]


def test_observability_indices_follow_their_definitions():
    rng = np.random.default_rng(0)
    U, _ = np.linalg.qr(rng.normal(size=(12, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = np.array([4.0, 2.0, 0.5])
    J = U @ np.diag(s) @ V.T  # singular values 4, 2, 0.5; 4 poses of 3 rows
    assert observability_index(J, 4, "product") == pytest.approx((4 * 2 * 0.5) ** (1 / 3) / 2)
    assert observability_index(J, 4, "min_singular") == pytest.approx(0.5)
    assert observability_index(J, 4, "noise_amplification") == pytest.approx(0.25 / 4)
    with pytest.raises(DataError, match="criterion"):
        observability_index(J, 4, "trace")


def test_candidates_respect_limits_and_singularity_margin():
    model = robodyn.load("panda")
    Q = candidate_poses(model, 300, 1, limit_margin=0.05, singularity_margin=0.05)
    assert Q.shape == (300, 7)
    margin = np.minimum(0.05, 0.1 * (model.upper - model.lower))
    assert np.all(Q >= model.lower + margin - 1e-12) and np.all(Q <= model.upper - margin + 1e-12)
    J = robodyn.frame_jacobian(model, Q, "panda_link7", reference="aligned")
    s = np.linalg.svd(J, compute_uv=False)
    assert np.all(s[:, -1] / s[:, 0] >= 0.05)
    # without the filter some random poses are closer to a singularity than that
    R = candidate_poses(model, 300, 1, singularity_margin=None)
    s = np.linalg.svd(robodyn.frame_jacobian(model, R, "panda_link7", reference="aligned"), compute_uv=False)
    assert np.any(s[:, -1] / s[:, 0] < 0.05)


@pytest.mark.parametrize("robot,measure", [("puma560", "position"), ("ur5", "pose"), ("panda", "position")])
@pytest.mark.parametrize("criterion", ["product", "min_singular", "noise_amplification"])
def test_selected_poses_beat_random_poses(robot, measure, criterion):
    model = robodyn.load(robot)
    sel = select_poses(model, 30, measure=measure, criterion=criterion, tool_reference=TOOL, n_candidates=300, seed=2,
                       n_random=20)
    assert sel.q.shape == (30, model.nq)
    assert sel.index > np.max(sel.random_index)  # better than each of 20 random sets of 30 candidates
    # recompute the index independently of the selection code: SVD of the scaled Jacobian
    em = error_model(model, measure=measure, tool_reference=TOOL)
    idx = [em.index(n) for n in sel.parameters]
    J = identification_jacobian(em, np.zeros(em.n), sel.q)[:, idx] * em.column_scale()[idx]
    assert observability_index(J, 30, criterion) == pytest.approx(sel.index, rel=1e-9)
    # and fresh random poses within the limits do worse too
    Jr = identification_jacobian(em, np.zeros(em.n), candidate_poses(model, 30, 99))[:, idx] * em.column_scale()[idx]
    assert observability_index(Jr, 30, criterion) < sel.index
    assert "selected 30 of 300" in sel.summary()


def test_selection_uses_only_identifiable_parameters_and_writes_csv(tmp_path):
    model = robodyn.load("ur5")
    sel = select_poses(model, 20, measure="position", tool_reference=TOOL, n_candidates=200, seed=3)
    em = error_model(model, measure="position", tool_reference=TOOL)
    assert sel.parameters == analyse(em, sel.q).kept
    path = sel.to_csv(tmp_path / "poses.csv")
    assert path.read_text().splitlines()[0] == ",".join(f"q_{j}" for j in model.joint_names)
    assert np.array_equal(read_poses(model, path), sel.q)
    with pytest.raises(DataError, match="identifiable parameters"):
        select_poses(model, 5, measure="position", tool_reference=TOOL, n_candidates=50)
