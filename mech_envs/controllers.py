"""Classical controllers, one per task: the baselines an agent must beat, and proof each task is solvable.

Each controller maps observations (batched over leading axes) to actions in ``[-1, 1]`` and has
SB3's ``predict`` signature, so ``stable_baselines3.common.evaluation.evaluate_policy`` takes it.
Get the one for an env with :func:`classical_controller`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import rotations

from mech_envs.envs.rigid_body import HeavyTopEnv, IntermediateAxisEnv, NutationDampingEnv


class Controller:
    """Base: ``controller(obs) -> action``; ``predict`` as in SB3."""

    def __init__(self, env: gym.Env):
        self.env = env.unwrapped

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return np.clip(self(np.asarray(observation, dtype=np.float64)), -1.0, 1.0).astype(np.float32), state


class IntermediateAxisPD(Controller):
    """Saturated rate feedback that cancels the gyroscopic torque: ``τ = sat(-(I w) x w - k I (w - Ω ŷ))``.

    Unsaturated, the rate error then obeys ``e' = -k e``: the hyperbolic point becomes a stable node.
    """

    def __init__(self, env, gain: float = 1.0):
        super().__init__(env)
        self.gain = gain

    def __call__(self, obs):
        e = self.env
        inertia, s = e.system.inertia, e.spin_rate
        w = obs * s
        target = np.array([0.0, s, 0.0])
        torque = -rotations.cross(inertia * w, w) - self.gain * inertia * (w - target)
        return np.clip(torque / e.max_torque, -1.0, 1.0)


class NutationDampingPD(Controller):
    """Rate damping on the one actuated axis, ``τ1 = sat(-k I1 w1)``: it removes transverse kinetic
    energy at ``-k I1 w1²`` and never adds any, whatever the phase."""

    def __init__(self, env, gain: float = 2.0):
        super().__init__(env)
        self.gain = gain

    def __call__(self, obs):
        e = self.env
        torque = -self.gain * e.system.inertia[0] * obs[..., :1] * e.spin_rate
        return np.clip(torque / e.max_torque, -1.0, 1.0)


class HeavyTopPD(Controller):
    """Gyroscopic PD in the nodal frame ``(e3, ê_θ, ê_φ)``.

    A torque moves the angular momentum ``L ≈ I3 w3 e3`` along itself, so ``τ_θ = -I3 w3 k (θ - θ*)``
    tilts the axis to the target at rate k.  The axis' velocity relative to steady precession,
    ``e3' - e3'* = a ê_θ + b ê_φ`` (``a = θ'``, ``b = (φ' - Φ*) sin θ``), belongs to the transverse
    angular velocity ``ω⊥ = e3 x (e3' - e3'*) = a ê_φ - b ê_θ``; the torque ``-c ω⊥ = c b ê_θ - c a ê_φ``
    drains its kinetic energy at ``c |ω⊥|²`` and so damps the nutation (gyroscopic terms do no work)."""

    def __init__(self, env, tilt_gain: float = 3.0, damping: float | None = None):
        super().__init__(env)
        self.tilt_gain = tilt_gain
        self.damping = 20.0 * 0.5 * (self.env.system.inertia[0] + self.env.system.inertia[1]) if damping is None else damping

    def __call__(self, obs):
        e = self.env
        h = e.system.inertia[2] * e.spin_rate * (1.0 + obs[..., 3:4])
        tilt = -h * self.tilt_gain * e.theta_scale * obs[..., 0:1]
        a, b = obs[..., 1:2] * e.rate_scale, obs[..., 2:3] * e.rate_scale
        torque = np.concatenate([tilt + self.damping * b, -self.damping * a], axis=-1)
        return np.clip(torque / e.max_torque, -1.0, 1.0)


_CONTROLLERS = {IntermediateAxisEnv: IntermediateAxisPD, NutationDampingEnv: NutationDampingPD, HeavyTopEnv: HeavyTopPD}


def classical_controller(env: gym.Env, **gains) -> Controller:
    """The classical controller of an env's task (looked up by its class)."""
    for cls, controller in _CONTROLLERS.items():
        if isinstance(env.unwrapped, cls):
            return controller(env, **gains)
    raise ValueError(f"no classical controller for {type(env.unwrapped).__name__}")
