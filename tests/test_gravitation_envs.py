"""The gravitation tasks: their controllers solve them, invariants hold, failures end episodes cleanly."""

import gymnasium as gym
import numpy as np
import pytest

import mech_envs
from mech_envs.controllers import classical_controller, continuous_lqr
from mech_envs.systems.gravitation import collinear_linearisation

KEPLER, STATION, TRANSFER = (
    "mech_envs/KeplerTransfer-v0",
    "mech_envs/ThreeBodyStationKeeping-v0",
    "mech_envs/ThreeBodyTransfer-v0",
)


def run(env, policy, seed, options=None):
    obs, info = env.reset(seed=seed, options=options)
    infos, rewards = [info], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            return infos, rewards, terminated


# ----- KeplerTransfer ---------------------------------------------------------------------------
def test_kepler_element_feedback_reaches_mars_near_the_hohmann_delta_v():
    env = gym.make(KEPLER)
    controller = classical_controller(env)
    infos, rewards, terminated = run(env, lambda o: controller.predict(o)[0], seed=0)
    last = infos[-1]
    assert terminated and last["is_success"] and not last["numerical_error"]
    assert abs(last["a"] - 1.5237) < 0.01 and abs(last["e"] - 0.093) < 0.01
    # a continuous-thrust spiral cannot beat the impulsive optimum, and this law comes within 2 %
    assert last["hohmann_delta_v"] <= last["delta_v"] < 1.02 * last["hohmann_delta_v"]
    assert sum(rewards) > 10


def test_kepler_zero_thrust_keeps_the_orbit_and_its_invariants():
    env = gym.make(KEPLER)
    infos, rewards, terminated = run(env, lambda o: np.zeros(3), seed=1)
    assert not terminated and len(infos) == 501 and not infos[-1]["is_success"]
    assert infos[-1]["energy_drift"] < 1e-10 and infos[-1]["angular_momentum_drift"] < 1e-10
    assert abs(sum(rewards)) < 1e-9  # shaping telescopes to Φ(end) - Φ(start) = 0 on a Kepler orbit


def test_kepler_shaping_telescopes_and_fuel_is_counted():
    env = gym.make(KEPLER)
    env.reset(seed=2)
    u = env.unwrapped
    start = u.state
    shaping, fuel = 0.0, 0.0
    for _ in range(20):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
        shaping += info["reward_shaping"]
        fuel += info["reward_fuel"]
    np.testing.assert_allclose(shaping, u.potential(u.state) - u.potential(start), atol=1e-12)
    np.testing.assert_allclose(info["delta_v"], 20 * u.max_thrust * u.dt)
    np.testing.assert_allclose(fuel, -info["delta_v"])


def test_kepler_sun_plunge_and_escape_terminate_without_numerical_error():
    env = gym.make(KEPLER)
    # almost radial fall from 0.3 AU: it would cross the Sun between two checks without the look-ahead
    infos, rewards, terminated = run(
        env, lambda o: np.zeros(3), seed=0, options={"state": [0.3, 0, 0, 0, 0.05, 0]}
    )
    assert terminated and infos[-1]["fell_into_sun"] and not infos[-1]["numerical_error"]
    assert rewards[-1] < -5
    infos, rewards, terminated = run(
        env, lambda o: np.zeros(3), seed=0, options={"state": [19.99, 0, 0, 5.0, 0, 0]}
    )
    assert terminated and infos[-1]["escaped"] and len(rewards) == 1


def test_kepler_bad_parameters():
    with pytest.raises(ValueError, match="target_orbit"):
        gym.make(KEPLER, target_orbit=(1.5, 1.2))
    with pytest.raises(ValueError, match="max_thrust"):
        gym.make(KEPLER, max_thrust=-1.0)
    with pytest.raises(ValueError, match="gamma"):
        gym.make(KEPLER, gamma=0.0)


def test_kepler_close_solar_pass_needs_more_substeps():
    env = gym.make(KEPLER, substeps=1)  # h = 0.01 yr: one radian at r = 0.16 AU
    infos, _, terminated = run(
        env, lambda o: np.zeros(3), seed=0, options={"state": [0.3, 0, 0, 0, 2.0, 0]}
    )
    assert terminated and infos[-1]["numerical_error"]


