"""Last-axis helpers with numpy's arithmetic (the same bits) but without its small-array overhead.

Measured here on (4096, 3) arrays: ``np.sum(x, axis=-1)`` 126 µs, the same sum written over the
components 7 µs; ``np.all(np.isfinite(x), axis=-1)`` 162 µs on (4096, 7); ``np.cross`` spends
~15 µs per call on argument handling.  The task hooks run these on every step of every env, so
they matter.  numpy reduces a short last axis left to right, ``(x0 + x1) + x2``, and so do these
(tests/test_fast.py checks the bits).
"""

from __future__ import annotations

import numpy as np


def sum_last(x: np.ndarray) -> np.ndarray:
    """``np.sum(x, axis=-1)``, left to right over the components."""
    total = x[..., 0]
    for i in range(1, x.shape[-1]):
        total = total + x[..., i]
    return total


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.sum(a * b, axis=-1)``."""
    return sum_last(a * b)


def norm(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)``."""
    return np.sqrt(sum_last(v * v))


def all_finite(x: np.ndarray) -> np.ndarray:
    """``np.all(np.isfinite(x), axis=-1)``."""
    ok = np.isfinite(x[..., 0])
    for i in range(1, x.shape[-1]):
        ok = ok & np.isfinite(x[..., i])
    return ok


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` of 3-vectors on the last axis: ``a1 b2 - a2 b1``, ... as numpy computes it."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast(a, b).shape, dtype=np.result_type(a, b))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
