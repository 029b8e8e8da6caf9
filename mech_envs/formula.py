"""Arithmetic written once that runs on numpy columns and, compiled, on one row's scalars.

A task formula (:mod:`mech_envs.envs.task`) reads and writes *records*: arrays whose first axis
holds named components (``x[X.q]``, ``p[P.max_accel]``, ``out[I.is_success]``).  The reference path
calls it on columns, records of shape ``(k, B)``, so each component is a ``(B,)`` array and numpy
does the arithmetic; the compiled driver calls it once per row on ``(k,)`` views, where each
component is a scalar, and numba inlines it.  The same source serves both as long as it uses what
both spell alike: arithmetic, comparisons, ``np.sqrt``/``np.sin``/``np.arctan2``/``np.abs``/
``np.minimum``... (numpy's ufuncs, which numba compiles on scalars), ``np.logical_and/or/not``
(never ``&``, ``|``, ``~`` or ``and``/``or``: on a scalar bool ``~True`` is -2), and the helpers
below for what they spell differently: :func:`where` (select vs branch), :func:`clip`,
:func:`all_finite`.

:func:`formula` marks a function as one: numpy runs the plain function; numba, compiling a caller,
finds an overload that inlines the same function on its argument types.
"""

from __future__ import annotations

import functools

import numpy as np

from mech_envs.fast import numba


def formula(function=None, *, inline: bool = False):
    """``function`` itself, registered with numba (where installed) so that compiled callers can call
    it; it stays a plain Python function for the numpy path.  numba compiles it once per signature
    and calls it, and LLVM inlines it where that pays (measured: the same speed per step as inlining
    numba's IR into every caller, at a fraction of the compile time — the rigid-body kernels took
    21 s to compile with every formula IR-inlined, 6 s without, the three-body ones minutes).
    ``@formula(inline=True)`` asks numba to inline the IR instead (for a formula that must see its
    caller's constants, say)."""
    if function is None:
        return functools.partial(formula, inline=inline)
    if numba is not None:

        @functools.wraps(function)
        def typer(*args, **kwargs):
            return function

        numba.extending.overload(
            function, inline="always" if inline else "never", jit_options={"error_model": "numpy"}
        )(typer)
    return function


def where(condition, if_true, if_false):
    """``np.where`` on columns; a branch on one row's scalars."""
    return np.where(condition, if_true, if_false)


def clip(x, low, high):
    """``np.clip`` (of a finite x) on columns and on scalars."""
    return np.minimum(np.maximum(x, low), high)


def all_finite(record):
    """Whether every component of a record is finite: ``(B,)`` for columns, a bool for one row."""
    ok = np.isfinite(record[0])
    for j in range(1, record.shape[0]):
        ok = np.logical_and(ok, np.isfinite(record[j]))
    return ok


def norm3(x, y, z):
    """``|(x, y, z)|``, summed left to right as numpy's ``norm`` of a 3-vector."""
    return np.sqrt((x * x + y * y) + z * z)


def put3(record, index, x, y, z):
    """Write a 3-vector into the three slots of a record from ``index`` on (a vector entry of width 3)."""
    record[index] = x
    record[index + 1] = y
    record[index + 2] = z


def get3(record, index):
    """The three components of a width-3 entry of a record, from ``index`` on."""
    return record[index], record[index + 1], record[index + 2]


if numba is not None:

    @numba.extending.overload(where, jit_options={"error_model": "numpy"})
    def _where(condition, if_true, if_false):
        def branch(condition, if_true, if_false):
            return if_true if condition else if_false

        return branch

    @numba.extending.overload(all_finite, jit_options={"error_model": "numpy"})
    def _all_finite(record):
        def loop(record):
            for j in range(record.shape[0]):
                if not np.isfinite(record[j]):
                    return False
            return True

        return loop

    for _function in (clip, norm3, put3, get3):
        formula(_function)
