"""Argument checks shared by systems and envs: each raises a ValueError naming the argument."""

from __future__ import annotations

import numpy as np


def positive(name: str, value, allow_zero: bool = False) -> float:
    """A finite real > 0 (or >= 0 with ``allow_zero``)."""
    v = float(value)
    ok = np.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def integer_at_least(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or int(value) != value or int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def in_range(name: str, value, low: float, high: float) -> float:
    v = float(value)
    if not (np.isfinite(v) and low <= v <= high):
        raise ValueError(f"{name} must lie in [{low}, {high}], got {value!r}")
    return v


def finite_vector(name: str, value, length: int) -> np.ndarray:
    """A float64 copy of a finite vector of exactly ``length`` entries."""
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (length,):
        raise ValueError(f"{name} must have shape ({length},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


# ----- checks as values: ``check(name, value) -> value``, for declared task arguments ----------
def greater_than_zero(name: str, value) -> float:
    """:func:`positive`."""
    return positive(name, value)


def at_least_zero(name: str, value) -> float:
    """:func:`positive` with ``allow_zero``."""
    return positive(name, value, allow_zero=True)


def integer(minimum: int):
    """A check of :func:`integer_at_least` ``minimum``."""

    def check(name: str, value) -> int:
        return integer_at_least(name, value, minimum)

    return check


def within(low: float, high: float):
    """A check of :func:`in_range` [low, high]."""

    def check(name: str, value) -> float:
        return in_range(name, value, low, high)

    return check
