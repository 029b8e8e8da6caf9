"""SlidingWedge: the numpy physics against mech_envs.lagrangian's derivation, closed forms, the task."""

import gymnasium as gym
import numpy as np
import pytest
import sympy as sp

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs.controllers import classical_controller
from mech_envs.lagrangian import LagrangianModel
from mech_envs.systems.sliding_wedge import SlidingWedge


@pytest.fixture(scope="module")
def lagrangian_wedge():
    """The wedge with its horizontal position x_w(t) a driven coordinate."""
    t = sp.symbols("t")
    m, g, alpha, H = sp.symbols("m g alpha H", positive=True)
    q, x_w = sp.Function("q")(t), sp.Function("x_wedge")(t)
    x, y = x_w + q * sp.cos(alpha), H - q * sp.sin(alpha)
    model = LagrangianModel(
        T=m * (x.diff(t) ** 2 + y.diff(t) ** 2) / 2,
        V=m * g * y,
        coordinates=[q, x_w],
        time=t,
        driven=[x_w],
    )
    return model, (m, g, alpha, H), (q, x_w, t)


def test_lagrange_derives_the_module_equation(lagrangian_wedge):
    model, (m, g, alpha, H), (q, x_w, t) = lagrangian_wedge
    assert (
        sp.simplify(model.accelerations[q] - (g * sp.sin(alpha) - x_w.diff(t, 2) * sp.cos(alpha)))
        == 0
    )
    wedge = SlidingWedge(angle=0.4, incline_length=1.5, gravity=9.5, mass=1.7)
    system = model.to_system({m: 1.7, g: 9.5, alpha: 0.4, H: wedge.height}, actuated=[])
    assert system.state_labels == (
        "q",
        "x_wedge",
        "q_dot",
        "x_wedge_dot",
    ) and system.control_labels == ("x_wedge_ddot",)
    rng = np.random.default_rng(0)
    ours = rng.normal(size=(20, 4))  # (q, q_dot, x_wedge, v_wedge)
    theirs = ours[:, [0, 2, 1, 3]]
    a = rng.normal(size=(20, 1)) * 5
    np.testing.assert_allclose(
        system.derivative(theirs, a)[:, [0, 2, 1, 3]],
        wedge.derivative(ours, a),
        rtol=1e-13,
        atol=1e-13,
    )
    np.testing.assert_allclose(system.energy(theirs), wedge.energy(ours), rtol=1e-13)
    # the Jacobi integral h = ½ m q'² - ½ m v_w² + V: the wedge-frame energy less ½ m v_w², both conserved at a = 0
    h = system.invariants(theirs)["jacobi_integral"]
    np.testing.assert_allclose(
        h, wedge.wedge_frame_energy(ours) - 0.5 * 1.7 * ours[:, 3] ** 2, rtol=1e-12
    )


def test_constant_acceleration_closed_form():
    """q = q0 + q0' t + ½ (g sin α - a cos α) t²: RK4 is exact on quadratics (to rounding)."""
    wedge = SlidingWedge()
    x0 = np.array([0.5, 0.1, -1.0, 2.0])
    for a in (0.0, 3.0, -7.5):
        state = wedge.integrate(x0, np.array([a]), 1.3, 13)
        acc = 9.81 * np.sin(wedge.angle) - a * np.cos(wedge.angle)
        expected = [
            0.5 + 0.1 * 1.3 + 0.5 * acc * 1.3**2,
            0.1 + acc * 1.3,
            -1.0 + 2.0 * 1.3 + 0.5 * a * 1.3**2,
            2.0 + a * 1.3,
        ]
        np.testing.assert_allclose(state, expected, rtol=0, atol=1e-12)


def test_invariants_at_constant_wedge_velocity():
    wedge = SlidingWedge()
    x0 = np.array([0.2, 0.0, 0.0, 1.5])
    later = wedge.integrate(x0, np.zeros(1), 0.5, 50)
    assert abs(wedge.wedge_frame_energy(later) - wedge.wedge_frame_energy(x0)) < 1e-12
    # the floor-frame energy is not conserved: the moving incline's normal force does work m q'' v cos α
    assert abs(wedge.energy(later) - wedge.energy(x0)) > 1.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"angle": 0.0}, "angle"),
        ({"angle": 2.0}, "angle"),
        ({"incline_length": -1.0}, "incline_length"),
        ({"max_accel": -1.0}, "max_accel"),
        ({"gravity": float("nan")}, "gravity"),
    ],
)
def test_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("mech_envs/SlidingWedge-v0", **kwargs)


def test_zero_action_slides_off_and_pd_holds_the_target():
    env = gym.make("mech_envs/SlidingWedge-v0")
    obs, _ = env.reset(seed=0, options={"target": 1.2})
    assert obs[2] == pytest.approx(0.2)
    for steps in range(1, 201):  # noqa: B007  (read after the loop)
        obs, reward, terminated, truncated, info = env.step([0.0])
        if terminated:
            break
    assert terminated and env.unwrapped.state[0] > 2.0 and steps < 40  # slides down, off the foot
    controller = classical_controller(env)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(200):
            obs, reward, terminated, truncated, info = env.step(controller.predict(obs)[0])
            assert not terminated
        assert info["is_success"] and abs(info["position_error"]) < 1e-3
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": 5.0})


@pytest.mark.parametrize("tolerance, success", [(0.05, True), (0.02, False)])
def test_tolerance_is_the_success_window(tolerance, success):
    """A ball held at rest 0.03 L from the target: a success within 0.05 L, not within 0.02 L; the
    reward does not depend on the window."""
    env = gym.make("mech_envs/SlidingWedge-v0", tolerance=tolerance)
    length, target = 2.0, 1.0
    env.reset(seed=0, options={"target": target, "state": [target + 0.03 * length, 0, 0, 0]})
    hold = 9.81 * np.tan(np.radians(30.0)) / 10.0  # a = g tan α: q'' = 0, the ball stays
    _, _, terminated, _, info = env.step([hold])
    assert not terminated and info["is_success"] is success
    np.testing.assert_allclose(info["reward_tracking"], 0.97, atol=1e-9)
