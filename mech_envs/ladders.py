"""The benchmark's ladders: each task's ids easy to hard, their held-out split, and normalised scores.

``mech_envs.LADDERS[task]`` is ``(task-v0, task-Randomized-v0, task-Noisy-v0[, task-Weak-v0])``
(:data:`mech_envs.registration.RUNGS` says what each rung adds; the Weak rung cuts the actuator
bound to where the classical law starts to fail, benchmarks/ladder_knee.py).  Every id takes ``split="train"``
(the default) or ``split="test"``: a test episode draws each argument of the task's ``test_widths``
from its held-out box ``nominal (1 ± w)`` *outside* the training range (the nominal value itself
for a rung whose training does not vary it), so the two splits share no physics
(:func:`mech_envs.variation.split_ranges`; tests/test_ladders.py proves the supports disjoint).

A rung's score normalises a return ``R`` between two policies run on the same seeded episodes:
zero action (score 0) and the rung's reference, its classical controller (score 1)::

    score = (R - R_zero) / (R_ref - R_zero)        optimality gap = 1 - score

(as Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice", normalise Atari's by
random and human play).  :func:`references` measures both on a split's seeded episodes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs.registration import LADDERS, RUNGS

__all__ = [
    "LADDERS",
    "RUNGS",
    "rung_of",
    "run_episodes",
    "run_single_episodes",
    "references",
    "score",
]

#: the first seed of the evaluation episodes (episode i: seed + i); training seeds lie below it
EVALUATION_SEED = 1000
EPISODES = 50


def rung_of(env_id: str) -> tuple[str, int]:
    """The task and the rung index (0: its -v0) of a ladder's id."""
    for task, ladder in LADDERS.items():
        if env_id in ladder:
            return task, ladder.index(env_id)
    raise ValueError(f"{env_id!r} is on no ladder; the ladders: {sorted(LADDERS)}")


def run_episodes(envs, policy, seed: int) -> dict[str, list]:
    """One episode per row of the native vector env ``envs`` (row i: seed ``seed + i``) under
    ``policy(observations) -> actions``: each episode's return, success at its last step, whether
    it terminated, and its length."""
    rows = envs.num_envs
    obs, _ = envs.reset(seed=seed)
    returns, lengths = np.zeros(rows), np.zeros(rows, dtype=int)
    success, terminated, done = (np.zeros(rows, dtype=bool) for _ in range(3))
    while not done.all():
        obs, reward, term, trunc, info = envs.step(policy(obs))
        live = ~done  # next-step autoreset: a finished row's next step is a reset, not counted
        returns[live] += np.asarray(reward, dtype=np.float64)[live]
        lengths[live] += 1
        ended = live & (term | trunc)
        success[ended] = np.asarray(info["is_success"], dtype=bool)[ended]
        terminated[ended] = np.asarray(term, dtype=bool)[ended]
        done |= ended
    return {
        "returns": returns.tolist(),
        "success": success.tolist(),
        "terminated": terminated.tolist(),
        "lengths": lengths.tolist(),
    }


def run_single_episodes(env, policy, seed: int, episodes: int) -> dict[str, list]:
    """:func:`run_episodes`' episodes through one single env (episode i: ``reset(seed=seed + i)``):
    there a controller built from the env reads each episode's own arguments (the env's attributes
    follow its draws), so it knows the physics it acts on."""
    out = {"returns": [], "success": [], "terminated": [], "lengths": []}
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, steps = 0.0, 0
        while True:
            obs, reward, term, trunc, info = env.step(policy(obs))
            total += float(reward)
            steps += 1
            if term or trunc:
                break
        out["returns"].append(total)
        out["success"].append(bool(info["is_success"]))
        out["terminated"].append(bool(term))
        out["lengths"].append(steps)
    return out


def references(
    env_id: str,
    split: str = "test",
    episodes: int = EPISODES,
    seed: int = EVALUATION_SEED,
    **kwargs,
) -> dict:
    """Zero action's and the reference's episodes on ``split``, the same seeded episodes for both
    (``kwargs``: the env's own arguments over the id's).
    The reference is :func:`mech_envs.controllers.classical_controller` told each episode's physics
    (run through a single env, whose attributes follow the episode's draws) and acting on what an
    agent sees (the corrupted observation, where the rung has a challenge): an oracle of the
    physics, not of the state."""
    from mech_envs.controllers import classical_controller

    envs = gym.make_vec(env_id, num_envs=episodes, split=split, **kwargs)
    try:
        zero = np.zeros((episodes, *envs.single_action_space.shape), dtype=np.float32)
        zero_runs = run_episodes(envs, lambda obs: zero, seed)
    finally:
        envs.close()
    env = gym.make(env_id, split=split, **kwargs)
    try:
        controller = classical_controller(env)
        reference_runs = run_single_episodes(
            env, lambda obs: controller.predict(obs, deterministic=True)[0], seed, episodes
        )
    finally:
        env.close()
    return {
        "env_id": env_id,
        "split": split,
        "episodes": episodes,
        "seed": seed,
        "zero": zero_runs,
        "reference": reference_runs,
    }


def score(returns, zero_return: float, reference_return: float) -> np.ndarray:
    """``(R - R_zero) / (R_ref - R_zero)`` of each return (0: zero action's mean, 1: the
    reference's); a ValueError where the two anchors coincide (the score would mean nothing)."""
    span = float(reference_return) - float(zero_return)
    if not np.isfinite(span) or abs(span) < 1e-12 * max(1.0, abs(float(reference_return))):
        raise ValueError(
            f"the reference's mean return {reference_return} equals zero action's {zero_return}: "
            "no score can be normalised between them"
        )
    return (np.asarray(returns, dtype=np.float64) - float(zero_return)) / span
