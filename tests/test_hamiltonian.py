"""HamiltonianModel, velocity-dependent potentials and Rayleigh's dissipation function against
Newton's second law, written out here in Cartesian components and integrated by SciPy DOP853: a
charged spherical pendulum in a uniform magnetic field (the Lorentz force) and a damped elastic
pendulum (the spring and dashpot forces).  Then the invariants that follow (Goldstein §1.5, §2.6,
§8.1-8.2): the energy is conserved without friction and falls at the rate 2F with it, and the
momentum of a cyclic coordinate no force acts on is conserved."""

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
import sympy as sp
from gymnasium.utils.env_checker import check_env as gym_check_env
from scipy.integrate import solve_ivp
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from examples import charged_pendulum as charged
from examples import spring_pendulum as spring
from mech_envs import codegen, fast
from mech_envs.envs.lagrangian_env import LagrangianEnv
from mech_envs.lagrangian import HamiltonianModel, LagrangianModel, register

DOP853 = dict(method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
TIMES = np.linspace(0.0, 4.0, 9)


# ----- Newton, by hand -------------------------------------------------------------------------
def newton_charged(_, y, m, l, g, e, B):
    """``m r'' = -m g ẑ + e v × B ẑ + λ r``, λ keeping |r| = l: ``r·r'' = -|v|²``."""
    r, v = y[:3], y[3:]
    force = np.array([0.0, 0.0, -m * g]) + e * np.cross(v, [0.0, 0.0, B])
    tension = -(m * v @ v + r @ force) / l**2
    return np.concatenate([v, (force + tension * r) / m])


def newton_spring(_, y, m, k, l0, g, c):
    """``m a = -m g ŷ - k (|r| - l0) r̂ - c (v·r̂) r̂`` in the plane (y up)."""
    r, v = y[:2], y[2:]
    length = np.hypot(*r)
    unit = r / length
    force = np.array([0.0, -m * g]) - (k * (length - l0) + c * (v @ unit)) * unit
    return np.concatenate([v, force / m])


def sphere(theta, phi, l):
    """The bob of a pendulum of length l at (θ from the downward vertical, φ)."""
    return l * np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)])


CHARGED = {"m": 1.3, "l": 0.9, "g": 9.81, "e": 0.8, "B": 2.5}
SPRING = {"m": 0.7, "k": 30.0, "l0": 1.0, "g": 9.81, "c": 0.4}


def rates_of(system):
    """The uncontrolled ``x' = f(x)`` of a numpy system, as SciPy takes it."""
    return lambda _, x: system.derivative(x, np.zeros(0))


def by_symbol(model, values):
    return {model.parameters_by_name()[name]: value for name, value in values.items()}


@pytest.fixture(scope="module")
def charged_models():
    return charged.model(), charged.hamiltonian_model()


@pytest.fixture(scope="module")
def spring_models():
    return spring.model(), spring.lagrangian_model()


def test_a_charged_spherical_pendulum_follows_newton_and_lorentz(charged_models):
    """Both models (T, V and U = -e v·A; H = |p - e A|²/2m + V) against Newton's bob, 4 s."""
    lagrangian, hamiltonian = charged_models
    m, l, e, B = (CHARGED[k] for k in "mleB")
    theta, phi, theta_dot, phi_dot = 0.8, 0.3, 0.4, 1.5
    r0 = sphere(theta, phi, l)
    # v = ∂r/∂θ θ' + ∂r/∂φ φ'
    v0 = l * theta_dot * np.array(
        [np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)]
    ) + l * phi_dot * np.sin(theta) * np.array([-np.sin(phi), np.cos(phi), 0.0])
    reference = solve_ivp(
        newton_charged, (0, 4), np.r_[r0, v0], args=tuple(CHARGED.values()), **DOP853
    )
    expected = reference.sol(TIMES)[:3]
    rho2 = (l * np.sin(theta)) ** 2
    starts = {
        "lagrangian": np.array([theta, phi, theta_dot, phi_dot]),
        # the canonical momenta: p_φ = m ρ² φ' + e A_φ ρ, A_φ = B ρ / 2 (not the mechanical m ρ² φ')
        "hamiltonian": np.array(
            [theta, phi, m * l**2 * theta_dot, m * rho2 * phi_dot + e * B * rho2 / 2]
        ),
    }
    for (form, x0), model in zip(starts.items(), charged_models):
        system = model.to_system(by_symbol(model, CHARGED), actuated=[])
        assert system.form == form
        ours = solve_ivp(rates_of(system), (0, 4), x0, **DOP853)
        angles = ours.sol(TIMES)
        bob = np.stack([sphere(a, b, l) for a, b in angles[:2].T], axis=1)
        np.testing.assert_allclose(bob, expected, rtol=0, atol=1e-10, err_msg=form)
    # the Legendre transform of T - V - U is the minimal-coupling H, and p_φ is canonical
    assert (
        sp.simplify(
            lagrangian.hamiltonian.subs(
                {lagrangian.momenta[q]: hamiltonian.momenta[q] for q in lagrangian.coordinates}
            )
            - hamiltonian.hamiltonian
        )
        == 0
    )
    p_phi = lagrangian.conserved_momenta[charged.phi]
    s = sp.sin(charged.theta) ** 2
    expected_p = (
        charged.m * charged.l**2 * s * charged.phi.diff(charged.t)
        + charged.e * charged.B * charged.l**2 * s / 2
    )
    assert sp.simplify(p_phi - expected_p) == 0