# ----- ThreeBodyStationKeeping -----------------------------------------------------------------
def test_lqr_gain_matches_scipy_riccati():
    linalg = pytest.importorskip("scipy.linalg")
    a = collinear_linearisation(0.01215)
    b = np.vstack([np.zeros((3, 3)), np.eye(3)])
    q, r = np.diag([3.0, 2.0, 1.0, 0.5, 0.2, 0.1]), 0.7 * np.eye(3)
    p = linalg.solve_continuous_are(a, b, q, r)
    np.testing.assert_allclose(
        continuous_lqr(a, b, q, r), np.linalg.solve(r, b.T @ p), rtol=1e-8, atol=1e-10
    )
    closed = a - b @ continuous_lqr(a, b, q, r)
    assert np.max(np.linalg.eigvals(closed).real) < 0


def test_station_keeping_lqr_holds_l1_and_zero_action_does_not():
    env = gym.make(STATION)
    controller = classical_controller(env)
    infos, rewards, terminated = run(env, lambda o: controller.predict(o)[0], seed=0)
    assert not terminated and len(rewards) == 400 and infos[-1]["is_success"]
    assert infos[-1]["delta_v"] < 0.02 and min(rewards) > 0.5
    infos, rewards, terminated = run(env, lambda o: np.zeros(3), seed=0)
    assert (
        terminated
        and len(rewards) < 60
        and not infos[-1]["is_success"]
        and not infos[-1]["numerical_error"]
    )
    # uncontrolled, the Jacobi constant is an integral of the motion: its drift measures the integrator
    assert infos[-1]["jacobi_constant_drift"] < 1e-9 and infos[-1]["energy_drift"] < 1e-11


def test_station_keeping_l1_is_an_equilibrium_of_the_inertial_integration():
    env = gym.make(STATION)
    env.reset(seed=3)
    u = env.unwrapped
    at_l1 = u.system.from_synodic(u.state, np.concatenate([u.l1, np.zeros(3)]))
    env.reset(options={"state": at_l1})
    for _ in range(20):  # one time unit: round-off grows e^2.93, stays tiny
        _, reward, _, _, info = env.step(np.zeros(3))
    assert info["distance_from_l1"] < 1e-10 and reward > 0.999


def test_station_keeping_bad_parameters():
    with pytest.raises(ValueError, match="masses"):
        gym.make(STATION, masses=(1.0, 2.0, 0.0))
    with pytest.raises(ValueError, match="masses"):
        gym.make(STATION, masses=(1.0, 0.0))
    with pytest.raises(ValueError, match="radius"):
        gym.make(STATION, radius=0.0)


@pytest.mark.parametrize(
    "fast",
    [
        pytest.param(True, marks=pytest.mark.slow, id="compiled"),
        pytest.param(False, id="reference"),
    ],
)  # the any-masses class's kernels are a cold compile of ~55 s: the compiled driver in make test-slow
def test_station_keeping_integrates_any_masses(fast, monkeypatch):
    """The reset assumes a light craft, the system does not: a massive third body still conserves."""
    monkeypatch.setattr(mech_envs.fast, "ENABLED", fast)
    env = gym.make(STATION, masses=(0.5, 0.3, 0.2), gravitational_constant=2.0)
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(3))
    assert "jacobi_constant" not in info and info["energy_drift"] < 1e-9


# ----- ThreeBodyTransfer -----------------------------------------------------------------------
def test_transfer_controller_reaches_a_bound_lunar_orbit():
    env = gym.make(TRANSFER)
    controller = classical_controller(env)
    infos, rewards, terminated = run(env, lambda o: controller.predict(o)[0], seed=4)
    last = infos[-1]
    assert (
        terminated and last["is_success"] and not last["collided"] and not last["numerical_error"]
    )
    assert last["distance_from_moon"] < 0.1 and last["moon_energy"] < 0
    assert (
        last["jacobi_constant"] < env.unwrapped.jacobi_l1 < infos[0]["jacobi_constant"]
    )  # the neck was opened
    assert sum(rewards) > 15


def test_transfer_starts_sealed_in_the_earth_realm_and_coasts_on_its_jacobi_constant():
    env = gym.make(TRANSFER)
    obs, info = env.reset(seed=0)
    assert obs[6] > 1.0  # C far above C(L1)
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert not terminated and info["jacobi_constant_drift"] < 1e-9


def test_transfer_lunar_impact_is_a_collision_not_a_numerical_error():
    env = gym.make(TRANSFER)
    env.reset(seed=0)
    u = env.unwrapped
    toward_moon = np.concatenate(
        [u.moon - [0.05, 0.0, 0.0], [0.5, 0.0, 0.0]]
    )  # head-on from 19,000 km
    infos, rewards, terminated = run(
        env,
        lambda o: np.zeros(3),
        seed=0,
        options={"state": u.system.from_synodic(u.state, toward_moon)},
    )
    assert (
        terminated
        and infos[-1]["collided"]
        and not infos[-1]["numerical_error"]
        and rewards[-1] < -5
    )
