"""Your own system from T and V, or from H: :class:`LagrangianModel` (Lagrange's equations derived
from ``L = T - V - U`` by sympy, with friction from Rayleigh's F,
:mod:`mech_envs.systems.lagrangian_model`), :class:`HamiltonianModel` (Hamilton's equations from
``H(q, p, t)``, :mod:`mech_envs.systems.hamiltonian_model`) and :func:`register`, which makes
either a Gymnasium id (:class:`~mech_envs.envs.lagrangian_env.LagrangianEnv`).

This module is the front door only: the models (physics, below the envs) and the env (a task over
them) live in their layers, and this one stands above both::

    from mech_envs.lagrangian import HamiltonianModel, LagrangianModel, register
"""

from __future__ import annotations

import gymnasium as gym

from mech_envs.envs.lagrangian_env import ENTRY_POINT, LagrangianEnv
from mech_envs.registration import ENV_IDS
from mech_envs.systems.hamiltonian_model import HamiltonianModel
from mech_envs.systems.lagrangian_model import (
    LagrangianModel,
    LagrangianSystem,
    MechanicalModel,
    check_assumptions,
)
from mech_envs.vector import vector_entry_point

__all__ = [
    "HamiltonianModel",
    "LagrangianModel",
    "LagrangianSystem",
    "MechanicalModel",
    "check_assumptions",
    "register",
]


def register(
    env_id: str, model: MechanicalModel | str, max_episode_steps: int = 200, **task_kwargs
) -> None:
    """Register ``env_id`` as a :class:`~mech_envs.envs.lagrangian_env.LagrangianEnv` of ``model`` (a
    :class:`LagrangianModel` or a :class:`HamiltonianModel`) with the
    task arguments ``task_kwargs``: then ``gym.make(env_id)``, ``gym.make_vec(env_id, n,
    vectorization_mode="vector_entry_point")``, ``mech_envs.make_sb3_vec_env(env_id, n)``, ``python -m
    training.train --env env_id --gym-packages <your module>`` and rl-zoo3 (``--gym-packages``) reach it.

    ``model`` is the model itself, or a ``"module:attr"`` reference to it or to a function returning
    the env's arguments (:func:`~mech_envs.envs.lagrangian_env.referenced`): registered by reference
    (with JSON-able ``task_kwargs``) the spec holds strings only, so ``gym.spec(env_id).to_json()``
    serialises it (Minari records it, a Ray worker re-imports it); with the model object it
    cannot (Gymnasium serialises no sympy objects).

    The arguments are checked here, by building the env once, so that a mistake shows at registration
    rather than in a training job.  Registering an id again replaces it (a re-run notebook cell), but
    not one of the suite's own ids."""
    if not isinstance(env_id, str) or "/" not in env_id or "-v" not in env_id:
        raise ValueError(f"env_id must look like 'namespace/Name-v0', got {env_id!r}")
    if env_id in ENV_IDS:
        raise ValueError(
            f"{env_id} is one of mech_envs' own ids: register your system under another"
        )
    kwargs = {"model": model, **task_kwargs, "max_episode_steps": max_episode_steps}
    LagrangianEnv(**kwargs).close()
    entry_point = ENTRY_POINT
    if env_id in gym.registry:
        del gym.registry[
            env_id
        ]  # registering again replaces (a re-run notebook cell, a changed model)
    gym.register(
        id=env_id,
        entry_point=entry_point,
        vector_entry_point=vector_entry_point(entry_point),
        max_episode_steps=max_episode_steps,
        kwargs=kwargs,
    )
