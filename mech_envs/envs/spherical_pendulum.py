"""SphericalPendulum-v0: swing a spherical pendulum up from anywhere on its sphere and balance it upright.

The physics lives in :mod:`mech_envs.systems.spherical_pendulum`; this module holds the task, written
once (:mod:`mech_envs.envs.task`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, rotations, validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.task import Argument, TaskLayout, fields, state_fields, timing
from mech_envs.formula import all_finite, formula
from mech_envs.render.lagrangian_family import draw_spherical_pendulum
from mech_envs.systems import lagrangian_family_fast as kernels
from mech_envs.systems.spherical_pendulum import (
    SphericalPendulum,
    acceleration,
    angular_velocity,
    constraint_error,
    energies,
    onto_sphere,
    tilt,
)

X = state_fields(SphericalPendulum)
A = fields("tau_x", "tau_y", name="Action")
U = fields(*SphericalPendulum.control_labels, name="Control")
P = fields(
    "dt",
    "substeps",
    "max_torque",
    "mass",
    "gravity",
    "stabilization",
    "length",
    "natural_rate",
    "constraint_tolerance",
    name="Record",
)
M = fields(name="Memory")
V = fields("energy", "angular_momentum_z", name="Invariants")
T = fields("tilt", "rate", "action", name="Terms")
I = fields("tilt", "constraint_error", "is_success", name="Info")  # noqa: E741
O = fields("nx", "ny", "nz", "wx", "wy", "wz", name="Observation")


@formula
def reading(x):
    """ω (rad/s) and the tilt ψ (rad) of a state record."""
    w1, w2, w3 = angular_velocity(x[X.x], x[X.y], x[X.z], x[X.vx], x[X.vy], x[X.vz])
    return w1, w2, w3, tilt(x[X.x], x[X.y], x[X.z])


class SphericalPendulumEnv(MechEnv):
    r"""Swing a spherical pendulum up from anywhere on its sphere and balance it upright.

    ## Description
    A bob of mass m on a massless rod of length l hangs from a universal joint; z points up.  In
    spherical coordinates (θ from the upward vertical, φ the azimuth) Lagrange gives
    ``θ'' = φ'² sin θ cos θ + (g/l) sin θ`` and ``d/dt (m l² sin²θ φ') = 0`` (φ is cyclic), but these
    are singular at both poles and the task lives at the upper one.  The bob is therefore
    integrated in Cartesian form, ``m r'' = -m g ẑ + τ × r / l² - m λ r``, with the rod's tension λ
    (Baumgarte-stabilised) and a projection onto ``|r| = l`` after every control step
    (:class:`~mech_envs.systems.spherical_pendulum.SphericalPendulum`).  The pivot torque is
    limited to ≈ 0.2 m g l, so the bob must be pumped up over several swings, as in Pendulum-v1.
    A horizontal torque changes ``L_z`` only through its part perpendicular to a tilted rod, so
    spinning around the vertical must be removed on the way up.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the horizontal torque at the pivot, ``(τx, τy) = action * max_torque`` (N·m).

    ## Observation Space
    ``Box(low, high, (6,), float32)``, with ``ω0 = sqrt(g / l)`` (values beyond ±5 clipped):

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-2 | the bob's unit vector r / l (z up) | -1 | 1 |
    | 3-5 | angular velocity ω = r × v / l², divided by ω0 | -5 | 5 |

    ## Rewards
    ``r = -(ψ² + 0.1 |ω|² + 0.001 |τ|²)``, ψ the rod's angle from upright (rad), ω in rad/s, τ in N·m,
    as Pendulum-v1's cost.

    ## Starting State
    Uniformly random on the sphere; angular velocity perpendicular to the rod with components
    uniform in ``±initial_rate`` (rad/s) before projection.

    ## Episode End
    No failure state: truncated after 300 steps (15 s); terminated only on numerical trouble
    (non-finite state, or ``||r| - l| > 1e-6 l`` after projection).  ``info["is_success"]``:
    ψ < 0.1 rad and ``|ω| < 0.5 ω0`` at that step.

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, *Classical Mechanics* §3.6 / problem 1.21, §2.6 (cyclic coordinates, conservation
    theorems); J. Baumgarte, *Comput. Methods Appl. Mech. Eng.* 1 (1972) 1-16 (constraint
    stabilisation).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/SphericalPendulum-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((6,), (2,))
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 0.0])
    >>> abs(info["constraint_error"]) < 1e-12
    True
    """

    observation_bound = 5.0
    constraint_tolerance = 1e-6

    arguments = (
        Argument("mass", 1.0, "bob mass, kg", validation.greater_than_zero),
        Argument("length", 1.0, "rod length, m", validation.greater_than_zero),
        Argument("gravity", 9.81, "m/s²", validation.at_least_zero),
        Argument("max_torque", 2.0, "N·m per axis at ``|action| = 1``", validation.at_least_zero),
        Argument(
            "initial_rate", 0.5, "initial angular velocity scale, rad/s", validation.at_least_zero
        ),
        *timing(0.05),
        Argument(
            "trail_length",
            40,
            "bob positions drawn as the trail (rendering only)",
            validation.integer(0),
        ),
    )
    challenge_ranges = challenges.presets(
        mass=challenges.around(1.0, 0.05, 0.1, 0.2),
        length=challenges.around(1.0, 0.02, 0.05, 0.1),
    )
    test_widths = {"mass": 0.3, "length": 0.2}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        booleans=("is_success",),
    )

    def setup(self, render_mode):
        system = SphericalPendulum(mass=self.mass, length=self.length, gravity=self.gravity)
        self.start_env(system, render_mode)
        self.stabilization = system.stabilization
        self.set_derived()
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(
            np.array([-1, -1, -1, -b, -b, -b], dtype=np.float32),
            np.array([1, 1, 1, b, b, b], dtype=np.float32),
            dtype=np.float32,
        )

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value): read by setup and,
        by a vector env whose rows draw their own lengths (mech_envs.variation: arrays of rows)."""
        return {"natural_rate": np.sqrt(np.maximum(a["gravity"], 1e-12) / a["length"])}

    def draw(self, rng):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        omega = rng.uniform(-self.initial_rate, self.initial_rate, 3)
        omega -= (omega @ n) * n
        r = self.length * n
        return np.concatenate([r, rotations.cross(omega, r)])

    # ----- the formulas ---------------------------------------------------------------------------
    @staticmethod
    @formula
    def control(x, a, p, u):
        u[U.tau_x] = a[A.tau_x] * p[P.max_torque]
        u[U.tau_y] = a[A.tau_y] * p[P.max_torque]

    @staticmethod
    @formula
    def advance(x, u, p):
        kernels._rk4_pendulum(
            x,
            u,
            p[P.mass],
            p[P.gravity],
            p[P.stabilization],
            p[P.length],
            p[P.dt, 0],
            int(p[P.substeps, 0]),
        )

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        dx[X.x], dx[X.y], dx[X.z] = x[X.vx], x[X.vy], x[X.vz]
        dx[X.vx], dx[X.vy], dx[X.vz] = acceleration(
            x[X.x],
            x[X.y],
            x[X.z],
            x[X.vx],
            x[X.vy],
            x[X.vz],
            u[U.tau_x],
            u[U.tau_y],
            p[P.mass],
            p[P.gravity],
            p[P.stabilization],
            p[P.length],
        )

    @staticmethod
    @formula
    def project(x, p):
        x[X.x], x[X.y], x[X.z], x[X.vx], x[X.vy], x[X.vz] = onto_sphere(
            x[X.x], x[X.y], x[X.z], x[X.vx], x[X.vy], x[X.vz], p[P.length]
        )

    @staticmethod
    @formula
    def numerically_bad(x, p):
        off = (
            np.abs(constraint_error(x[X.x], x[X.y], x[X.z], p[P.length]))
            > p[P.constraint_tolerance] * p[P.length]
        )
        return np.logical_or(np.logical_not(all_finite(x)), off)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        w1, w2, w3, psi = reading(x)
        tau_x, tau_y = a[A.tau_x] * p[P.max_torque], a[A.tau_y] * p[P.max_torque]
        terms[T.tilt] = -(psi * psi)
        terms[T.rate] = -0.1 * ((w1 * w1 + w2 * w2) + w3 * w3)
        terms[T.action] = -0.001 * (tau_x * tau_x + tau_y * tau_y)

    @staticmethod
    @formula
    def invariants(x, p, v):
        v[V.energy], v[V.angular_momentum_z] = energies(
            x[X.x], x[X.y], x[X.z], x[X.vx], x[X.vy], x[X.vz], p[P.mass], p[P.gravity], p[P.length]
        )

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        w1, w2, w3, psi = reading(x)
        slow = np.sqrt((w1 * w1 + w2 * w2) + w3 * w3) < 0.5 * p[P.natural_rate]
        i[I.tilt] = psi
        i[I.constraint_error] = constraint_error(x[X.x], x[X.y], x[X.z], p[P.length])
        i[I.is_success] = np.logical_and(
            np.logical_and(psi < 0.1, slow), np.logical_not(terminated)
        )

    @staticmethod
    @formula
    def observe(x, m, p, o):
        w1, w2, w3, _ = reading(x)
        o[O.nx], o[O.ny], o[O.nz] = x[X.x] / p[P.length], x[X.y] / p[P.length], x[X.z] / p[P.length]
        o[O.wx], o[O.wy], o[O.wz] = (
            w1 / p[P.natural_rate],
            w2 / p[P.natural_rate],
            w3 / p[P.natural_rate],
        )

    def render_frame(self, state):
        trail = self.trail_states()[:, :3] if self.trail_length else None
        return draw_spherical_pendulum(state, self.length, trail, target_tilt=0.1)  # is_success's

    def caption_numbers(self, state, memory):
        w1, w2, w3, psi = reading(state)
        return [
            f"tilt from upright ψ {np.degrees(psi):5.1f}°  |ω| {np.sqrt(w1 * w1 + w2 * w2 + w3 * w3):.2f} rad/s",
            f"success: ψ < {np.degrees(0.1):.2g}° and |ω| < {0.5 * self.natural_rate:.2g} rad/s",
        ]
