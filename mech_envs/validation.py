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
