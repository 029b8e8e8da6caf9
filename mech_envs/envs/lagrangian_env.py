"""LagrangianEnv: a Gymnasium env from a :class:`~mech_envs.lagrangian.LagrangianModel` and a task spec.

The user writes T and V (sympy), says which coordinates are actuated and how hard, what state to
reach and how to weigh the error; the env does the rest with the same machinery as the registered
envs (:class:`~mech_envs.envs.base.MechEnv`: clipping, substepped RK4, numerical checks, info).
Needs sympy (``pip install "mech_envs[lagrangian]"``); the registered envs do not.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import gymnasium as gym
import numpy as np

from mech_envs import validation
from mech_envs.envs.base import MechEnv
from mech_envs.lagrangian import LagrangianModel
from mech_envs.render.canvas import Canvas


def _per_component(name: str, value, length: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (length,)).copy() if np.ndim(value) == 0 else np.array(value, dtype=np.float64)
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite number or a sequence of {length} finite numbers, got {value!r}")
    return arr


class LagrangianEnv(MechEnv):
    r"""Drive any Lagrangian system to a target state with bounded generalised forces.

    ## Description
    The equations of motion are Lagrange's, ``d/dt (∂L/∂q') - ∂L/∂q = Q``, derived symbolically from
    the model's T and V by :class:`~mech_envs.lagrangian.LagrangianModel` and integrated by RK4 in
    the state ``x = (q, q')`` (plus ``t`` if L depends on time explicitly, starting at 0).

    ## Action Space
    ``Box(-1, 1, (m,), float32)``: the generalised forces on the ``actuated`` coordinates (then the
    accelerations of driven coordinates), ``control = action * max_force`` in the coordinates'
    conjugate units (N for lengths, N·m for angles).

    ## Observation Space
    ``Box(-obs_bound, obs_bound, (d,), float32)`` (clipped): for each coordinate, ``(cos q, sin q)`` if it
    is in ``angular``, else ``q - q*``; then ``q' / velocity_scale`` for every coordinate.

    ## Rewards
    ``r = -(eᵀ W e + action_cost |action|²)`` with ``e = x - x*`` (angle errors wrapped to (-π, π])
    and ``W = diag(state_cost)``.

    ## Starting State
    ``initial_state`` (default: the target) plus noise uniform in ``±initial_noise`` per component.

    ## Episode End
    Truncated after ``max_episode_steps``; terminated only on numerical trouble (non-finite state).

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | model | - | a :class:`~mech_envs.lagrangian.LagrangianModel` |
    | parameters | {} | ``{symbol: value}`` for T and V's parameters |
    | actuated | all free coordinates | coordinates that receive a generalised force |
    | max_force | 1.0 | force limit(s) at ``|action| = 1`` (scalar or per control) |
    | target | zeros | x* = (q*, q'*), length 2n |
    | state_cost | 1 on q, 0.1 on q' | diagonal of W, length 2n |
    | action_cost | 0.01 | weight of ``|action|²`` |
    | angular | () | coordinates that are angles |
    | initial_state, initial_noise | target, 0.1 | the start distribution |
    | velocity_scale, obs_bound | 1.0, 10.0 | observation scaling and clip |
    | max_episode_steps | 200 | episode length (the env truncates itself) |
    | dt, substeps | 0.05, 10 | control period (s), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` (one dial per coordinate) or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §2.1 (the seven-step procedure); Goldstein, *Classical Mechanics* ch. 1-2, 8.

    >>> import sympy as sp
    >>> t = sp.symbols("t"); theta = sp.Function("theta")(t)
    >>> model = LagrangianModel(T=theta.diff(t)**2 / 2, V=-9.81 * sp.cos(theta), coordinates=[theta], time=t)
    >>> env = LagrangianEnv(model, max_force=2.0, angular=[theta], target=[np.pi, 0.0])
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((3,), (1,))
    """

    def __init__(self, model: LagrangianModel, parameters: Mapping | None = None, actuated: Iterable | None = None, max_force=1.0,
                 target=None, state_cost=None, action_cost: float = 0.01, angular: Iterable = (), initial_state=None, initial_noise=0.1,
                 velocity_scale: float = 1.0, obs_bound: float = 10.0, max_episode_steps: int = 200, dt: float = 0.05, substeps: int = 10,
                 render_mode: str | None = None):
        if not isinstance(model, LagrangianModel):
            raise TypeError(f"model must be a LagrangianModel, got {type(model).__name__}")
        system = model.to_system(parameters or {}, actuated=actuated)
        if system.control_dim == 0:
            raise ValueError("actuated must name at least one coordinate (or the model must have a driven one): the env needs an action")
        n = len(model.coordinates)
        self.model, self.n = model, n
        self.angular = list(angular)
        for q in self.angular:
            if q not in model.coordinates:
                raise ValueError(f"angular coordinate {q!r} is not one of the coordinates {model.coordinates}")
        self._angular_mask = np.array([q in self.angular for q in model.coordinates] + [False] * n)
        self.target = np.zeros(2 * n) if target is None else _per_component("target", target, 2 * n)
        self.state_cost = np.r_[np.ones(n), 0.1 * np.ones(n)] if state_cost is None else _per_component("state_cost", state_cost, 2 * n)
        if np.any(self.state_cost < 0):
            raise ValueError(f"state_cost must be >= 0, got {self.state_cost}")
        self.action_cost = validation.positive("action_cost", action_cost, allow_zero=True)
        self.initial_state = self.target.copy() if initial_state is None else _per_component("initial_state", initial_state, 2 * n)
        self.initial_noise = _per_component("initial_noise", initial_noise, 2 * n)
        if np.any(self.initial_noise < 0):
            raise ValueError(f"initial_noise must be >= 0, got {self.initial_noise}")
        self.velocity_scale = validation.positive("velocity_scale", velocity_scale)
        self.obs_bound = validation.positive("obs_bound", obs_bound)
        self.max_episode_steps = validation.integer_at_least("max_episode_steps", max_episode_steps, 1)
        super().__init__(system, dt=dt, substeps=substeps, max_control=max_force, render_mode=render_mode)
        dim = sum(2 if a else 1 for a in self._angular_mask[:n]) + n
        self.observation_space = gym.spaces.Box(-self.obs_bound, self.obs_bound, (dim,), dtype=np.float32)

    def error(self, state: np.ndarray) -> np.ndarray:
        """``x - x*`` over (q, q') with angle errors wrapped to (-π, π]; (..., 2n)."""
        e = state[..., : 2 * self.n] - self.target
        wrapped = np.pi - np.mod(np.pi - e, 2 * np.pi)
        return np.where(self._angular_mask, wrapped, e)

    def sample_state(self, rng):
        x = self.initial_state + rng.uniform(-1.0, 1.0, 2 * self.n) * self.initial_noise
        return np.r_[x, 0.0] if self.system.time_dependent else x

    def observe(self, state):
        parts = []
        e = self.error(state)
        for i in range(self.n):
            if self._angular_mask[i]:
                parts += [np.cos(state[..., i]), np.sin(state[..., i])]
            else:
                parts.append(e[..., i])
        parts += [state[..., self.n + i] / self.velocity_scale for i in range(self.n)]
        return np.stack(parts, axis=-1)

    def reward(self, previous, state, action):
        e = self.error(state)
        tracking = -np.sum(self.state_cost * e * e, axis=-1)
        effort = -self.action_cost * np.sum(action**2, axis=-1)
        return tracking + effort, {"tracking": tracking, "action": effort}

    def initial_memory(self, state):
        return {"steps": np.zeros(state.shape[:-1], dtype=np.int64)}

    def update_memory(self, memory, state):
        return {"steps": memory["steps"] + 1}

    def step(self, action):
        obs, reward, terminated, _, info = super().step(action)
        truncated = bool(self._memory["steps"] >= self.max_episode_steps) and not terminated
        return obs, reward, terminated, truncated, info

    def render_frame(self, state):
        """One dial per coordinate: a hand at angle q for angles, a bar of length q - q* otherwise."""
        size, n = 400, self.n
        canvas = Canvas(size, size, extent=1.0)
        radius = 0.8 / n
        for i in range(n):
            centre = np.array([-1.0 + (2 * i + 1) / n, 0.0])
            ring = np.linspace(0, 2 * np.pi, 49)
            canvas.polyline(centre + radius * np.stack([np.cos(ring), np.sin(ring)], -1), (190, 190, 180), 2)
            if self._angular_mask[i]:  # q = 0 points down, like a hanging pendulum
                hand = centre + radius * np.array([np.sin(state[i]), -np.cos(state[i])])
                goal = centre + radius * np.array([np.sin(self.target[i]), -np.cos(self.target[i])])
            else:
                hand = centre + np.array([radius * np.tanh(state[i] - self.target[i]), 0.0])
                goal = centre
            canvas.line(centre, goal, (214, 69, 65), 2)
            canvas.line(centre, hand, (52, 101, 164), 5)
            canvas.disc(hand, 8, (52, 101, 164))
        return canvas.image
