"""The reference transfer of ThreeBodyTransfer-v0 (mech_envs.controllers.JacobiTransfer): it captures.

The default suite flies a few seeded episodes through the single env and the ladder's neck rung;
``-m slow`` flies the 100 evaluation seeds (10000-10099) of the default task and needs 90 %.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mech_envs  # noqa: F401
from mech_envs import transfer_reference as reference
from mech_envs.controllers import JacobiTransfer, classical_controller
from mech_envs.envs.gravitation_common import delta_v_km_s

ID = "mech_envs/ThreeBodyTransfer-v0"


@pytest.fixture(scope="module")
def controller():
    return classical_controller(gym.make(ID))


def play(env, controller, seed):
    """One episode through the single env and the controller's ``predict``: the last step's info."""
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(controller.predict(obs)[0])
        done = terminated or truncated
    return info


def test_the_classical_controller_is_the_reference_with_a_planned_departure(controller):
    assert isinstance(controller, JacobiTransfer)
    assert 0.0 <= controller.departure_angle < 2 * np.pi
    # on the start circle C lies above the departure threshold for every start angle
    env = gym.make_vec(ID, num_envs=50)
    obs, _ = env.reset(seed=0)
    assert (obs[:, 6] > controller.departed_below).all()


@pytest.mark.parametrize("seed", [10000, 10001, 10002])
def test_the_reference_captures_single_env_episodes(controller, seed):
    info = play(gym.make(ID), controller, seed)
    assert info["is_success"] and not info["collided"] and not info["escaped"]
    assert 0.5 < info["delta_v"] < 3.0


def test_a_departure_far_from_the_plan_fails_more_often(controller):
    """The departure angle matters: the law is not a capture whatever its timing."""
    seeds = range(10000, 10012)
    planned = reference.fly(controller, seeds)["is_success"].mean()
    off = reference.fly(lambda obs: controller.act(obs, controller.departure_angle + np.pi), seeds)
    assert planned >= 0.95 and off["is_success"].mean() < planned - 0.3


@pytest.mark.slow  # whole transfers on the reference's grid (~13 s): in make test-slow
def test_a_wider_departure_window_flies_the_same_transfer_outside_it(controller):
    """The teacher of training.imitation: 8 steps of window, a start margin of 0.04 (less than the C
    its 8 steps of thrust remove): episodes that start outside the window thrust at the same steps."""
    wide = classical_controller(gym.make(ID), window_steps=8, start_margin=0.04)
    assert wide.window == pytest.approx(8 * controller.window)
    assert wide.departed_below == pytest.approx(controller.departed_below - 0.039)
    seeds = range(10000, 10012)
    assert reference.fly(wide, seeds)["is_success"].mean() >= 0.9


def test_the_neck_rung_starts_below_c_l1_and_is_captured():
    kwargs = reference.LADDER["neck"]
    env = gym.make(ID, **kwargs)
    obs, _ = env.reset(seed=3)
    assert obs[6] == pytest.approx(-kwargs["neck_start"], abs=1e-6)
    assert obs[0] == pytest.approx(env.unwrapped.l1[0], abs=1e-6)
    result = reference.fly(classical_controller(env), range(20), **kwargs)
    assert result["is_success"].mean() >= 0.9


def test_the_default_start_is_the_earth_orbit():
    default, explicit = gym.make(ID), gym.make(ID, neck_start=0.0)
    assert np.array_equal(default.reset(seed=5)[0], explicit.reset(seed=5)[0])
    radius = np.linalg.norm(
        default.unwrapped.system.to_synodic(default.unwrapped.state)[:3]
        - [-default.unwrapped.mu, 0, 0]
    )
    assert radius == pytest.approx(0.25, rel=1e-12)


def test_widest_arc():
    arc = reference.widest_arc
    assert arc(np.array([1, 1, 0, 1, 1, 1, 0], bool)) == (3, 3)
    assert arc(np.array([1, 0, 0, 1, 1], bool)) == (3, 3)  # through index 0
    assert arc(np.zeros(4, bool))[1] == 0 and arc(np.ones(4, bool)) == (0, 4)


def test_delta_v_in_km_s_and_the_yardsticks():
    kepler, transfer = gym.make("mech_envs/KeplerTransfer-v0"), gym.make(ID)
    assert delta_v_km_s(kepler, 1.0) == pytest.approx(4.7405, abs=1e-4)  # 1 AU/yr
    assert delta_v_km_s(transfer, 1.0) == pytest.approx(1.0232, abs=1e-4)  # n · 384,400 km
    figures = reference.kepler_reference_km_s(kepler)
    # Earth (29.78 km/s) to a circle at Mars's 1.524 AU (24.12 km/s); the env's Hohmann-type 5.50
    assert figures["edelbaum"] == pytest.approx(29.785 - 24.128, abs=0.01)
    assert figures["hohmann"] == pytest.approx(5.50, abs=0.01)
    assert reference.edelbaum_delta_v(1.0, 1.0, 1.0, plane_change=np.pi / 3) == pytest.approx(
        np.sqrt(2 - 2 * np.cos(np.pi**2 / 6))  # cos(π Δi / 2), Δi in rad
    )
    yardsticks = reference.transfer_reference_km_s(transfer)
    assert 0.5 < yardsticks["hohmann"] < yardsticks["edelbaum"] < 1.5
    assert reference.SMART1["delta_v_km_s"] == pytest.approx(2.82, abs=0.01)
    station = gym.make("mech_envs/ThreeBodyStationKeeping-v0")
    # 0.01 velocity units over 400 steps of 0.05 (87 days): 10.2 m/s in 0.238 yr
    assert reference.per_year_m_s(station, 0.01, 400) == pytest.approx(
        10.2316 / (20 * 4.34837 / 365.25), rel=1e-3
    )


@pytest.mark.slow
def test_the_reference_captures_90_percent_of_100_seeds(controller):
    result = reference.fly(controller, range(10000, 10100))
    assert result["is_success"].mean() >= 0.9


def test_a_task_no_departure_captures_in_warns_and_departs_at_zero():
    env = gym.make(ID, max_thrust=0.0, max_episode_steps=200)
    with pytest.warns(UserWarning, match="no departure angle"):
        controller = classical_controller(env)
    assert controller.departure_angle == 0.0
