"""Boundary checks shared by the Python API: convert and name the argument in every message."""

from __future__ import annotations

import numpy as np

from .errors import InputError


def as_matrix(
    name: str, a: object, shape: tuple[int | None, int | None] | None = None
) -> np.ndarray:
    """Return ``a`` as a C-contiguous float64 2-D array, or raise :class:`InputError`.

    A 1-D input is not silently promoted: matrices must be 2-D.
    """
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be converted to a float array ({exc})") from None
    if arr.ndim != 2:
        raise InputError(f"{name}: must be a 2-D array, found {arr.ndim}-D with shape {arr.shape}")
    if shape is not None:
        r, c = shape
        if (r is not None and arr.shape[0] != r) or (c is not None and arr.shape[1] != c):
            exp = f"({'any' if r is None else r}, {'any' if c is None else c})"
            raise InputError(f"{name}: expected shape {exp}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{name}: entry {bad} is not finite ({arr[bad]})")
    return np.ascontiguousarray(arr)


def as_vector(name: str, v: object, size: int | None = None) -> np.ndarray:
    """Return ``v`` as a float64 1-D array (a scalar broadcasts to ``size``)."""
    try:
        arr = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: cannot be converted to a float array ({exc})") from None
    if arr.ndim == 0 and size is not None:
        arr = np.full(size, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.ndim != 1:
        raise InputError(f"{name}: must be 1-D, found shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise InputError(f"{name}: expected length {size}, found {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        i = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise InputError(f"{name}: entry {i} is not finite ({arr[i]})")
    return arr