@pytest.mark.parametrize("c", [0.0, SPRING["c"]], ids=["undamped", "damped"])
def test_an_elastic_pendulum_follows_newton_with_the_spring_force(spring_models, c):
    """Both models (H with F = ½ c r'²; T, V with the same F) against Newton's bob, 4 s."""
    values = SPRING | {"c": c}
    m = values["m"]
    r, theta, r_dot, theta_dot = 1.3, 0.7, -0.5, 1.2
    y0 = [r * np.sin(theta), -r * np.cos(theta)]
    v0 = [
        r_dot * np.sin(theta) + r * theta_dot * np.cos(theta),
        -r_dot * np.cos(theta) + r * theta_dot * np.sin(theta),
    ]
    reference = solve_ivp(
        newton_spring, (0, 4), np.r_[y0, v0], args=tuple(values.values()), **DOP853
    )
    expected = reference.sol(TIMES)[:2]
    starts = [
        np.array([r, theta, m * r_dot, m * r**2 * theta_dot]),  # (r, θ, p_r, p_θ)
        np.array([r, theta, r_dot, theta_dot]),
    ]
    for x0, model in zip(starts, spring_models):
        system = model.to_system(by_symbol(model, values), actuated=[])
        ours = solve_ivp(rates_of(system), (0, 4), x0, **DOP853).sol(TIMES)
        bob = np.stack([ours[0] * np.sin(ours[1]), -ours[0] * np.cos(ours[1])])
        np.testing.assert_allclose(bob, expected, rtol=0, atol=1e-10, err_msg=type(model).__name__)


def test_energy_is_conserved_without_friction_and_falls_at_2F_with_it(
    spring_models, charged_models
):
    """``dE/dt = -2F`` (Euler's theorem on the quadratic F, Goldstein §1.5): E(t) + ∫2F dt = E(0)
    along DOP853, the integral taken beside the state; with c = 0 E itself is held.  The magnetic
    force does no work: the charged pendulum's T + V is conserved too."""
    hamiltonian = spring_models[0]
    m = SPRING["m"]
    x0 = np.array([1.3, 0.7, -0.35, 1.42])
    for c in (0.0, SPRING["c"]):
        system = hamiltonian.to_system(by_symbol(hamiltonian, SPRING | {"c": c}), actuated=[])

        def augmented(_, y, system=system, c=c):
            two_f = c * (y[2] / m) ** 2  # 2F = c r'², r' = p_r / m
            return np.r_[system.derivative(y[:4], np.zeros(0)), two_f]

        run = solve_ivp(augmented, (0, 8), np.r_[x0, 0.0], **DOP853)
        energy = system.energy(run.y[:4].T)
        np.testing.assert_allclose(energy + run.y[4], energy[0], rtol=0, atol=1e-10)
        if c:
            assert energy[0] - energy[-1] > 0.5  # and the loss is real
    lagrangian = charged_models[0]
    system = lagrangian.to_system(by_symbol(lagrangian, CHARGED), actuated=[])
    run = solve_ivp(
        lambda _, x: system.derivative(x, np.zeros(0)), (0, 8), [0.8, 0.3, 0.4, 1.5], **DOP853
    )
    m, l, g = CHARGED["m"], CHARGED["l"], CHARGED["g"]
    th, _, th_d, ph_d = run.y
    by_hand = m * l**2 * (th_d**2 + np.sin(th) ** 2 * ph_d**2) / 2 - m * g * l * np.cos(th)
    np.testing.assert_allclose(system.energy(run.y.T), by_hand, rtol=1e-12)
    np.testing.assert_allclose(by_hand, by_hand[0], rtol=0, atol=1e-10)


