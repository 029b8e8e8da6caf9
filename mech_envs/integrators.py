"""Fixed-step integrators, batched over leading axes.

A control step holds the control constant (zero-order hold) and takes ``substeps`` classical
Runge-Kutta steps of size ``dt / substeps``.  Every array keeps its leading batch axes, so a single
state of shape ``(n,)`` and a batch of shape ``(B, n)`` run through the same code.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Derivative = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk4_step(f: Derivative, state: np.ndarray, control: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of ``x' = f(x, u)`` with ``u`` held constant; error O(h^5)."""
    k1 = f(state, control)
    k2 = f(state + (0.5 * h) * k1, control)
    k3 = f(state + (0.5 * h) * k2, control)
    k4 = f(state + h * k3, control)
    return state + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def rk4(
    f: Derivative, state: np.ndarray, control: np.ndarray, dt: float, substeps: int = 1
) -> np.ndarray:
    """Advance ``state`` by ``dt`` in ``substeps`` RK4 steps, control constant over ``dt``."""
    h = dt / substeps
    for _ in range(substeps):
        state = rk4_step(f, state, control, h)
    return state
