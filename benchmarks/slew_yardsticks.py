"""Reorientation-v0's yardsticks: the classical eigenaxis law's slew time against the eigenaxis
bang-bang time in closed form and against a numerically time-optimal slew (Bilimoria & Wie 1993:
with a torque bound on each axis, the time-optimal rest-to-rest slew is not the eigenaxis one).

The time-optimal slew is found by direct single shooting: the torques piecewise constant on ``N``
equal intervals of a free duration T, Euler's equations and ``R' = R [w]x`` written out here (not
mech_envs' physics), integrated by RK4 on each interval, and SciPy's SLSQP minimising T subject to
arriving at the target at rest with ``|τ_i| <= max_torque``.  It is an upper bound of the optimum
(a finer N can only do better), started from a slightly perturbed eigenaxis bang-bang.
tests/test_reorientation.py replays its torques in the env.

    python benchmarks/slew_yardsticks.py [--intervals 40]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def eigenaxis_bang_bang_time(inertia, max_torque: float, axis: int, angle: float) -> float:
    """``2 sqrt(φ I_i / u)``: full torque about principal axis ``i`` to half way, full braking
    after (the rest-to-rest eigenaxis slew by φ about a principal axis, where the gyroscopic torque
    vanishes)."""
    return float(2.0 * np.sqrt(angle * inertia[axis] / max_torque))


def _rates(x, torque, inertia):
    """Euler's equations and the attitude matrix's ``R' = R [w]x`` of rows ``x`` (B, 12)."""
    r, w = x[:, :9].reshape(-1, 3, 3), x[:, 9:]
    big_w = np.zeros((x.shape[0], 3, 3))
    big_w[:, 0, 1], big_w[:, 0, 2], big_w[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    big_w -= np.transpose(big_w, (0, 2, 1))
    w_dot = (np.cross(inertia * w, w) + torque) / inertia
    return np.concatenate([(r @ big_w).reshape(-1, 9), w_dot], axis=1)


def _arrival(z, start, inertia, max_torque, intervals, substeps, rate_unit):
    """At the end, for rows of decision vectors ``z`` (B, 3N + 1): the attitude error as the skew
    part of R (``2 sin φ ê``, zero at the target and at φ = π), the rate over ``rate_unit``, and
    ``trace R - 2`` (``2 cos φ - 1``: positive below 60°, which tells the target from φ = π)."""
    rows = z.shape[0]
    actions, duration = z[:, :-1].reshape(rows, intervals, 3), z[:, -1]
    x = np.repeat(np.concatenate([start.ravel(), np.zeros(3)])[None], rows, axis=0)
    h = (duration / (intervals * substeps))[:, None]
    for k in range(intervals):
        torque = actions[:, k] * max_torque
        for _ in range(substeps):
            k1 = _rates(x, torque, inertia)
            k2 = _rates(x + 0.5 * h * k1, torque, inertia)
            k3 = _rates(x + 0.5 * h * k2, torque, inertia)
            k4 = _rates(x + h * k3, torque, inertia)
            x = x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
    r = x[:, :9].reshape(-1, 3, 3)
    skew = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1)
    near = np.trace(r, axis1=1, axis2=2) - 2.0
    return np.concatenate([skew, x[:, 9:] / rate_unit, near[:, None]], axis=1)