def test_a_cyclic_momentum_is_conserved_where_no_force_acts_on_it(charged_models):
    """φ is cyclic in L = T - V - U and in H: its canonical momentum is conserved (the mechanical
    one is not: the Lorentz force has a φ component), in the models and in the envs when the
    torque acts on θ alone; a torque or friction on φ leaves it out of the invariants."""
    lagrangian, hamiltonian = charged_models
    m, l, e, B = (CHARGED[k] for k in "mleB")
    for model in charged_models:
        assert model.cyclic_coordinates == [charged.phi]
    system = lagrangian.to_system(by_symbol(lagrangian, CHARGED), actuated=[])
    run = solve_ivp(
        lambda _, x: system.derivative(x, np.zeros(0)), (0, 8), [0.8, 0.3, 0.4, 1.5], **DOP853
    )
    rho2 = (l * np.sin(run.y[0])) ** 2
    canonical, mechanical = m * rho2 * run.y[3] + e * B * rho2 / 2, m * rho2 * run.y[3]
    np.testing.assert_allclose(system.invariants(run.y.T)["p_phi"], canonical, rtol=1e-12)
    np.testing.assert_allclose(canonical, canonical[0], rtol=1e-10)
    assert np.ptp(mechanical) > 0.1
    # the envs, torque on θ: RK4 holds the Hamiltonian form's p_φ (a state component whose rate is
    # 0) to rounding; the Lagrangian form's, a function of (θ, φ'), to the step's error
    drifts = {}
    for model in charged_models:
        env = LagrangianEnv(
            model,
            parameters=by_symbol(model, CHARGED),
            actuated=[charged.theta],
            max_force=5.0,
            initial_state=[0.8, 0.0, 0.4, 1.5] if model is lagrangian else [0.8, 0.0, 0.4, 2.0],
            initial_noise=0.0,
            bounds={charged.theta: (0.05, 3.0)},
            max_episode_steps=100,
        )
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(100):
            info = env.step(rng.uniform(-1, 1, 1))[4]
        drifts[type(model).__name__] = info["p_phi_drift"]
    assert drifts["HamiltonianModel"] < 1e-13 and drifts["LagrangianModel"] < 1e-6, drifts
    for model in charged_models:
        assert model.conserved_under([charged.phi]) == []
    t, theta, phi = charged.t, charged.theta, charged.phi
    c = sp.Symbol("c", positive=True)
    dragged = HamiltonianModel(
        hamiltonian.H,
        [theta, phi],
        list(hamiltonian.momenta.values()),
        t,
        F=c * phi.diff(t) ** 2 / 2,
    )
    assert dragged.cyclic_coordinates == [phi] and dragged.conserved_momenta == {}
    assert dragged.dissipated == [phi]


# ----- the envs: both drivers, the contract ------------------------------------------------------------
def rollout(env_id, steps=40, num_envs=3, seed=5):
    venv = gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point")
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, num_envs, 1))
    obs, _ = venv.reset(seed=seed)
    out = [(obs, venv.unwrapped.episodes.states.copy(), None)]
    for a in actions:
        obs, reward, terminated, truncated, info = venv.step(a)
        out.append((obs, venv.unwrapped.episodes.states.copy(), reward))
    return out


SPRING_FROM_TV = "tests/SpringPendulumFromTV-v0"


def spring_from_t_and_v() -> dict:
    """The spring pendulum's task over its LagrangianModel (T, V and F): state (r, θ, r', θ')."""
    return spring.arguments() | {"model": spring.lagrangian_model()}


register(SPRING_FROM_TV, f"{__name__}:spring_from_t_and_v", max_episode_steps=200)


