"""Inputs of every kind at the public boundary: dtypes, layouts, read-only arrays, empty batches,
near-degenerate joint axes."""

import numpy as np
import pinocchio as pin
import pytest

import robodyn

PANDA = robodyn.load("panda")
Q = PANDA.random_configuration(seed=0)
V = np.linspace(-1, 1, 7)


@pytest.mark.parametrize("convert", [
    lambda x: x.astype(np.float32), lambda x: np.round(x).astype(int), lambda x: np.repeat(x, 2)[::2],
    lambda x: x.tolist(), lambda x: (lambda y: (y.setflags(write=False), y)[1])(x.copy()),
    lambda x: np.repeat(x, 2)[::-2][::-1], lambda x: x.astype(">f8"), lambda x: np.asfortranarray(np.stack([x, x]))[0],
], ids=["float32", "int", "strided", "list", "read-only", "negative-stride", "big-endian", "fortran-row"])
def test_any_array_like_gives_the_float64_result(convert):
    q, v = convert(Q), convert(V)
    qf, vf = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    for fn in (lambda q, v: robodyn.inverse_dynamics(PANDA, q, v, v), lambda q, v: robodyn.forward_dynamics(PANDA, q, v, v),
               lambda q, v: robodyn.mass_matrix(PANDA, q), lambda q, v: robodyn.coriolis_matrix(PANDA, q, v),
               lambda q, v: robodyn.joint_torque_regressor(PANDA, q, v, v),
               lambda q, v: robodyn.frame_jacobian(PANDA, q, "panda_hand_tcp")):
        np.testing.assert_array_equal(fn(q, v), fn(qf, vf))


@pytest.mark.parametrize("name", ["panda", "puma560"])
def test_one_sample_equals_a_batch_of_one(name):
    """The single-sample fast paths (straight to a kernel's entry point) against the batch path."""
    model = robodyn.load(name)
    q, v, a = model.random_configuration(seed=3), np.linspace(-1, 1, model.nv), np.linspace(2, -1, model.nv)
    for fn in (lambda q, v, a: robodyn.inverse_dynamics(model, q, v, a, friction=True),
               lambda q, v, a: robodyn.forward_dynamics(model, q, v, a, armature=False),
               lambda q, v, a: robodyn.mass_matrix(model, q), lambda q, v, a: robodyn.coriolis_matrix(model, q, v),
               lambda q, v, a: robodyn.joint_torque_regressor(model, q, v, a, friction=True, offset=True)):
        np.testing.assert_array_equal(fn(q, v, a), fn(q[None], v[None], a[None])[0])


def test_empty_batches():
    empty = np.zeros((0, 7))
    assert robodyn.inverse_dynamics(PANDA, Q, empty, V).shape == (0, 7)
    assert robodyn.forward_dynamics(PANDA, empty, V, V).shape == (0, 7)
    assert robodyn.mass_matrix(PANDA, empty).shape == (0, 7, 7)
    assert robodyn.coriolis_matrix(PANDA, Q, empty).shape == (0, 7, 7)
    assert robodyn.frame_velocity(PANDA, Q, empty, "panda_hand").shape == (0, 6)
    assert robodyn.forward_kinematics(PANDA, empty).frames.shape == (0, PANDA.nframes, 4, 4)


def test_joint_axes_near_minus_z_are_exact():
    """CAD exports write axes like '-2e-6 0 -1': kinematics and dynamics must stay exact there."""
    axes = ["0 0 -1", "1e-7 0 -1", "-2e-6 1e-6 -1", "0 1e-9 1", "0 -1 1e-12"]
    links = "".join(f'<link name="l{k}"><inertial><origin xyz="0.1 0.02 0.1"/><mass value="1.5"/>'
                    f'<inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.025"/></inertial></link>'
                    for k in range(len(axes) + 1))
    joints = "".join(f'<joint name="j{k}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/>'
                     f'<origin xyz="0 0.1 0.2" rpy="0.3 0 0.1"/><axis xyz="{a}"/>'
                     f'<limit lower="-3" upper="3" effort="10" velocity="2"/></joint>' for k, a in enumerate(axes))
    urdf = f'<?xml version="1.0"?><robot name="axes">{links}{joints}</robot>'
    model, pm = robodyn.Model.from_urdf(urdf), pin.buildModelFromXML(urdf)
    pd = pm.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, a = rng.uniform(-2, 2, 5), rng.normal(size=5), rng.normal(size=5)
        np.testing.assert_allclose(robodyn.inverse_dynamics(model, q, v, a, friction=False, armature=False),
                                   pin.rnea(pm, pd, q, v, a), atol=1e-12)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(robodyn.frame_pose(model, q, "l5"), pd.oMf[pm.getFrameId("l5")].homogeneous,
                                   atol=1e-14)


