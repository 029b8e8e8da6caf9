"""The physics contract every system follows (docs/architecture.md): pure numpy, no gymnasium.

A system knows its state and control, the time derivative of one under the other, how to
integrate it, and what it conserves.  Every method is batched over leading axes: a state of
shape ``(n,)`` and a batch ``(B, n)`` take the same code path.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.integrators import rk4


class System:
    """Base class: subclasses set the labels and implement :meth:`derivative` and :meth:`energy`."""

    state_labels: tuple[str, ...] = ()
    control_labels: tuple[str, ...] = ()
    #: names of the invariants that are vectors (last axis) rather than scalars

    @property
    def state_dim(self) -> int:
        return len(self.state_labels)

    @property
    def control_dim(self) -> int:
        return len(self.control_labels)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``x' = f(x, u)``: shapes (..., n), (..., m) -> (..., n), physical units."""
        raise NotImplementedError

    def project(self, state: np.ndarray) -> np.ndarray:
        """Restore constraints the integrator drifts off (e.g. |q| = 1); identity by default."""
        return state

    def integrate(
        self, state: np.ndarray, control: np.ndarray, dt: float, substeps: int = 1
    ) -> np.ndarray:
        """Advance by ``dt`` in ``substeps`` RK4 steps, control constant; then :meth:`project`.

        Uses the system's compiled :meth:`fast_integrator` where it has one (and
        :data:`mech_envs.fast.ENABLED`), else :meth:`integrate_reference`; the two agree to ~1e-15
        relative (tests/test_fast.py holds them to 1e-12).
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        fast = self.fast_integrator() if fast_path.ENABLED else None
        if fast is not None:
            return fast(state, control, dt, substeps)
        return self.integrate_reference(state, control, dt, substeps)

    def integrate_reference(
        self, state: np.ndarray, control: np.ndarray, dt: float, substeps: int = 1
    ) -> np.ndarray:
        """The pure-numpy path: :func:`~mech_envs.integrators.rk4` over :meth:`derivative`, then :meth:`project`."""
        return self.project(rk4(self.derivative, state, control, dt, substeps))

    def fast_integrator(self):
        """The compiled ``(state, control, dt, substeps) -> state`` doing exactly what
        :meth:`integrate_reference` does (batched over leading axes): a subclass's
        ``_integrate_fast``, which calls its family's kernel; None without one or without numba."""
        if fast_path.numba is None:
            return None
        return getattr(self, "_integrate_fast", None)

    def energy(self, state: np.ndarray) -> np.ndarray:
        """Total mechanical energy (...,)."""
        raise NotImplementedError

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Quantities conserved by the uncontrolled motion, by name."""
        return {"energy": self.energy(state)}

    def validate_state(self, state) -> np.ndarray:
        """A float64 copy of one physical state; ValueError if it is not one."""
        return validation.finite_vector("state", state, self.state_dim)