@pytest.mark.parametrize("env_id", [charged.ENV_ID, spring.ENV_ID, SPRING_FROM_TV])
def test_the_compiled_driver_is_the_reference(env_id, monkeypatch):
    """The example ids (a LagrangianModel with U; a HamiltonianModel with F; a LagrangianModel
    with F) on the compiled driver and on the numpy reference driver (MECH_ENVS_FAST=0): states
    and rewards to 1e-12."""
    compiled = rollout(env_id)
    if fast.ENABLED and fast.numba is not None:
        env = gym.make(env_id)
        env.reset(seed=0)
        assert hasattr(env.unwrapped._compiled.step, "py_func")
    monkeypatch.setattr(fast, "ENABLED", False)
    reference = rollout(env_id)
    for c, r in zip(compiled, reference):
        np.testing.assert_allclose(c[1], r[1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c[0], r[0], rtol=1e-6, atol=1e-6)
        if c[2] is not None:
            np.testing.assert_allclose(c[2], r[2], rtol=1e-12, atol=1e-12)


def test_the_generated_hamilton_equations_are_the_lambdified_ones(spring_models):
    """Two paths from one HamiltonianModel: the printed formulas (friction and the torque on p_θ
    included) and sympy's lambdify of Hamilton's equations."""
    model = spring_models[0]
    module = model.generated(actuated=[spring.theta])
    values = by_symbol(model, SPRING)
    system = model.to_system(values, actuated=[spring.theta])
    assert system.state_labels == ("r", "theta", "p_r", "p_theta")
    assert system.control_labels == ("Q_theta",)
    p = np.array([values[model.parameters_by_name()[n]] for n in model.parameter_names()])
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(0.5, 2, 20), rng.normal(size=(20, 3))])
    controls = rng.normal(size=(20, 1))
    dx = np.empty((4, 20))
    module.rates(np.vstack([states.T, np.zeros(20)]), controls.T, p, dx)
    np.testing.assert_allclose(dx.T, system.derivative(states, controls), rtol=1e-12, atol=1e-12)
    # the torque enters p_θ' and nothing else
    zero = system.derivative(states, np.zeros((20, 1)))
    np.testing.assert_allclose(
        system.derivative(states, controls) - zero, np.c_[np.zeros((20, 3)), controls], atol=1e-12
    )


