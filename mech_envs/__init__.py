"""mech_envs: Gymnasium environments from classical mechanics.

``import mech_envs`` registers every environment under the ``mech_envs/`` namespace::

    import gymnasium as gym
    import mech_envs
    env = gym.make("mech_envs/IntermediateAxis-v0")

``mech_envs.LADDERS`` holds each task's ladder of ids, easy to hard (``-v0``, ``-Randomized-v0``,
``-Noisy-v0``, and ``-Weak-v0`` where the task has one: :data:`mech_envs.RUNGS` says what each rung
adds); every id takes ``split="train"`` (the default) or ``"test"``, physics disjoint from
training's (:mod:`mech_envs.ladders`).
"""

from mech_envs.registration import ALL_IDS, ENV_IDS, LADDERS, RUNGS, register_envs

__version__ = "0.1.0"
__all__ = [
    "ALL_IDS",
    "ENV_IDS",
    "LADDERS",
    "RUNGS",
    "register_envs",
    "make_sb3_vec_env",
    "controllers",
]
# submodules reachable as attributes after ``import mech_envs``, imported on first use (the
# controllers import every task: no cost to a user who never asks for them)
_ON_USE = ("controllers",)


def __getattr__(name: str):
    if name in _ON_USE:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_sb3_vec_env(env_id: str, n_envs: int = 1, seed: int | None = None, **env_kwargs):
    """SB3 ``VecEnv`` of ``n_envs`` batched sub-envs of ``env_id``; see :func:`mech_envs.sb3.make_sb3_vec_env`."""
    from mech_envs.sb3 import make_sb3_vec_env as make  # SB3 is an optional extra: import it on use

    return make(env_id, n_envs, seed=seed, **env_kwargs)


register_envs()
