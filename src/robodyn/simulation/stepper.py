"""The named tuples the compiled stepper (robodyn.kernels.simulation) runs on, and their builders."""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..contact.rigid import NRES, RigidWork, rigid_stub
from ..contact.stage import ContactWork, contact_work
from ..kernels.aba import A_BODY
from ..kernels.rnea import W_BODY

Array = np.ndarray

Plant = namedtuple("Plant", "mf mi terms lower upper tau_limit limit_mode integrator dt")
Plant.__doc__ = "The simulated model's buffers, joint terms, limits and the integrator (kernel codes)."
ControlLaw = namedtuple("ControlLaw", "code gains ilimit cmf cmi cterms control_every hdt nq nv")
ControlLaw.__doc__ = ("A built-in controller: kernel code, (3, nv) Kp/Ki/Kd, its model's buffers, its period, the "
                      "coordinates it controls (the plant's first nq / nv).")
Inputs = namedtuple("Inputs", "ref noise tau_external")
Inputs.__doc__ = "Per control step: reference (n, 3, nv), sensor noise (n, 2, max(nq, nv)); an external torque (nv,)."
Dynamics = namedtuple("Dynamics", "w m6 r6 fe cq sq")
Dynamics.__doc__ = "Scratch of ABA and RNEA: per-body workspace, 6x6 solve, a zero wrench, cos and sin of q."
Control = namedtuple("Control", "tau aux qm vm integ")
Control.__doc__ = "The held torque (nv,), the law's scratch, the measured state, the PID integral."
Stages = namedtuple("Stages", "k1 k2 k3 k4 v2 v3 v4 qs vsum")
Stages.__doc__ = "The integrator's accelerations and intermediate states (k1: the step's acceleration)."
Workspace = namedtuple("Workspace", "dyn ctrl stages contact rigid")
Workspace.__doc__ = ("Every buffer a step writes, in groups (a compiled call pays a reference count per array of a "
                     "tuple it takes, so stages take only their groups).")
Record = namedtuple("Record", "Q V A TAU contacts ncontacts residuals")
Record.__doc__ = ("What a run writes: states (N+1, nq/nv), accelerations and torques, the contact log and its length, "
                  "the rigid solver's residuals per step (N+1, NRES; one row without rigid contact).")


def workspace(nq: int, nv: int, nb_plant: int, nb_control: int, contact: ContactWork | None = None,
              ngeom: int = 0, rigid: RigidWork | None = None) -> Workspace:
    nb = max(nb_plant, nb_control, 1)
    e = np.zeros
    if contact is None:
        contact = contact_work(nb_plant, ngeom, 1, 1)
    return Workspace(Dynamics(e((nb, max(A_BODY, W_BODY))), e((6, 6)), e(12), e((1, 6)), e(nq), e(nq)),
                     Control(e(nv), e(2 * nv), e(nq), e(nv), e(nv)),
                     Stages(e(nv), e(nv), e(nv), e(nv), e(nv), e(nv), e(nv), e(nq), e(nv)), contact,
                     rigid if rigid is not None else rigid_stub(nv, nb_plant))


def residual_rows(n: int) -> np.ndarray:
    """The rigid solver's residual record for n rows (NaN until a step writes its row)."""
    return np.full((max(n, 1), NRES), np.nan)


def with_contact(ws: Workspace, contact: ContactWork) -> Workspace:
    return ws._replace(contact=contact)
