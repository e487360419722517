"""Shared plumbing of the dynamics wrappers: input batches, external forces, threads, errors."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .. import _parallel
from .._inputs import batches, check_quaternions, coordinates, kernel_array, nonfinite_error
from ..errors import DataError, ModelError
from ..model.model import Model

Array = np.ndarray
NDARRAY = np.ndarray
empty = np.empty  # one lookup fewer on the single-sample fast paths
NO_FORCES = np.zeros((1, 1, 6))


def require_inertia(model: Model, what: str) -> None:
    """ModelError when `model` has no inertial parameters at all (`what`: the function called)."""
    if not model.has_inertia:
        raise ModelError(f"{what}: model {model.name!r} has no inertial parameters (every body's mass and inertia "
                         "is zero), so its dynamics are undefined; give them with Model.from_dh(..., "
                         "inertial_parameters=...) or model.with_inertial_parameters(phi) (kinematics and "
                         "joint_torque_regressor need none)")


def state_batches(model: Model, **inputs: ArrayLike) -> tuple[list[Array], bool]:
    """2-D batches of q (nq) and velocity-sized inputs (nv), checked against each other."""
    fast = []
    for name, value in inputs.items():  # one sample as writable contiguous 1-D float64 arrays: views
        width = coordinates(model, name)[0]
        if (type(value) is not NDARRAY or value.ndim != 1 or value.shape[0] != width or value.dtype != np.float64
                or not value.flags.c_contiguous or not value.flags.writeable):
            break
        fast.append(value.reshape(1, width))
    if len(fast) == len(inputs):
        arrays, single = fast, True
    else:
        arrays, single = batches(*((name, value, *coordinates(model, name)) for name, value in inputs.items()))
    if "q" in inputs:
        check_quaternions(model, arrays[list(inputs).index("q")], single)
    return arrays, single


def external_forces(model: Model, f_ext: ArrayLike | None, n: int, single: bool) -> tuple[Array, bool]:
    """External spatial forces as (n, nb, 6) [force; moment about the body origin], body coordinates."""
    if f_ext is None:
        return NO_FORCES, False
    F = kernel_array(f_ext, "f_ext")
    nb = model.nbodies
    if F.shape == (nb, 6):
        F = F[None]  # one set for every sample: re-expressed once, broadcast below
    elif F.shape != (n, nb, 6):
        raise DataError(f"f_ext has shape {F.shape}; expected ({nb}, 6) or (N, {nb}, 6) with N = {n} "
                        "(one [force; moment] per body, in body coordinates)")
    if not np.all(np.isfinite(F)):
        k, i, j = np.argwhere(~np.isfinite(F))[0]
        where = "" if single else f" in sample {k}"
        raise DataError(f"f_ext is not finite{where}: body {model.body_names[i]!r}, component {j}")
    F = forces_in_kernel_frames(model, F)
    return (np.broadcast_to(F, (n, nb, 6)).copy() if F.shape[0] != n else F), True


def forces_in_kernel_frames(model: Model, F: Array) -> Array:
    """Spatial forces (n, nb, 6) given in user body frames, re-expressed in the kernel frames."""
    if model.packed.identity_frames:
        return F
    U = model.packed.user_transforms
    R, p = U[:, :3, :3], U[:, :3, 3]
    f = np.einsum("bij,nbj->nbi", R, F[..., :3])
    n = np.einsum("bij,nbj->nbi", R, F[..., 3:]) + np.cross(p[None], f)
    return np.concatenate([f, n], axis=-1)


def run_state_kernel(model: Model, kernel: Callable[..., int], Q: Array, V: Array, X: Array, x_name: str, single: bool,
                     f_ext: ArrayLike | None, *options: float | int) -> Array:
    """Run a batch kernel ``kernel(mf, mi, Q, V, X, FE, use_fext, *options, OUT) -> first bad sample``
    (RNEA with X = accelerations, ABA with X = torques) over threads; OUT is (N, nv), or (nv,) when `single`."""
    mf, mi = model.packed.mf, model.packed.mi
    n = Q.shape[0]
    FE, use_fext = external_forces(model, f_ext, n, single)
    out = np.empty((n, model.nv))
    bad = run(n, lambda s, e: kernel(mf, mi, Q[s:e], V[s:e], X[s:e], FE[s:e] if use_fext else FE, use_fext, *options,
                                     out[s:e]))
    if bad >= 0:
        raise_nonfinite(model, bad, single, **{"q": Q, "v": V, x_name: X})
    return out[0] if single else out


def run(n: int, call: Callable[[int, int], int]) -> int:
    """Run call(start, stop) over threads; each returns its first bad sample or -1. Returns the first bad sample overall."""
    if n < _parallel.MIN_PARALLEL_BATCH:
        return call(0, n)
    results = _parallel.split_run(n, lambda s, e: (s, call(s, e)))
    return min((s + r for s, r in results if r >= 0), default=-1)


def raise_nonfinite(model: Model, k: int, single: bool, **arrays: Array) -> None:
    """Raise DataError for the first non-finite value of sample k among the named 2-D arrays."""
    for name, arr in arrays.items():
        row = arr[k]
        bad = np.flatnonzero(~np.isfinite(row))
        if bad.size:
            raise nonfinite_error(arr, k * arr.shape[1] + int(bad[0]), name, single, coordinates(model, name)[1])
    raise DataError(f"inputs of sample {k} are not finite")  # pragma: no cover - the kernel saw one
