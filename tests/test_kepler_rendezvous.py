"""KeplerRendezvous-v0: the rocket's equations against SciPy's DOP853 and the closed forms (the
two-body invariants at zero thrust, the mass flow's linear law and the reward's sum), the units
against Zavoli & Federici's data, the stored reference solution, and the classical tracking
controller's claims."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs.controllers import classical_controller
from mech_envs.envs.kepler_rendezvous import KeplerRendezvousEnv
from mech_envs.systems import rendezvous_reference as reference
from mech_envs.systems import rendezvous_solution as solution
from mech_envs.systems.low_thrust import (
    TIME_UNIT_DAYS,
    VELOCITY_UNIT_KM_S,
    exhaust_speed_unit,
    thrust_unit,
)

ENV = "mech_envs/KeplerRendezvous-v0"
EPISODES = 50
#: Earth_Mars.dat's first two rows (t, m): the thrust is on at full throttle from the start
DATA_T1, DATA_M1 = 0.01499948, 0.99807940


def test_units_are_zavoli_and_federicis():
    """0.5 N on 1000 kg and 2000 s in AU, μ_sun = 1, yr/2π: the mass flow ``T / c`` is the one
    Zavoli & Federici's data show on its first segment, and 5.99979199 time units are 348.79 d."""
    thrust, c = thrust_unit(0.5, 1000.0), exhaust_speed_unit(2000.0)
    assert thrust == pytest.approx(0.5 / 1000.0 / (1.32712440018e20 / 1.496e11**2), rel=1e-12)
    assert c == pytest.approx(2000.0 * 9.80665 / 1000.0 / VELOCITY_UNIT_KM_S, rel=1e-12)
    assert VELOCITY_UNIT_KM_S == pytest.approx(29.7845, abs=1e-4)
    assert thrust / c == pytest.approx((1.0 - DATA_M1) / DATA_T1, rel=1e-6)
    assert reference.TIME_OF_FLIGHT * TIME_UNIT_DAYS == pytest.approx(348.79, abs=1e-6)
    assert TIME_UNIT_DAYS == pytest.approx(365.25 / (2 * np.pi), rel=1e-4)  # a year / 2π


def rocket(t, s, force, c):
    """Kepler's problem with a rocket, written here again: r'' = -r/|r|³ + T/m, m' = -|T|/c."""
    r, v, m = s[:3], s[3:6], s[6]
    return np.concatenate(
        [v, -r / np.linalg.norm(r) ** 3 + force / m, [-np.linalg.norm(force) / c]]
    )


def test_steps_match_dop853():
    """Random thrust, 40 segments: the env's state after each step is SciPy's DOP853 solution of the
    same equations (rtol 1e-12) to 1e-8 (RK4 with 10 substeps a segment; measured: 1.1e-9)."""
    env = gym.make(ENV, launch_error=(0.0, 0.0))
    env.reset(seed=0)
    task = env.unwrapped
    rng = np.random.default_rng(5)
    state = task.state.copy()
    for _ in range(task.segments):
        action = rng.uniform(-1, 1, 3)
        env.step(action)
        force = task.max_thrust * action / max(1.0, np.linalg.norm(action))
        state = solve_ivp(
            rocket,
            (0.0, task.dt),
            state,
            args=(force, task.exhaust_speed),
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
        ).y[:, -1]
        np.testing.assert_allclose(task.state, state, rtol=0, atol=1e-8)


def test_zero_thrust_keeps_the_two_body_invariants_and_the_mass():
    """Coasting the 348.79 days: the energy and angular momentum (info) drift below 5e-10 (measured
    1.2e-10 and 6.4e-11), by RK4's fourth order less with twice the substeps (3.5e-12: the
    truncation error per step falls as h⁵), and the mass stays."""
    drifts = []
    for substeps in (10, 20):
        env = gym.make(ENV, substeps=substeps)
        env.reset(seed=1)
        for _ in range(40):
            _, _, terminated, truncated, info = env.step(np.zeros(3))
        assert terminated and info["arrived"] and not info["is_success"]
        assert info["energy_drift"] < 5e-10 and info["angular_momentum_drift"] < 5e-10
        assert info["mass_kg"] == 1000.0
        drifts.append(info["energy_drift"])
    assert drifts[0] / drifts[1] > 16.0


def test_mass_flow_at_full_throttle_is_linear_and_the_fuel_terms_sum_to_the_final_mass():
    """``m' = -T_max / c`` is constant at full throttle (RK4 integrates it exactly): after k segments
    ``m = m0 (1 - k dt T / c)``; the fuel terms sum to ``m_f / m0 - 1`` at every step."""
    env = gym.make(ENV)
    _, info = env.reset(seed=2)
    task = env.unwrapped
    assert info["mass_kg"] == 1000.0
    fuel = 0.0
    rng = np.random.default_rng(0)
    for k in range(1, 21):
        direction = rng.normal(size=3)
        _, _, _, _, info = env.step(2.0 * direction / np.linalg.norm(direction))  # capped at 1
        fuel += info["reward_fuel"]
        expected = 1.0 - k * task.dt * task.max_thrust / task.exhaust_speed
        assert info["mass_kg"] == pytest.approx(1000.0 * expected, rel=1e-12)
        assert fuel == pytest.approx(info["mass_kg"] / 1000.0 - 1.0, abs=1e-12)


