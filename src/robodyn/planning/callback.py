"""robodyn's compiled RNEA as a CasADi Callback, its Jacobian from the analytical derivatives.

    tau = inverse_dynamics(q, v, a),   d tau / d(q, v, a) = inverse_dynamics_derivatives(q, v, a)

The alternative to the symbolic graph of `symbolic.py`: the NLP calls robodyn's numba kernels
through Python once per knot and function evaluation. Second derivatives are not available
this way, so IPOPT runs with a limited-memory (L-BFGS) Hessian. `free.py`'s module doc has the
measured comparison that made the symbolic graph the default.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..dynamics import inverse_dynamics, inverse_dynamics_derivatives
from ..model.model import Model


class InverseDynamicsCallback(ca.Callback):
    """tau = f(q, v, a) (each (nv, 1)) evaluated by robodyn.inverse_dynamics."""

    def __init__(self, model: Model, name: str = "rnea_callback"):
        ca.Callback.__init__(self)
        self.model = model
        self._jacobian = None
        self.construct(name, {"enable_fd": False})

    def get_n_in(self) -> int:
        return 3

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.model.nv, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.model.nv, 1)

    def eval(self, arg):
        q, v, a = (np.asarray(x, dtype=float).ravel() for x in arg)
        return [inverse_dynamics(self.model, q, v, a)]

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jacobian = _Jacobian(self.model, name, opts)  # CasADi keeps no Python reference
        return self._jacobian


class _Jacobian(ca.Callback):
    """(dtau/dq, dtau/dv, dtau/da = M) from robodyn.inverse_dynamics_derivatives; inputs (q, v, a, tau)."""

    def __init__(self, model: Model, name: str, opts: dict):
        ca.Callback.__init__(self)
        self.model = model
        self.construct(name, {**opts, "enable_fd": False})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 3

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.model.nv, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.model.nv, self.model.nv)

    def eval(self, arg):
        q, v, a = (np.asarray(x, dtype=float).ravel() for x in arg[:3])
        dq, dv, M = inverse_dynamics_derivatives(self.model, q, v, a)
        return [dq, dv, M]
