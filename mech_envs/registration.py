"""The registry of every mech_envs id, in one table: a row is an entry point, an episode length and
keyword arguments, so a variant of a task is one line (as dm_control's ``balance_sparse``) rather
than a subclass: ``"mech_envs/X-hard-v0": ("...:XEnv", 300, {"challenge": "hard"})``."""

from __future__ import annotations

import gymnasium as gym

from mech_envs.vector import vector_entry_point

# id -> (entry point, max_episode_steps[, keyword arguments])
_ENVS: dict[str, tuple] = {
    "mech_envs/IntermediateAxis-v0": ("mech_envs.envs.intermediate_axis:IntermediateAxisEnv", 300),
    "mech_envs/DzhanibekovFlip-v0": ("mech_envs.envs.dzhanibekov_flip:DzhanibekovFlipEnv", 800),
    "mech_envs/NutationDamping-v0": ("mech_envs.envs.nutation_damping:NutationDampingEnv", 300),
    "mech_envs/HeavyTop-v0": ("mech_envs.envs.heavy_top:HeavyTopEnv", 400),
    "mech_envs/SlidingWedge-v0": ("mech_envs.envs.sliding_wedge:SlidingWedgeEnv", 200),
    "mech_envs/SphericalPendulum-v0": (
        "mech_envs.envs.spherical_pendulum:SphericalPendulumEnv",
        300,
    ),
    "mech_envs/SphericalPendulumSwingUp-v0": (
        "mech_envs.envs.spherical_pendulum_swing_up:SphericalPendulumSwingUpEnv",
        400,
    ),
    "mech_envs/KeplerTransfer-v0": ("mech_envs.envs.kepler_transfer:KeplerTransferEnv", 500),
    "mech_envs/KeplerRendezvous-v0": ("mech_envs.envs.kepler_rendezvous:KeplerRendezvousEnv", 40),
    "mech_envs/ThreeBodyStationKeeping-v0": (
        "mech_envs.envs.three_body_station_keeping:ThreeBodyStationKeepingEnv",
        400,
    ),
    "mech_envs/ThreeBodyTransfer-v0": (
        "mech_envs.envs.three_body_transfer:ThreeBodyTransferEnv",
        4000,
    ),
}

#: the eight tasks, each an id of its own physics at its default arguments
ENV_IDS: tuple[str, ...] = tuple(_ENVS)

#: the rungs above each task's -v0, easy to hard (mech_envs.ladders): keyword arguments, and what
#: makes the rung harder than the one below it
RUNGS: dict[str, tuple[dict, str]] = {
    "Randomized": (
        {"randomize": "medium"},
        "the physics drawn anew at every reset from the task's medium ranges (inertia, torque or "
        "thrust bound, masses, lengths, angles: the task's `challenge_ranges`): one policy must "
        "serve a family of systems it is not told the members of",
    ),
    "Noisy": (
        {"randomize": "medium", "challenge": "easy"},
        "that family, seen and driven through the easy challenge: observation noise, dropped and "
        "stuck observations, action noise and a one-step delay, missed torque or thrust, random "
        "pushes and slow drift of the physics within an episode",
    ),
}

#: task name -> its ladder of ids, easy to hard: the -v0, then one id per rung
LADDERS: dict[str, tuple[str, ...]] = {
    env_id.split("/")[1].rsplit("-", 1)[0]: (
        env_id,
        *(env_id.replace("-v0", f"-{rung}-v0") for rung in RUNGS),
    )
    for env_id in ENV_IDS
}
for _task, _ladder in LADDERS.items():
    _entry_point, _steps = _ENVS[_ladder[0]][:2]
    for _id, (_kwargs, _) in zip(_ladder[1:], RUNGS.values()):
        _ENVS[_id] = (_entry_point, _steps, _kwargs)

#: every registered id: the tasks and their rungs
ALL_IDS: tuple[str, ...] = tuple(_ENVS)


def register_envs() -> None:
    """Register every id (idempotent: ids already registered are left alone)."""
    for env_id, (entry_point, steps, *kwargs) in _ENVS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=steps,
                vector_entry_point=vector_entry_point(entry_point),
                kwargs=dict(kwargs[0]) if kwargs else {},
            )
