"""Input checks at the public boundary: shapes, batches and finiteness, with messages that name
the argument, the sample and the coordinate."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from .errors import DataError
from .model.joints import FREE

if TYPE_CHECKING:  # for annotations only
    from .model.model import Model

Array = np.ndarray
#: what every random function takes as ``seed``, as numpy's default_rng does
Seed = int | np.random.Generator | None


@njit(cache=True, nogil=True)
def first_nonfinite(X: Array) -> int:
    """Flat index of the first NaN or inf in the 2-D array X, or -1."""
    for k in range(X.shape[0]):
        for j in range(X.shape[1]):
            if not np.isfinite(X[k, j]):
                return k * X.shape[1] + j
    return -1


def kernel_array(x: ArrayLike, name: str) -> Array:
    """`x` as a writable C-contiguous float64 array, the only kind the compiled kernels take.

    Refused with a DataError naming `name`: non-numbers, complex numbers (the imaginary part would
    be dropped) and masked arrays (the mask would be ignored).
    """
    if isinstance(x, np.ma.MaskedArray):
        raise DataError(f"{name} is a masked array; expected a plain array of real numbers "
                        f"(drop the masked samples, or fill them with x.filled(...))")
    if np.iscomplexobj(x):
        raise DataError(f"{name} holds complex numbers; expected real numbers")
    try:
        arr = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be an array of numbers, got {type(x).__name__}") from None
    return arr if arr.flags.writeable else arr.copy()


def per_joint(value: ArrayLike, n: int) -> Array | None:
    """`value` (one number or n of them) as n floats, or None when it has another shape (or is not numbers)."""
    try:
        g = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        return None
    return np.broadcast_to(g, (n,)).copy() if g.shape in ((1,), (n,)) else None


def as_batch(x: ArrayLike, width: int, name: str, names: tuple[str, ...] | None = None) -> tuple[Array, bool]:
    """(C-contiguous float64 array (N, width), True when the input was one sample)."""
    arr = kernel_array(x, name)
    if arr.ndim == 1 and arr.shape[0] == width:
        return arr.reshape(1, width), True
    if arr.ndim == 2 and arr.shape[1] == width:
        return arr, False
    raise DataError(f"{name} has shape {arr.shape}; expected ({width},) for one sample or (N, {width}) for a batch")


def report_nonfinite(arr: Array, name: str, single: bool, names: tuple[str, ...] | None = None) -> None:
    """Raise DataError if the 2-D `arr` holds NaN or inf, naming the sample and coordinate."""
    bad = first_nonfinite(arr)
    if bad >= 0:
        raise nonfinite_error(arr, bad, name, single, names)


def nonfinite_error(arr: Array, flat: int, name: str, single: bool,
                    names: tuple[str, ...] | None = None) -> DataError:
    """The DataError for the non-finite value at flat index `flat` of the 2-D `arr`."""
    k, j = divmod(int(flat), arr.shape[1])
    coord = f"{names[j]!r}" if names is not None and j < len(names) else f"{j}"
    where = "" if single else f" in sample {k}"
    return DataError(f"{name} is not finite{where}: coordinate {coord} = {arr[k, j]}")


def batches(*named: tuple[str, ArrayLike, int, tuple[str, ...] | None]) -> tuple[list[Array], bool]:
    """Check several (name, value, width, coordinate names) inputs against each other.

    One-sample inputs broadcast against a batch; two batches must have the same length.
    Returns the 2-D arrays and whether every input was a single sample.
    """
    arrays, singles = [], []
    for name, value, width, names in named:
        arr, single = as_batch(value, width, name, names)
        arrays.append(arr)
        singles.append(single)
    lengths = {a.shape[0] for a, s in zip(arrays, singles, strict=True) if not s}
    if len(lengths) > 1:
        desc = ", ".join(f"{n[0]}: {a.shape[0]}" for n, a, s in zip(named, arrays, singles, strict=True) if not s)
        raise DataError(f"batch inputs have different lengths ({desc})")
    n = lengths.pop() if lengths else 1
    arrays = [np.repeat(a, n, axis=0) if s and n != 1 else a for a, s in zip(arrays, singles, strict=True)]
    return arrays, all(singles)


def coordinates(model: Model, name: str) -> tuple[int, tuple[str, ...]]:
    """Width and coordinate names of a named input: a configuration when the name starts with
    'q' (q, q0, q1: nq wide), else a velocity-sized vector (v, a, tau: nv wide)."""
    return (model.nq, model.configuration_names) if name[0] == "q" else (model.nv, model.velocity_names)


def checked_states(model: Model, **inputs: ArrayLike) -> tuple[list[Array], bool]:
    """Finite 2-D batches of the named configurations and velocity-sized inputs (see `coordinates`),
    checked against each other and against the model (free-joint quaternions not zero)."""
    arrays, single = batches(*((name, value, *coordinates(model, name)) for name, value in inputs.items()))
    for name, arr in zip(inputs, arrays, strict=True):
        report_nonfinite(arr, name, single, coordinates(model, name)[1])
        if name[0] == "q":
            check_quaternions(model, arr, single, name)
    return arrays, single


def positive(name: str, x: object) -> float:
    """x as a float, or a DataError unless it is positive and finite."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a number, got {x!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise DataError(f"{name} must be positive and finite, got {x}")
    return x


