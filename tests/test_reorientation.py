"""Reorientation-v0: the slew against the eigenaxis bang-bang closed form, the attitude against
SciPy's rotations, the invariants of the free body, and the task's claims: zero torque fails, the
classical eigenaxis law (controllers.EigenaxisSlew) succeeds and keeps to its eigenaxis."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs import rotations
from mech_envs.controllers import classical_controller
from mech_envs.envs.reorientation import ReorientationEnv

ENV = "mech_envs/Reorientation-v0"
EPISODES = 50


def start_turned(env, axis, angle, w=(0.0, 0.0, 0.0)):
    """Reset ``env`` at the attitude ``angle`` (rad) about body axis ``axis`` from the target."""
    unit = np.eye(3)[axis]
    q = rotations.from_axis_angle(unit, angle)
    return env.reset(seed=0, options={"state": np.concatenate([q, w])})


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_bang_bang_about_a_principal_axis_takes_the_closed_form_time(axis):
    """Full torque against the error for ``T/2``, full braking for ``T/2``: from rest at φ about a
    principal axis the body arrives at the target at rest exactly when ``T = 2 sqrt(φ I_i / u)``
    (the angle chosen so that T/2 is 5 s, a whole number of steps), to 1e-9."""
    env = ReorientationEnv()
    half = 5.0
    angle = env.max_torque * half**2 / env.inertia[axis]  # φ = u (T/2)² / I_i
    assert 2 * np.sqrt(angle * env.inertia[axis] / env.max_torque) == pytest.approx(2 * half)
    start_turned(env, axis, angle)
    action = np.zeros(3)
    steps = round(half / env.dt)
    for sign in (-1.0, 1.0):
        action[axis] = sign
        for _ in range(steps):
            info = env.step(action)[4]
    assert info["attitude_error"] < 1e-9
    assert info["rate"] < 1e-12
    # half way, the peak rate of the closed form, sqrt(φ u / I_i), and half the angle turned
    start_turned(env, axis, angle)
    action[axis] = -1.0
    for _ in range(steps):
        info = env.step(action)[4]
    assert info["rate"] == pytest.approx(np.sqrt(angle * env.max_torque / env.inertia[axis]))
    assert info["attitude_error"] == pytest.approx(angle / 2, rel=1e-9)


def rotation_matrix_rates(_, y, inertia):
    """Euler's equations and the attitude as a rotation matrix, ``R' = R [w]x`` (the body's axes,
    the columns of R, turned by w): a form of the kinematics with no quaternion in it."""
    big_r, w = y[:9].reshape(3, 3), y[9:]
    cross_w = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    w_dot = np.cross(inertia * w, w) / inertia
    return np.concatenate([(big_r @ cross_w).ravel(), w_dot])


def test_the_free_attitude_is_scipys_rotation_of_the_matrix_equation():
    """Zero torque from a tumbling start: the env's quaternion, as SciPy's Rotation reads it
    (scalar last), against ``R' = R [w]x`` with Euler's equations integrated by SciPy's DOP853,
    to 1e-8 over 20 s; and the body rate against the same solution."""
    env = ReorientationEnv(dt=0.05, substeps=10)
    q0 = np.array([0.3, -0.5, 0.1, 0.8]) / np.linalg.norm([0.3, -0.5, 0.1, 0.8])
    w0 = np.array([0.4, -0.2, 0.6])
    env.reset(options={"state": np.concatenate([q0, w0])})
    inertia = np.array(env.inertia)
    r0 = Rotation.from_quat(np.roll(q0, -1)).as_matrix()
    times = np.arange(1, 401) * env.dt
    solution = solve_ivp(
        rotation_matrix_rates,
        (0.0, times[-1]),
        np.concatenate([r0.ravel(), w0]),
        method="DOP853",
        t_eval=times,
        rtol=1e-12,
        atol=1e-12,
        args=(inertia,),
    )
    for k in range(times.size):
        env.step(np.zeros(3))
        ours = Rotation.from_quat(np.roll(env.state[:4], -1)).as_matrix()
        np.testing.assert_allclose(ours, solution.y[:9, k].reshape(3, 3), atol=1e-8)
        np.testing.assert_allclose(env.state[4:], solution.y[9:, k], atol=1e-8)


def test_the_free_body_keeps_its_angular_momentum_and_energy():
    """Zero torque: L (inertial) and E are constant (info's drifts below 1e-9 over 40 s), and so
    |L|, which the torque would otherwise change."""
    env = gym.make(ENV)
    env.reset(seed=1)
    task = env.unwrapped
    w0 = np.array([0.3, 0.5, -0.4])
    env.reset(options={"state": np.concatenate([task.state[:4], w0])})
    start = task.system.angular_momentum(task.state)
    for _ in range(gym.spec(ENV).max_episode_steps - 1):
        info = env.step(np.zeros(3))[4]
    assert info["energy_drift"] < 1e-9 and info["angular_momentum_drift"] < 1e-9
    assert np.linalg.norm(info["angular_momentum"]) == pytest.approx(
        np.linalg.norm(start), rel=1e-9
    )


def test_the_observation_is_the_shorter_quaternion_and_the_scaled_rate():
    """``q`` and ``-q`` are one attitude: the observation takes the sign with ``qw >= 0``; the rate
    is ``w / rate_scale``; the attitude error is the rotation angle that SciPy reads off q."""
    env = ReorientationEnv()
    q = rotations.from_axis_angle(np.array([0.0, 0.6, 0.8]), 2.5)
    w = np.array([0.1, -0.2, 0.05])
    for sign in (1.0, -1.0):
        obs, info = env.reset(options={"state": np.concatenate([sign * q, w])})
        np.testing.assert_allclose(obs[:4], q, atol=1e-7)
        np.testing.assert_allclose(obs[4:], w / env.rate_scale, atol=1e-7)
        angle = Rotation.from_quat(np.roll(sign * q, -1)).magnitude()
        assert info["attitude_error"] == pytest.approx(angle, rel=1e-12)


def final_infos(policy):
    """``info`` at the end of each of the 50 episodes of seeds 0-49 (a vector env: row i is seed
    i), each episode's first observation and the time (s) it ended."""
    envs = gym.make_vec(ENV, num_envs=EPISODES)
    obs, info = envs.reset(seed=0)
    first = obs.astype(np.float64)
    ended = np.full(EPISODES, np.nan)
    last = {key: np.array(value) for key, value in info.items() if not key.startswith("_")}
    for step in range(1, gym.spec(ENV).max_episode_steps + 1):
        obs, _, terminated, truncated, info = envs.step(policy(envs, obs))
        new = (terminated | truncated) & np.isnan(ended)
        ended[new] = step * envs.unwrapped.task.dt
        for key in last:
            last[key][new] = info[key][new]
        if not np.isnan(ended).any():
            break
    return last, first, ended


def bang_bang_times_of_starts(first, task):
    """``2 sqrt(φ / α)`` of each start (rows of first observations): φ the angle and ê the axis of
    the rotation to the target (``q_v = sin(φ/2) ê``), ``α = max_torque / max_i |I_i ê_i|`` the
    largest acceleration about ê that the per-axis bound allows from rest (about a principal axis
    the closed form ``2 sqrt(φ I_i / max_torque)``; elsewhere the gyroscopic torque, zero at rest,
    is neglected)."""
    q_v = first[:, 1:4]
    sine = np.linalg.norm(q_v, axis=1)
    angle = 2.0 * np.arctan2(sine, first[:, 0])
    axis = q_v / sine[:, None]
    alpha = task.max_torque / np.max(np.abs(np.array(task.inertia) * axis), axis=1)
    return 2.0 * np.sqrt(angle / alpha)


def test_zero_torque_does_not_succeed():
    """The body stays where it started: no episode of seeds 0-49 ends at the target."""
    info, first, _ = final_infos(lambda envs, obs: np.zeros((EPISODES, 3)))
    assert not info["is_success"].any()
    angle = 2.0 * np.arctan2(np.linalg.norm(first[:, 1:4], axis=1), first[:, 0])
    np.testing.assert_allclose(info["attitude_error"], angle, atol=1e-6)  # float32 observations


def test_the_eigenaxis_law_succeeds():
    """EigenaxisSlew: at least 90 % of 50 seeded episodes held at the target for 2 s (measured:
    50 of 50); its slew (to the start of the 2 s held) takes 1.09-1.92 times (mean 1.51) the eigenaxis
    bang-bang time of its start (:func:`bang_bang_times_of_starts`)."""
    controller = None

    def slew(envs, obs):
        nonlocal controller
        controller = controller or classical_controller(envs)
        return controller.predict(obs)[0]

    info, first, ended = final_infos(slew)
    task = gym.make(ENV).unwrapped
    assert info["is_success"].mean() >= 0.9, info["is_success"]
    assert (info["attitude_error"][info["is_success"]] < task.success_angle).all()
    ratio = (ended - task.hold_time) / bang_bang_times_of_starts(first, task)
    print(
        f"slew / eigenaxis bang-bang: {ratio.min():.3f}-{ratio.max():.3f}, mean {ratio.mean():.3f}"
    )
    assert (ratio[info["is_success"]] > 1.0).all() and ratio.max() < 2.0


def test_the_eigenaxis_law_turns_about_the_eigenaxis():
    """From rest, Wie's law keeps the attitude error's vector part (the eigenaxis) along its
    initial direction all the way in (to 1°: the torque is held over each 0.1 s step; measured
    0.24-0.84°), for starts about no principal axis."""
    env = gym.make(ENV)
    controller = classical_controller(env)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        axis = obs[1:4] / np.linalg.norm(obs[1:4])
        worst = 0.0
        for _ in range(200):
            obs, _, terminated, _, info = env.step(controller.predict(obs)[0])
            if info["attitude_error"] < np.radians(2.0) or terminated:
                break
            now = obs[1:4] / np.linalg.norm(obs[1:4])
            worst = max(worst, np.degrees(np.arccos(min(float(now @ axis), 1.0))))
        print(f"seed {seed}: eigenaxis kept to {worst:.3g}°")
        assert worst < 1.0


def test_the_time_optimal_slew_is_not_the_eigenaxis_one():
    """Bilimoria & Wie (1993): with a bound on each axis' torque, the rest-to-rest eigenaxis slew is
    not time-optimal.  A 180° slew about axis 1, found by direct shooting on a model written apart
    from mech_envs (benchmarks/slew_yardsticks.py: Euler's equations and ``R' = R [w]x``, SLSQP),
    takes 8.78 s against the eigenaxis bang-bang's 11.21 s; the env, run with those torques, arrives
    at the target at rest."""
    from benchmarks.slew_yardsticks import eigenaxis_bang_bang_time, time_optimal_slew

    env = ReorientationEnv()
    inertia, u = np.array(env.inertia), env.max_torque
    duration, actions, residual = time_optimal_slew(inertia, u, 0, np.pi, intervals=40)
    assert residual < 1e-9
    assert duration < 0.8 * eigenaxis_bang_bang_time(inertia, u, 0, np.pi)
    assert np.abs(actions).max() <= 1.0
    env = ReorientationEnv(dt=duration / len(actions), substeps=4)
    start_turned(env, 0, np.pi)
    for action in actions:
        info = env.step(action)[4]
    assert info["attitude_error"] < 1e-5 and info["rate"] < 1e-6  # float32 actions
