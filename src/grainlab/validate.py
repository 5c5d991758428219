"""Input checks: each raises ``ValueError`` naming the field, the value and the allowed range."""

from __future__ import annotations

import math

import numpy as np


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def check_number(name: str, value, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``value`` as float if it is a finite number in the range, else raise ``ValueError``."""
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    allowed = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    if not _is_number(value):
        raise ValueError(f"{name} = {value!r}: must be a number in {allowed}")
    v = float(value)
    bad = not math.isfinite(v)
    if lo is not None:
        bad |= v <= lo if lo_open else v < lo
    if hi is not None:
        bad |= v >= hi if hi_open else v > hi
    if bad:
        raise ValueError(f"{name} = {value!r}: must be a finite number in {allowed}")
    return v


def check_positive(name: str, value) -> float:
    return check_number(name, value, 0.0, None, lo_open=True)


def check_array_finite(name: str, a: np.ndarray) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise ValueError(f"{name}[{', '.join(map(str, idx))}] = {float(a[tuple(idx)])!r}: must be finite")


def check_positive_array(name: str, a: np.ndarray) -> None:
    check_array_finite(name, a)
    bad = a <= 0
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name}[{i}] = {float(a.flat[i])!r}: must be > 0")


def check_vector(name: str, value, unit: bool = False) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,):
        raise ValueError(f"{name} = {value!r}: must be a vector of 3 numbers")
    check_array_finite(name, v)
    if unit:
        norm = float(np.linalg.norm(v))
        if norm == 0.0:
            raise ValueError(f"{name} = {value!r}: must be a non-zero vector")
        v = v / norm
    return v