def generator(seed: Seed, where: str, rng: Seed = None, default: Seed = None) -> np.random.Generator:
    """The numpy Generator for `seed` (an int, a Generator, used as is, or None: fresh entropy).

    rng: the deprecated old name of the argument (a DeprecationWarning, one release); giving it
    together with a `seed` other than the function's `default` is a DataError.
    """
    if rng is not None:
        same = seed is default or (isinstance(seed, (int, np.integer)) and isinstance(default, int) and seed == default)
        if not same:
            raise DataError(f"{where}: give seed= only (rng= is its deprecated name)")
        warnings.warn(f"{where}: rng= is deprecated and will be removed in the next release; pass seed= "
                      "(an int or a numpy Generator, as numpy.random.default_rng takes)", DeprecationWarning,
                      stacklevel=3)
        seed = rng
    accepted = (int, np.integer, np.random.Generator, np.random.SeedSequence)
    if isinstance(seed, (bool, np.bool_)) or not (seed is None or isinstance(seed, accepted)):
        raise DataError(f"{where}: seed must be an int, a numpy Generator or None, got {type(seed).__name__}")
    try:
        return np.random.default_rng(seed)
    except ValueError as e:  # a negative int
        raise DataError(f"{where}: seed must be a non-negative int, a numpy Generator or None ({e})") from None


def model_first(first: object, second: object, where: str, what: str = "path") -> tuple[Model, object]:
    """(model, other) for a reader called ``where(model, what)``; the old order ``where(what, model)``
    is detected by type and accepted for one release with a DeprecationWarning."""
    from .model.model import Model

    if isinstance(first, Model):
        return first, second
    if isinstance(second, Model):
        warnings.warn(f"{where}({what}, model) is deprecated and will be removed in the next release; pass the "
                      f"model first: {where}(model, {what})", DeprecationWarning, stacklevel=3)
        return second, first
    raise DataError(f"{where} takes a robodyn Model first, then the {what}; got {type(first).__name__} and "
                    f"{type(second).__name__}")


def check_quaternions(model: Model, Q: Array, single: bool, name: str = "q") -> None:
    """DataError when a free joint's quaternion in Q (N, nq) is (nearly) zero or not finite."""
    if not model.has_free_joint:
        return
    for i in np.flatnonzero(model.joint_codes == FREE):
        k = model.q_index[i] + 3
        norm = np.linalg.norm(Q[:, k : k + 4], axis=1)
        bad = np.flatnonzero(~(norm > 1e-9))
        if bad.size:
            where = "" if single else f" in sample {bad[0]}"
            raise DataError(f"{name}: the quaternion of free joint {model.joint_names[i]!r} is zero{where} "
                            f"(q[{k}:{k + 4}])")