def test_a_hamiltonian_id_passes_the_env_contract():
    """Both checkers, seeding, pickling and a JSON spec (registered by reference), state (q, p)."""
    import pickle

    env = gym.make(spring.ENV_ID)
    assert (
        json.loads(gym.spec(spring.ENV_ID).to_json())["kwargs"]["model"]
        == "examples.spring_pendulum:arguments"
    )
    assert env.unwrapped.layout.state._fields == ("r", "theta", "p_r", "p_theta")
    assert env.unwrapped.layout.observation._fields == (
        "r",
        "cos_theta",
        "sin_theta",
        "p_r",
        "p_theta",
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(spring.ENV_ID).unwrapped, warn=True)
    first = gym.make(spring.ENV_ID)
    a, _ = first.reset(seed=3)
    b, _ = gym.make(spring.ENV_ID).reset(seed=3)
    np.testing.assert_array_equal(a, b)
    first.step(np.array([0.3], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(first.unwrapped))
    step = np.array([-0.4], dtype=np.float32)
    np.testing.assert_array_equal(clone.step(step)[0], first.unwrapped.step(step)[0])
    frame = gym.make(spring.ENV_ID, render_mode="rgb_array")
    frame.reset(seed=0)
    assert frame.render().dtype == np.uint8


# ----- bad models: one line, naming the cause -----------------------------------------------------------
t = sp.symbols("t")
x, y = sp.Function("x")(t), sp.Function("y")(t)
px, py = sp.Function("p_x")(t), sp.Function("p_y")(t)
mass = sp.Symbol("m", positive=True)


def refusal(error, make) -> str:
    with pytest.raises(error) as refused:
        make()
    message = str(refused.value)
    assert "\n" not in message, message
    return message


@pytest.mark.parametrize(
    "make, error, expected",
    [
        (lambda: HamiltonianModel("p_x**2/2", [x], [px], t), TypeError, "not a string"),
        (
            lambda: HamiltonianModel(px**2 / 2 + x**2, [x, y], [px, py], t),
            ValueError,
            "H is not a function of the momenta p_y(t)",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x, y], [px], t),
            ValueError,
            "one momentum per coordinate",
        ),
        (
            lambda: HamiltonianModel(x**2 / 2, [x], [x], t),
            ValueError,
            "both a coordinate and a momentum",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2 + x.diff(t), [x], [px], t),
            ValueError,
            "not of velocities",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2 + y, [x], [px], t),
            ValueError,
            "neither coordinates nor momenta",
        ),
        (
            lambda: HamiltonianModel(-(px**2) / (2 * mass), [x], [px], t),
            ValueError,
            "∂²H/∂p_x² = -1/m is never positive",
        ),
        (
            lambda: HamiltonianModel((px + py) ** 2 / 2, [x, y], [px, py], t),
            ValueError,
            "∂²H/∂p∂p is singular everywhere",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [sp.Symbol("p")], t),
            ValueError,
            "undefined function of time",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t, F=x.diff(t)),
            ValueError,
            "(a term without a velocity or linear in one)",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t, F=x.diff(t) ** 4),
            ValueError,
            "its Hessian in q' depends on q'",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t, F=x.diff(t) ** 2 + x**2),
            ValueError,
            "F - ½ q'ᵀ (∂²F/∂q'∂q') q' = x(t)**2",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t, F=-mass * x.diff(t) ** 2),
            ValueError,
            "F must be >= 0",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t, F=px**2),
            ValueError,
            "F contains functions ['p_x(t)'] that are not coordinates",
        ),
        (
            lambda: HamiltonianModel(px**2 / 2, [x], [px], t).to_system(form="lagrangian"),
            ValueError,
            "Hamiltonian form only",
        ),
        (
            lambda: LagrangianModel(x.diff(t) ** 2 / 2, 0, [x], t, U=x.diff(t) ** 2),
            ValueError,
            "U must be at most linear in the velocities",
        ),
        (
            lambda: LagrangianModel(x.diff(t) ** 2 / 2, 0, [x], t, U=y),
            ValueError,
            "U contains functions ['y(t)']",
        ),
        (
            lambda: LagrangianModel(x.diff(t) ** 2 / 2, 0, [x], t, F=x.diff(t) * x),
            ValueError,
            "a term without a velocity or linear in one",
        ),
    ],
)
def test_bad_models_are_refused_in_one_line(make, error, expected):
    """A bad H, momenta, F or U: refused at construction, in one line naming the cause."""
    assert expected in refusal(error, make)


def test_a_negative_damping_value_and_a_bad_start_are_refused():
    """What only the values can tell: a damping coefficient < 0, a zero mass in H at the start;
    and a HamiltonianModel's ``terminate`` reads momenta, not velocities."""
    c = sp.Symbol("c")  # no assumptions: only its value can say
    model = HamiltonianModel(px**2 / (2 * mass) + x**2 / 2, [x], [px], t, F=c * x.diff(t) ** 2 / 2)
    message = refusal(ValueError, lambda: model.to_system({mass: 1.0, c: -0.5}))
    assert message.startswith("F is negative with the parameters") and "eigenvalue -0.5" in message
    model.to_system({mass: 1.0, c: 0.5})
    zero = refusal(
        ValueError,
        lambda: LagrangianEnv(
            HamiltonianModel(px**2 * sp.Symbol("w") / 2, [x], [px], t),
            parameters={sp.Symbol("w"): 0.0},
        ),
    )
    assert "∂²H/∂p∂p is singular at the start state" in zero and "the parameter w = 0 in H" in zero
    with pytest.raises(
        ValueError,
        match=r"names Derivative\(x\(t\), t\), not the model.s: its coordinates \[.x\(t\).\] and their momenta",
    ):
        model.check_terminate(sp.Abs(x.diff(t)) > 1)
    model.check_terminate(sp.Abs(px) > 1)


def test_a_squared_denominator_is_printed_as_one():
    """codegen printed ``x / y**2`` as ``x/y*y`` (= x) before its powers were parenthesised."""
    a, b = sp.symbols("a b")
    lines = codegen.straight_line([("out", a / b**2 + a**3 / (a + b) ** 3)])
    scope = {"numpy": np}
    exec("\n".join(line.strip() for line in lines), {"numpy": np, "a": 3.0, "b": 2.0}, scope)
    assert scope["out"] == pytest.approx(3.0 / 4.0 + 27.0 / 125.0, rel=1e-15)