def test_zero_quaternion_is_an_error():
    floating = robodyn.Model.from_urdf(PANDA.source, floating_base=True)
    q = floating.neutral_configuration()
    q[3:7] = 0.0
    for fn in (lambda: robodyn.inverse_dynamics(floating, q, np.zeros(13), np.zeros(13)),
               lambda: robodyn.frame_pose(floating, q, "panda_hand"), lambda: robodyn.integrate(floating, q, np.zeros(13))):
        with pytest.raises(robodyn.DataError, match=r"quaternion of free joint 'root_joint' is zero"):
            fn()


def test_models_are_immutable_including_named_configurations():
    p = robodyn.load("panda")
    with pytest.raises(ValueError):
        p.named_configurations["home"][0] = 1.0
    with pytest.raises(TypeError):
        p.named_configurations["new"] = np.zeros(7)
    assert robodyn.load("panda").named_configurations["home"][1] == pytest.approx(-np.pi / 4)


def test_builtin_urdf_robots_take_loader_options():
    floating = robodyn.load("panda", floating_base=True)
    assert floating.nq == 14 and floating.joint_types[0] == "free"
    assert "home" not in floating.named_configurations  # a 7-joint pose does not fit nq = 14
    checked = robodyn.load("panda", check_inertia=True)
    np.testing.assert_array_equal(checked.named_configurations["home"], [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0,
                                                                        np.pi / 2, np.pi / 4])
    with pytest.raises(robodyn.DataError, match="does not take options"):
        robodyn.load("puma560", floating_base=True)
    np.testing.assert_array_equal(checked.home_configuration(), checked.named_configurations["home"])
    np.testing.assert_array_equal(floating.home_configuration(), floating.neutral_configuration())


def test_single_sample_kernels_are_compiled_for_one_signature_only():
    """Importing compiles none of them; once compiled, other input types raise TypeError (so the
    public functions fall back to converting) instead of compiling again."""
    import subprocess
    import sys
    check = ("from robodyn.kernels import aba, coriolis, crba, regressor, rnea; "
             "names = {'rnea_one', 'crba_one', 'aba_one', 'coriolis_one', 'regressor_one'}; "
             "assert not names & set().union(*(vars(m) for m in (rnea, crba, aba, coriolis, regressor)))")
    subprocess.run([sys.executable, "-c", "import robodyn; " + check], check=True)
    from robodyn.kernels import rnea as kernels
    with pytest.raises(AttributeError, match="no attribute 'rnea_two'"):
        _ = kernels.rnea_two
    robodyn.inverse_dynamics(PANDA, Q, V, V)
    mf, mi = PANDA.packed.mf, PANDA.packed.mi
    with pytest.raises(TypeError):
        kernels.rnea_one(mf, mi, Q.astype(np.float32), V, V, 0, np.empty(7))
    assert len(kernels.rnea_one.signatures) == 1


def test_read_only_external_forces_give_the_writable_result():
    F = np.linspace(-1, 1, PANDA.nbodies * 6).reshape(PANDA.nbodies, 6)
    frozen = F.copy()
    frozen.setflags(write=False)
    for fn in (robodyn.inverse_dynamics, robodyn.forward_dynamics):
        np.testing.assert_array_equal(fn(PANDA, Q, V, V, f_ext=frozen), fn(PANDA, Q, V, V, f_ext=F))
        batch = fn(PANDA, np.stack([Q, Q]), V, V, f_ext=frozen)  # one force set for a batch
        np.testing.assert_array_equal(batch[1], fn(PANDA, Q, V, V, f_ext=F))


@pytest.mark.parametrize("fn", [
    lambda q: robodyn.gravity_torques(PANDA, q), lambda q: robodyn.bias_torques(PANDA, q, V),
    lambda q: robodyn.coriolis_torques(PANDA, q, V), lambda q: robodyn.kinetic_energy(PANDA, q, V),
    lambda q: robodyn.potential_energy(PANDA, q)], ids=["gravity", "bias", "coriolis", "kinetic", "potential"])
def test_one_bad_sample_is_not_called_a_batch(fn):
    q = Q.copy()
    q[2] = np.nan
    with pytest.raises(robodyn.DataError, match=r"^q is not finite: coordinate 'panda_joint3'"):
        fn(q)
    with pytest.raises(robodyn.DataError, match=r"^q is not finite in sample 1: coordinate 'panda_joint3'"):
        fn(np.stack([Q, q]))


def test_import_compiles_and_loads_no_kernel():
    """`import robodyn` neither compiles nor loads from the cache any compiled function (the
    fixed-signature helpers compile when first called), and sets up no on-disk cache."""
    import subprocess
    import sys
    check = ("import sys, robodyn; from numba.core.registry import CPUDispatcher; "
             "ds = [d for m in list(sys.modules.values()) if getattr(m, '__name__', '').startswith('robodyn') "
             "for d in vars(m).values() if isinstance(d, CPUDispatcher)]; "
             "assert len(ds) > 100 and not any(d.overloads for d in ds), [d for d in ds if d.overloads]; "
             "lazy = [d for d in ds if type(d._cache).__name__ == '_CacheOnFirstCompile']; "
             "assert len(lazy) > 100 and all(vars(d._cache)['_cache'] is None for d in lazy)")
    subprocess.run([sys.executable, "-c", check], check=True)