def time_optimal_slew(
    inertia,
    max_torque: float,
    axis: int,
    angle: float,
    intervals: int = 40,
    substeps: int = 4,
    seed: int = 0,
):
    """The shortest rest-to-rest slew by ``angle`` about principal ``axis`` that SLSQP finds with
    torques constant on ``intervals`` equal intervals: ``(T, actions (intervals, 3), residual)``,
    the actions ``τ / max_torque``, the residual the largest arrival error (rad, and rad/s over the
    bang-bang peak rate)."""
    inertia = np.asarray(inertia, dtype=np.float64)
    unit = np.eye(3)[axis]
    c, s = np.cos(angle), np.sin(angle)
    cross = np.array([[0, -unit[2], unit[1]], [unit[2], 0, -unit[0]], [-unit[1], unit[0], 0]])
    start = np.eye(3) * c + s * cross + (1 - c) * np.outer(unit, unit)  # Rodrigues
    guess = eigenaxis_bang_bang_time(inertia, max_torque, axis, angle)
    rate_unit = np.sqrt(angle * max_torque / inertia[axis])  # the bang-bang's peak rate
    actions = np.zeros((intervals, 3))
    actions[: intervals // 2, axis], actions[intervals // 2 :, axis] = -1.0, 1.0
    rng = np.random.default_rng(seed)  # off the symmetric eigenaxis start, a stationary point
    actions = np.clip(actions + 0.05 * rng.standard_normal(actions.shape), -1.0, 1.0)
    z0 = np.concatenate([actions.ravel(), [1.02 * guess]])
    step = 1e-7
    memo: dict[bytes, tuple] = {}

    def arrival(z):  # the constraint and its forward-difference Jacobian, from one batch of rows
        key = z.tobytes()
        if key not in memo:
            rows = np.vstack([z, z + step * np.eye(z.size)])
            values = _arrival(rows, start, inertia, max_torque, intervals, substeps, rate_unit)
            memo.clear()
            memo[key] = (values[0], ((values[1:] - values[0]) / step).T)
        return memo[key]

    result = minimize(
        lambda z: z[-1],
        z0,
        jac=lambda z: np.eye(z.size)[-1],
        method="SLSQP",
        bounds=[(-1.0, 1.0)] * (3 * intervals) + [(0.3 * guess, 2.0 * guess)],
        constraints=[
            {"type": "eq", "fun": lambda z: arrival(z)[0][:6], "jac": lambda z: arrival(z)[1][:6]},
            {
                "type": "ineq",
                "fun": lambda z: arrival(z)[0][6:],
                "jac": lambda z: arrival(z)[1][6:],
            },
        ],
        options={"maxiter": 300, "ftol": 1e-10},
    )
    z = result.x
    residual = float(np.abs(arrival(z)[0][:6]).max())
    return float(z[-1]), z[:-1].reshape(intervals, 3), residual


def controller_slew_time(axis: int, angle: float, **arguments) -> float:
    """The time (s) Reorientation-v0's classical controller takes from rest at ``angle`` about
    body axis ``axis`` to the start of the held interval that ends its episode (its end minus
    ``hold_time``); NaN if it does not succeed within the episode."""
    import gymnasium as gym

    import mech_envs  # noqa: F401
    from mech_envs import rotations
    from mech_envs.controllers import classical_controller

    env = gym.make("mech_envs/Reorientation-v0", **arguments)
    task = env.unwrapped
    q = rotations.from_axis_angle(np.eye(3)[axis], angle)
    obs, _ = env.reset(seed=0, options={"state": np.concatenate([q, np.zeros(3)])})
    controller = classical_controller(env)
    for step in range(1, gym.spec("mech_envs/Reorientation-v0").max_episode_steps + 1):
        obs, _, terminated, truncated, info = env.step(controller.predict(obs)[0])
        if terminated or truncated:
            return step * task.dt - task.hold_time if info["is_success"] else float("nan")
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--intervals", type=int, default=40)
    args = parser.parse_args()
    from mech_envs.envs.reorientation import ReorientationEnv

    nominal = ReorientationEnv()
    inertia, u = np.array(nominal.inertia), nominal.max_torque
    print(
        f"| body | slew | eigenaxis bang-bang (s) | time-optimal, N = {args.intervals} (s) | "
        "ratio | classical controller (s) | ratio to bang-bang |"
    )
    print("|---|---|---|---|---|---|---|")
    cases = [("sphere, I = 1, u = 1", np.ones(3), 1.0, 0, False)]
    cases += [(f"I = (1/2, 1/3, 1/4), u = {u}", inertia, u, i, True) for i in range(3)]
    for name, body, torque, axis, ours in cases:
        bang = eigenaxis_bang_bang_time(body, torque, axis, np.pi)
        best, _, residual = time_optimal_slew(body, torque, axis, np.pi, args.intervals)
        shown = f"{best:.3f}" if residual < 1e-8 else f"{best:.3f} (residual {residual:.1e})"
        if ours:
            slew = controller_slew_time(axis, np.pi)
            tail = f"{slew:.1f} | {slew / bang:.2f}"
        else:
            tail = "— | —"
        print(
            f"| {name} | 180° about axis {axis + 1} | {bang:.3f} | {shown} | "
            f"{best / bang:.3f} | {tail} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
