"""The optional compiled fast path: numba kernels that systems plug in through ``System.fast_integrator``.

Why: a control step is ``substeps`` RK4 steps, each four derivative evaluations of a dozen small numpy
operations, and numpy's per-call overhead (~0.5-20 µs, np.cross the worst) on 7-element arrays
dominates a single env: the reference path costs ~1 ms a step.  A compiled kernel loops over the
rows and the substeps in machine code instead.  The kernels are compiled on first use and cached on
disk (``cache=True``, in ``__pycache__``), so only the first process on a machine pays the compile.

The pure-numpy ``System.integrate_reference`` stays the reference implementation: tests/test_fast.py
holds every kernel to it at 1e-12.

Kernels: systems/rigid_body_fast.py (RigidBody), systems/lagrangian_family_fast.py (SlidingWedge,
SphericalPendulum: they inline the systems' own component functions, so the equations exist once),
systems/gravitation_fast.py (TwoBody, NBody).  The tasks' whole steps and resets are the task
layer's compiled driver (:mod:`mech_envs.envs.task`), which calls these kernels for its substeps.

Giving another system a fast path: define its ``_integrate_fast(state, control, dt, substeps) -> new
state``, batched over leading axes (``as_rows`` flattens them), doing what ``integrate_reference``
does (``System.fast_integrator`` returns it when numba is there); the single env, the vector envs and the SB3 adapter then use
it through ``System.integrate``, and tests/test_fast.py compares it with the reference on every
registered id whose system has one.  What paid off (measured, BENCHMARKS.md): the batch as
components x rows with the row loop innermost and branch-free (flags as compile-time constants,
numpy's error model: see :func:`njit`), so LLVM vectorises across rows; a row-by-row loop was
2.5-5x slower.  Set ``MECH_ENVS_FAST=0`` (or :data:`ENABLED` = False) to run the reference path
everywhere; without numba installed the reference path is used.
"""

from __future__ import annotations

import hashlib
import inspect
import os

import numpy as np

try:
    import numba
except ImportError:  # numba is optional: everything works, slower, on the reference path
    numba = None

#: use the compiled kernels where a system has one
ENABLED: bool = numba is not None and os.environ.get("MECH_ENVS_FAST", "1") not in (
    "0",
    "false",
    "False",
)


def njit(function):
    """``numba.njit(cache=True)`` with numpy's floating-point error model: compiled on first call,
    cached on disk for later processes.

    numpy's model, not numba's default ("python"): a division by zero gives inf/nan, as the numpy
    reference does (at a collision, say), which the tasks' ``numerically_bad`` catch; the default
    raises ZeroDivisionError, i.e. a branch on every divisor that varies per row, and that branch
    kept LLVM from vectorising the row loops (measured: no packed ``vdivpd`` in the assembly and
    ~1 M Kepler rows/s; the pendulum's control step at B = 4096 took 1.8 ms, 0.49 ms with numpy's model).

    numba's disk cache is keyed on the kernel's own source file (and, for the kernels that compile in
    code from other files, a :func:`stamp` of it), not on these options: after changing them here, delete the
    caches (``make clean`` or ``find mech_envs -name '*.nb[ic]' -delete``) or a process may load kernels compiled with
    the old ones.
    """
    if numba is None:
        return function
    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)


def stamp(*sources) -> int:
    """A hash of the source text of functions or modules, as a cache key for kernels that compile in
    code from other files.  numba's disk cache checks only the source file of the function it
    compiled, not the files of the functions it inlines or calls: after an edit of those it would load
    a kernel with the old code.  A kernel that closes over this stamp is keyed on it too (numba keys
    its cache on a closure's cell contents, ``numba.core.caching._CacheImpl._index_key``).  (Not
    ``marshal.dumps`` of code objects: their bytes depend on reference counts, so the key changed
    between calls and processes.)"""
    digest = hashlib.sha256("\n".join(inspect.getsource(s) for s in sources).encode()).digest()
    return int.from_bytes(digest[:7], "little")


def inline(function):
    """Compiled into its callers (no call overhead; vectorised with their loops, and branches on
    constant flags vanish); the plain function without numba."""
    return function if numba is None else numba.njit(inline="always", error_model="numpy")(function)


def as_rows(state: np.ndarray, control: np.ndarray, control_dim: int):
    """State(s) ``(..., n)`` and control(s) ``(..., m)`` as C-contiguous float64 ``(B, n)``, ``(B, m)``
    (leading axes broadcast), plus the leading shape to restore."""
    state = np.asarray(state, dtype=np.float64)
    control = np.asarray(control, dtype=np.float64)
    lead = np.broadcast_shapes(state.shape[:-1], control.shape[:-1])
    if state.shape[:-1] != lead:
        state = np.broadcast_to(state, lead + state.shape[-1:])
    if control.shape[:-1] != lead or control.shape[-1] != control_dim:
        control = np.broadcast_to(control, lead + (control_dim,))
    rows = np.ascontiguousarray(state).reshape(-1, state.shape[-1])
    controls = np.ascontiguousarray(control).reshape(-1, control_dim)
    return rows, controls, lead
