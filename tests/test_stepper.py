"""The staged stepper's contract: one law per controller (Python and compiled agree, PID included),
any controller failure keeps the partial run, Ctrl-C returns it, free-space results are unchanged
by the contact stages."""

import numpy as np
import pytest

import robodyn
from robodyn.control import PID, quintic

PANDA = robodyn.load("panda")
Q0 = PANDA.named_configurations["home"]


def test_python_pid_is_the_compiled_pid_with_anti_windup():
    ref = quintic(Q0, Q0 + 0.2, 0.3)
    kp, ki, kd = np.linspace(40, 80, 7), np.linspace(300, 600, 7), np.linspace(2, 6, 7)
    tau_max, dt = 5.0, 1e-3
    compiled = robodyn.simulate(PANDA, PID(kp, ki, kd, integral_limit=2.0), Q0, None, 0.5, dt, reference=ref,
                                torque_limits=tau_max)
    python_pid = PID(kp, ki, kd, integral_limit=2.0, dt=dt, torque_limit=tau_max)
    from_python = robodyn.simulate(PANDA, lambda *state: python_pid(*state), Q0, None, 0.5, dt, reference=ref,
                                   torque_limits=tau_max)
    assert np.abs(compiled.tau[:-1]).max() == pytest.approx(tau_max)  # saturation (and so the freeze) happens
    np.testing.assert_array_equal(from_python.tau[:-1], compiled.tau[:-1])
    np.testing.assert_array_equal(from_python.q, compiled.q)


class Exploding:
    """A controller that works for a while, then raises `error`."""

    def __init__(self, error, after=5):
        self.error, self.after, self.calls = error, after, 0

    def __call__(self, t, q, v, qd, vd, ad):
        self.calls += 1
        if self.calls > self.after:
            raise self.error
        return np.zeros(7)


@pytest.mark.parametrize("error", [RuntimeError("solver failed"), ZeroDivisionError("1/0"), KeyError("gain")])
def test_any_controller_exception_is_a_simulation_error_with_the_partial_run(error):
    with pytest.raises(robodyn.SimulationError, match=rf"raised {type(error).__name__} at step 5 ") as err:
        robodyn.simulate(PANDA, Exploding(error), Q0, None, 0.1, 1e-3)
    partial = err.value.result
    assert len(partial.t) == 6 and np.all(np.isfinite(partial.q))


def test_ctrl_c_returns_the_partial_trajectory():
    with pytest.warns(UserWarning, match="interrupted at step 7"):
        traj = robodyn.simulate(PANDA, Exploding(KeyboardInterrupt(), after=7), Q0, None, 0.1, 1e-3)
    assert traj.meta["interrupted"] and len(traj.t) == 8
    assert np.all(np.isfinite(traj.q))


def test_built_in_controller_drives_the_robot_of_a_scene():
    """A robot beside a free body: the law drives the robot's joints; the body gets no torque."""
    from robodyn.control import ComputedTorque
    from robodyn.robots.scenes import free_box

    scene = PANDA.combined(free_box(position=(2.0, 0.0, 1.0)))
    ref = quintic(Q0, Q0 + 0.3, 0.4)
    q0 = scene.initial_configuration()
    q0[:7] = Q0
    alone = robodyn.simulate(PANDA, ComputedTorque.from_bandwidth(PANDA, 20.0), Q0, None, 0.4, 1e-3, reference=ref)
    both = robodyn.simulate(scene, ComputedTorque.from_bandwidth(PANDA, 20.0), q0, None, 0.4, 1e-3, reference=ref)
    np.testing.assert_allclose(both.q[:, :7], alone.q, atol=1e-12)
    assert np.all(both.tau[:-1, 7:] == 0.0)
    assert both.q[-1, 9] < 1.0 - 0.5 * 9.81 * 0.4**2 + 1e-3  # the box fell freely
    with pytest.raises(robodyn.DataError, match="starts with a free joint"):
        robodyn.simulate(free_box().combined(PANDA), ComputedTorque.from_bandwidth(PANDA, 20.0))
    with pytest.raises(robodyn.DataError, match="not the plant's joints"):
        robodyn.simulate(robodyn.load("ur5").combined(free_box()), ComputedTorque.from_bandwidth(PANDA, 20.0))


def test_bad_noise_huge_runs_and_bad_trajectory_files_are_named(tmp_path):
    with pytest.raises(robodyn.DataError, match="SensorNoise q"):
        robodyn.SensorNoise(q=-1.0)
    with pytest.raises(robodyn.DataError, match="SensorNoise v"):
        robodyn.SensorNoise(v=float("nan"))
    with pytest.raises(robodyn.DataError, match="GiB"):
        robodyn.simulate(PANDA, None, Q0, None, 1e9, 1e-3)  # refused before any allocation
    pickled = tmp_path / "run.npz"
    import pickle

    pickled.write_bytes(pickle.dumps({"t": [0.0]}))
    with pytest.raises(robodyn.DataError, match="pickle"):
        robodyn.Trajectory.load(pickled)
    partial = tmp_path / "partial.npz"
    np.savez(partial, t=np.zeros(2))
    with pytest.raises(robodyn.DataError, match="missing arrays"):
        robodyn.Trajectory.load(partial)
