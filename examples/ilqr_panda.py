"""iLQR: the Panda swings from its home pose to a target joint configuration in minimum effort.

    python examples/ilqr_panda.py [--iterations 50]

The dynamics are robodyn's own simulation step (semi-implicit Euler at dt = 10 ms, 1 s, 100
steps) and its analytical derivatives, robodyn.step_derivatives. The cost is the effort
sum 1/2 r |tau|^2 dt (N^2 m^2 s) plus a terminal cost on the configuration and velocity errors.
iLQR (Li and Todorov 2004; Tassa, Erez and Todorov 2012): linearise along the rollout, a
Riccati backward pass for the feedback law du = k + K dx, and a forward pass with a line search
on k and a Levenberg-Marquardt regulariser on Quu. The result is replayed open loop in
robodyn.simulate, which must land where the plan did.

The arm starts at rest in its home pose under its gravity torques and must arrive at rest at the
target after 1 s; with effort the only running cost, it lets gravity do much of the swinging
(the terminal cost asks for rest at t = 1 s, not for holding the pose afterwards).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

import numpy as np

import robodyn

DT, STEPS = 0.01, 100
TARGET_OFFSET = np.array([0.8, 0.5, -0.6, 0.7, 0.6, -0.5, 0.8])  # rad, from the home pose
EFFORT_WEIGHT = 1e-2  # r, 1 / (N^2 m^2)
TERMINAL_Q, TERMINAL_V = 1e4, 1e3  # terminal weights on the q error (1/rad^2) and the v error (s^2/rad^2)


@dataclass
class Result:
    q: np.ndarray  # (STEPS + 1, nq) planned configurations
    v: np.ndarray  # (STEPS + 1, nv) planned velocities
    tau: np.ndarray  # (STEPS, nv) torques, N m
    target: np.ndarray
    costs: list[float] = field(default_factory=list)  # cost after each iteration (costs[0]: the initial guess)
    seconds: float = 0.0
    replay_error: float = np.nan  # |q_N| difference between robodyn.simulate's replay and the plan (rad)

    @property
    def final_error(self) -> float:
        """Largest joint error to the target at the end (rad)."""
        return float(np.abs(self.q[-1] - self.target).max())


def rollout(model, q0, v0, tau, dt=DT):
    Q, V = [q0], [v0]
    for u in tau:
        q, v = robodyn.step(model, Q[-1], V[-1], u, dt)
        Q.append(q)
        V.append(v)
    return np.array(Q), np.array(V)


def cost(model, Q, V, tau, target) -> float:
    e = robodyn.difference(model, target, Q[-1])
    return float(0.5 * EFFORT_WEIGHT * DT * np.sum(tau**2) + 0.5 * TERMINAL_Q * e @ e
                 + 0.5 * TERMINAL_V * V[-1] @ V[-1])


def cholesky_solve(L, X):
    """(L L^T)^-1 X."""
    return np.linalg.solve(L.T, np.linalg.solve(L, X))


def backward_pass(model, Q, V, tau, target, mu):
    """Gains (k (N, nv), K (N, nv, 2nv)) and the expected decrease terms, or None when Quu is not
    positive definite at regulariser mu."""
    nv = model.nv
    Fx, Fu = robodyn.step_derivatives(model, Q[:-1], V[:-1], tau, DT)
    e = robodyn.difference(model, target, Q[-1])
    Vx = np.concatenate([TERMINAL_Q * e, TERMINAL_V * V[-1]])
    Vxx = np.diag(np.r_[np.full(nv, TERMINAL_Q), np.full(nv, TERMINAL_V)])
    k, K = np.empty_like(tau), np.empty((len(tau), nv, 2 * nv))
    expected = np.zeros(2)
    R = EFFORT_WEIGHT * DT
    for t in range(len(tau) - 1, -1, -1):
        A, B = Fx[t], Fu[t]
        Qx, Qu = A.T @ Vx, R * tau[t] + B.T @ Vx
        Qxx, Qux = A.T @ Vxx @ A, B.T @ Vxx @ A
        Quu = R * np.eye(nv) + B.T @ Vxx @ B
        try:
            L = np.linalg.cholesky(Quu + mu * np.eye(nv))
        except np.linalg.LinAlgError:
            return None
        k[t], K[t] = -cholesky_solve(L, Qu), -cholesky_solve(L, Qux)
        Vx = Qx + K[t].T @ Quu @ k[t] + K[t].T @ Qu + Qux.T @ k[t]
        Vxx = Qxx + K[t].T @ Quu @ K[t] + K[t].T @ Qux + Qux.T @ K[t]
        Vxx = 0.5 * (Vxx + Vxx.T)
        expected += (k[t] @ Qu, 0.5 * k[t] @ Quu @ k[t])
    return k, K, expected


def forward_pass(model, Q, V, tau, k, K, alpha):
    """The rollout under tau + alpha k + K dx, dx the tangent-space deviation from (Q, V); None if it diverges."""
    Qn, Vn, Un = [Q[0]], [V[0]], []
    for t in range(len(tau)):
        dx = np.concatenate([robodyn.difference(model, Q[t], Qn[-1]), Vn[-1] - V[t]])
        u = tau[t] + alpha * k[t] + K[t] @ dx
        q, v = robodyn.step(model, Qn[-1], Vn[-1], u, DT)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.abs(v).max() < 1e3):
            return None
        Qn.append(q)
        Vn.append(v)
        Un.append(u)
    return np.array(Qn), np.array(Vn), np.array(Un)


def ilqr(model, q0, target, iterations: int = 50, tol: float = 1e-6, verbose: bool = False) -> Result:
    """Minimum-effort iLQR from (q0, 0) to (target, 0) over STEPS steps of DT s."""
    v0 = np.zeros(model.nv)
    tau = np.tile(robodyn.gravity_torques(model, q0), (STEPS, 1))  # hold the start pose
    Q, V = rollout(model, q0, v0, tau)
    J = cost(model, Q, V, tau, target)
    res = Result(Q, V, tau, target, [J])
    mu, t0 = 1e-6, time.perf_counter()
    for it in range(iterations):
        back = backward_pass(model, Q, V, tau, target, mu)
        if back is None:
            mu *= 10.0
            continue
        k, K, (d1, d2) = back
        for alpha in 0.5 ** np.arange(8):
            rolled = forward_pass(model, Q, V, tau, k, K, alpha)
            if rolled is None:
                continue
            Qn, Vn, Un = rolled
            Jn = cost(model, Qn, Vn, Un, target)
            expected = -(alpha * d1 + alpha**2 * d2)
            if Jn < J and (expected <= 0 or (J - Jn) > 0.1 * expected):
                break
        else:
            mu = max(mu * 10.0, 1e-4)
            if mu > 1e8:
                break
            continue
        converged = (J - Jn) < tol * J
        Q, V, tau, J = Qn, Vn, Un, Jn
        mu = max(mu / 10.0, 1e-9)
        res.costs.append(J)
        if verbose:
            print(f"iteration {it + 1:3d}  cost {J:12.6g}  alpha {alpha:.3g}  "
                  f"final error {np.abs(Q[-1] - target).max():.2e} rad")
        if converged:
            break
    res.q, res.v, res.tau, res.seconds = Q, V, tau, time.perf_counter() - t0
    return res


def replay(model, res: Result) -> float:
    """Largest difference (rad) between robodyn.simulate's open-loop replay of the torques and the plan."""
    held = lambda t, *_: res.tau[min(int(round(t / DT)), STEPS - 1)]  # noqa: E731
    traj = robodyn.simulate(model, held, res.q[0], res.v[0], duration=STEPS * DT, dt=DT, position_limits="ignore",
                            torque_limits=False)
    return float(np.abs(traj.q[-1] - res.q[-1]).max())


def main(iterations: int = 50, verbose: bool = True) -> Result:
    model = robodyn.load("panda")
    q0 = model.named_configurations["home"]
    target = q0 + TARGET_OFFSET
    res = ilqr(model, q0, target, iterations, verbose=verbose)
    res.replay_error = replay(model, res)
    if verbose:
        print(f"\n{len(res.costs) - 1} iterations in {res.seconds:.2f} s: cost {res.costs[0]:.4g} -> {res.costs[-1]:.4g}")
        print(f"final joint error {res.final_error:.2e} rad, final speed {np.abs(res.v[-1]).max():.2e} rad/s, "
              f"peak torque {np.abs(res.tau).max(axis=0).round(1)} N m")
        print(f"replayed in robodyn.simulate: final configuration within {res.replay_error:.1e} rad of the plan")
    return res


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=50)
    main(parser.parse_args().iterations)
