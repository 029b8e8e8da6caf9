"""The registry of every mech_envs id, in one table: a row is an entry point, an episode length and
keyword arguments, so a variant of a task is one line (as dm_control's ``balance_sparse``) rather
than a subclass: ``"mech_envs/X-hard-v0": ("...:XEnv", 300, {"challenge": "hard"})``."""

from __future__ import annotations

import gymnasium as gym

from mech_envs.challenges import PRESETS
from mech_envs.vector import vector_entry_point

# id -> (entry point, max_episode_steps[, keyword arguments])
_ENVS: dict[str, tuple] = {
    "mech_envs/IntermediateAxis-v0": ("mech_envs.envs.intermediate_axis:IntermediateAxisEnv", 300),
    "mech_envs/DzhanibekovFlip-v0": ("mech_envs.envs.dzhanibekov_flip:DzhanibekovFlipEnv", 800),
    "mech_envs/Reorientation-v0": ("mech_envs.envs.reorientation:ReorientationEnv", 400),
    "mech_envs/NutationDamping-v0": ("mech_envs.envs.nutation_damping:NutationDampingEnv", 300),
    "mech_envs/HeavyTop-v0": ("mech_envs.envs.heavy_top:HeavyTopEnv", 400),
    "mech_envs/SleepingTop-v0": ("mech_envs.envs.sleeping_top:SleepingTopEnv", 800),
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
    "mech_envs/LyapunovOrbit-v0": ("mech_envs.envs.lyapunov_orbit:LyapunovOrbitEnv", 400),
    "mech_envs/LagrangeTriangle-v0": ("mech_envs.envs.lagrange_triangle:LagrangeTriangleEnv", 200),
}

#: the tasks, each an id of its own physics at its default arguments
ENV_IDS: tuple[str, ...] = tuple(_ENVS)

#: each task's actuator bound: the argument its top rung cuts (benchmarks/ladder_knee.py)
ACTUATORS: dict[str, str] = {
    "IntermediateAxis": "max_torque",
    "DzhanibekovFlip": "max_torque",
    "Reorientation": "max_torque",
    "NutationDamping": "max_torque",
    "HeavyTop": "max_torque",
    "SleepingTop": "max_torque",
    "SlidingWedge": "max_accel",
    "SphericalPendulum": "max_torque",
    "SphericalPendulumSwingUp": "torque_ratio",
    "KeplerTransfer": "max_thrust",
    "KeplerRendezvous": "max_thrust_n",
    "ThreeBodyStationKeeping": "max_thrust",
    "ThreeBodyTransfer": "max_thrust",
    "LyapunovOrbit": "max_thrust",
    "LagrangeTriangle": "max_thrust",
}

#: the rungs above each task's -v0, easy to hard (mech_envs.ladders): keyword arguments, and what
#: makes the rung harder than the one below it; a task climbs the last one only where it has a
#: bound in :data:`WEAK_BOUNDS`
_EASY = PRESETS["easy"]  # the Noisy rung's knobs, named in its description
RUNGS: dict[str, tuple[dict, str]] = {
    "Randomized": (
        {"randomize": "medium"},
        "the physics drawn anew at every reset from the task's medium ranges (inertia, torque or "
        "thrust bound, masses, lengths, angles: the task's `challenge_ranges`): one policy must "
        "serve a family of systems it is not told the members of",
    ),
    "Noisy": (
        {"randomize": "medium", "challenge": "easy"},
        "that family, seen and driven through the easy challenge (mech_envs.challenges): Gaussian "
        f"noise on every observation entry (σ {_EASY.observation_noise:.2%} of its bound) and on "
        f"every action component (σ {_EASY.action_noise:g} in action units, whose bound is 1)",
    ),
    "Weak": (
        {"randomize": "medium", "challenge": "easy"},
        "the noisy family with the actuator bound (`ACTUATORS`) cut to the knee of the classical "
        "law: the smallest bound at which the reference still succeeds on >= 90 % of the test "
        "split (benchmarks/ladder_knee.py), so every move must count and is still enough",
    ),
}

#: task -> its actuator bound on the Weak rung: the knee fraction of benchmarks/ladder_knee.json
#: times the nominal bound (tests/test_ladders.py holds them equal).  Absent where the knee is the
#: nominal bound itself (the Noisy rung is then the law's limit) or where the law fails even there
WEAK_BOUNDS: dict[str, float] = {
    "IntermediateAxis": 0.35 * 0.005,
    "DzhanibekovFlip": 0.7 * 0.005,
    "Reorientation": 0.7 * 0.05,
    "NutationDamping": 0.7 * 0.01,
    "HeavyTop": 0.18 * 0.003924,  # 0.2 M g R at the default top
    "SleepingTop": 0.7 * 0.000981,  # 0.05 M g R at the default top
    "SphericalPendulum": 0.5 * 2.0,
    "SphericalPendulumSwingUp": 0.5 * 0.25,
    "ThreeBodyStationKeeping": 0.35 * 0.03,
    "LyapunovOrbit": 0.5 * 0.05,
    "LagrangeTriangle": 0.35 * 0.01,
}

#: task name -> its ladder of ids, easy to hard: the -v0, then one id per rung it climbs
LADDERS: dict[str, tuple[str, ...]] = {}
for _env_id in ENV_IDS:
    _task = _env_id.split("/")[1].rsplit("-", 1)[0]
    _entry_point, _steps = _ENVS[_env_id][:2]
    _ladder = [_env_id]
    for _rung, (_kwargs, _) in RUNGS.items():
        if _rung == "Weak":
            if _task not in WEAK_BOUNDS:
                continue
            _kwargs = {**_kwargs, ACTUATORS[_task]: WEAK_BOUNDS[_task]}
        _ladder.append(_env_id.replace("-v0", f"-{_rung}-v0"))
        _ENVS[_ladder[-1]] = (_entry_point, _steps, _kwargs)
    LADDERS[_task] = tuple(_ladder)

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
