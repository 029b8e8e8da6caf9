"""Classical RK4, written once: for numpy arrays (the reference path) and, compiled, for the kernels'
tuples of floats.

A control step holds the control constant (zero-order hold) and takes ``substeps`` classical
Runge-Kutta steps of size ``dt / substeps``.  :func:`rk4_step` is the one step.  On arrays, every
array keeps its leading batch axes, so a single state of shape ``(n,)`` and a batch of shape
``(B, n)`` run through the same code.  In a numba kernel, :data:`inlined_rk4_step` is the same
function compiled into the kernel's row loop: the state a tuple of floats held in registers
(the stage sums :func:`rk4_stage` and :func:`rk4_update` written out per component), so that LLVM
vectorises the loop across rows (:mod:`mech_envs.fast`); the rates a compiled function
``rates(y, args) -> tuple`` with the row's own arguments in the tuple ``args``.  The arithmetic is
the same in both forms, operation for operation, which is why the kernels agree with the numpy
reference to the last bit in practice (tests/test_fast.py holds them to 1e-12).

numba keys a kernel's disk cache on the kernel's own file, not on this one: the Lagrangian family's
kernels close over a :func:`~mech_envs.fast.stamp` of this module; the rigid-body and gravitation
kernels do not, so after an edit here run ``make clean`` (tests/test_fast.py fails on a stale
kernel: it computes the old RK4 against the numpy path's new one).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mech_envs import fast

Derivative = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk4_stage(y, f, k):
    """``y + f k``: the state at which RK4 evaluates its next stage."""
    return y + f * k


def rk4_update(y, w, k1, k2, k3, k4):
    """``y + w (k1 + 2 (k2 + k3) + k4)`` (``w = h / 6``): RK4's step from its four stages."""
    return y + w * (k1 + 2.0 * (k2 + k3) + k4)


def rk4_step(f: Derivative, state, control, h: float):
    """One classical RK4 step of ``x' = f(x, u)`` with ``u`` held constant; error O(h^5)."""
    half = 0.5 * h
    k1 = f(state, control)
    k2 = f(rk4_stage(state, half, k1), control)
    k3 = f(rk4_stage(state, half, k2), control)
    k4 = f(rk4_stage(state, h, k3), control)
    return rk4_update(state, h / 6.0, k1, k2, k3, k4)


def rk4(
    f: Derivative, state: np.ndarray, control: np.ndarray, dt: float, substeps: int = 1
) -> np.ndarray:
    """Advance ``state`` by ``dt`` in ``substeps`` RK4 steps, control constant over ``dt``."""
    h = dt / substeps
    for _ in range(substeps):
        state = rk4_step(f, state, control, h)
    return state


def _per_component(arguments: str, component: str, length: int):
    """A function of ``arguments`` returning the tuple of ``component`` for i = 0 .. length - 1:
    a tuple sum written out, as numba needs it (a loop over a tuple's components cannot build a
    tuple).  The text is this module's own template and an integer, never anything a user gave."""
    body = "".join(component.format(i=i) + ", " for i in range(length))
    namespace: dict = {}
    exec(f"def per_component({arguments}):\n    return ({body})\n", namespace)  # noqa: S102
    return namespace["per_component"]


if fast.numba is not None:
    from numba import types
    from numba.extending import overload

    @overload(rk4_stage, inline="always")
    def _rk4_stage_of_tuples(y, f, k):
        if isinstance(y, types.BaseTuple):
            return _per_component("y, f, k", "y[{i}] + f * k[{i}]", len(y))
        return None

    @overload(rk4_update, inline="always")
    def _rk4_update_of_tuples(y, w, k1, k2, k3, k4):
        if isinstance(y, types.BaseTuple):
            return _per_component(
                "y, w, k1, k2, k3, k4",
                "y[{i}] + w * (k1[{i}] + 2.0 * (k2[{i}] + k3[{i}]) + k4[{i}])",
                len(y),
            )
        return None


#: :func:`rk4_step` for the kernels, compiled into them: ``inlined_rk4_step(rates, y, args, h)``
#: with ``y`` and ``rates(y, args)`` tuples of floats
inlined_rk4_step = fast.inline(rk4_step)