def test_far_from_the_sun_the_rocket_obeys_tsiolkovsky():
    """With gravity negligible (μ = 1e-30) and the thrust held along x, the speed gained is
    ``c ln(m0 / m)`` (Tsiolkovsky) and the mass ``m0 - |T| t / c``, both to 1e-12 (RK4 with
    1000 steps; with 200 the speed is off by 1.3e-11, RK4's h⁴)."""
    from mech_envs.systems.low_thrust import RocketTwoBody

    c = exhaust_speed_unit(2000.0)
    system = RocketTwoBody(mu=1e-30, exhaust_speed=c)
    thrust = thrust_unit(0.5, 1000.0)
    state = np.array([1.0, 0.0, 0.0, 0.0, 0.3, 0.0, 1.0])
    for duration in (0.5, 2.0, 5.0):
        out = system.integrate_reference(state, np.array([thrust, 0.0, 0.0]), duration, 1000)
        assert out[6] == pytest.approx(1.0 - thrust * duration / c, rel=1e-12)
        assert out[3] == pytest.approx(c * np.log(1.0 / out[6]), rel=1e-12)
        assert out[4] == pytest.approx(0.3, abs=1e-12)


def fly(env, actions):
    env.reset(seed=0)
    total = 0.0
    for action in actions:
        _, reward, terminated, truncated, info = env.step(np.asarray(action))
        total += reward
    return total, terminated, info


def test_the_stored_solution_is_feasible_and_beats_the_published_optimum():
    """The stored 40-segment optimum, flown open loop from the exact start, arrives within 1e-6 of
    Mars's state (relative) with FLOWN_FINAL_MASS_KG (603.45 kg): 0.58 % above Zavoli & Federici's
    599.97 kg optimum, which these equations therefore do not make optimal (module docstring of
    mech_envs.systems.rendezvous_reference); the return is the final mass fraction less one."""
    env = gym.make(ENV, launch_error=(0.0, 0.0))
    total, terminated, info = fly(env, solution.CONTROLS)
    assert terminated and info["is_success"]
    assert info["position_error"] < 1e-6 and info["velocity_error"] < 1e-6
    assert info["mass_kg"] == pytest.approx(solution.FLOWN_FINAL_MASS_KG, abs=1e-6)
    assert total == pytest.approx(info["mass_kg"] / 1000.0 - 1.0, abs=1e-12)
    assert info["mass_kg"] >= 597.0
    ratio = info["mass_kg"] / reference.PUBLISHED_OPTIMUM_KG
    assert 1.0 < ratio < 1.007
    assert solution.FINE_FINAL_MASS_KG > solution.FINAL_MASS_KG  # finer segments, more mass


@pytest.mark.parametrize("thrust", sorted(solution.FAMILY))
def test_the_stored_family_is_feasible(thrust):
    """Each stored optimum at another thrust bound flies to its target within 1e-6 with its mass."""
    mass, controls, _ = solution.FAMILY[thrust]
    env = gym.make(ENV, launch_error=(0.0, 0.0), max_thrust_n=thrust)
    _, _, info = fly(env, controls)
    assert info["position_error"] < 1e-6 and info["velocity_error"] < 1e-6
    assert info["mass_kg"] == pytest.approx(mass, abs=0.01)


def run_controller(env_id, seeds, **kwargs):
    env = gym.make(env_id, **kwargs)
    controller = classical_controller(env)
    outcomes = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        terminated = truncated = False
        while not (terminated or truncated):
            action, _ = controller.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
        outcomes.append((info["is_success"], info["mass_kg"]))
    return np.array(outcomes, dtype=float)


def test_the_tracking_controller_succeeds_with_at_least_597_kg():
    """Seeds 0-49 (launch errors up to 1496 km and 3 m/s a component): every episode arrives within
    tolerance (measured: 50/50, 603.16-603.46 kg)."""
    outcomes = run_controller(ENV, range(EPISODES))
    assert outcomes[:, 0].mean() >= 0.9
    assert outcomes[:, 1].min() >= 597.0


def test_the_tracking_controller_serves_the_randomized_rung():
    """The Randomized rung draws the thrust bound (±5 %): the controller tracks the stored optimum
    for the episode's bound (measured on seeds 0-19: 20/20)."""
    outcomes = run_controller("mech_envs/KeplerRendezvous-Randomized-v0", range(20))
    assert outcomes[:, 0].mean() >= 0.9


def test_mass_kg_is_reported_at_every_step_of_the_vector_env():
    envs = gym.make_vec(ENV, num_envs=3)
    _, infos = envs.reset(seed=0)
    np.testing.assert_array_equal(infos["mass_kg"], 1000.0)
    _, _, _, _, infos = envs.step(np.ones((3, 3)))
    assert np.all(infos["mass_kg"] < 1000.0)


def test_the_controller_refuses_another_number_of_segments():
    with pytest.raises(ValueError, match="segments"):
        classical_controller(KeplerRendezvousEnv(segments=80, dt=reference.TIME_OF_FLIGHT / 80))


@pytest.mark.slow
def test_solving_again_reproduces_the_stored_optimum():
    """CasADi + IPOPT from the interpolated guess (~3 s): the stored 40-segment final mass to 1e-4 kg."""
    pytest.importorskip("casadi")
    solved = reference.solve(40, 10)
    assert solved["status"] == "solved" and solved["defect"] < 1e-6
    assert solved["final_mass_kg"] == pytest.approx(solution.FINAL_MASS_KG, abs=1e-4)
