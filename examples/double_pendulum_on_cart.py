"""A double pendulum on a cart — a system nobody ships — from T and V, registered and trained.

A cart (mass M) on a track carries two point masses on massless rods (lengths l1, l2), angles from
upright; the force on the cart is the only control.  The task: keep both links up (|angles| < 0.3
rad) and the cart on its track (|x| < 3), the alive reward (+1 a step, less the weighted error).

    python examples/double_pendulum_on_cart.py --timesteps 100000
    python -m training.train --env examples/DoublePendulumOnCart-v0 --gym-packages examples.double_pendulum_on_cart
"""

import argparse

import sympy as sp

from mech_envs.lagrangian import LagrangianModel, register

ENV_ID = "examples/DoublePendulumOnCart-v0"
t = sp.symbols("t")
M, m1, m2, l1, l2, g = sp.symbols("M m1 m2 l1 l2 g", positive=True)
x, phi1, phi2 = sp.Function("x")(t), sp.Function("phi1")(t), sp.Function("phi2")(t)
PARAMETERS = {M: 1.0, m1: 0.5, m2: 0.5, l1: 0.6, l2: 0.6, g: 9.81}


def model() -> LagrangianModel:
    p1 = (x + l1 * sp.sin(phi1), l1 * sp.cos(phi1))
    p2 = (p1[0] + l2 * sp.sin(phi2), p1[1] + l2 * sp.cos(phi2))
    speed2 = lambda p: p[0].diff(t) ** 2 + p[1].diff(t) ** 2  # noqa: E731
    T = M * x.diff(t) ** 2 / 2 + m1 * speed2(p1) / 2 + m2 * speed2(p2) / 2
    V = m1 * g * p1[1] + m2 * g * p2[1]
    return LagrangianModel(T=T, V=V, coordinates=[x, phi1, phi2], time=t)


def register_env() -> None:
    register(
        ENV_ID,
        model(),
        max_episode_steps=500,
        parameters=PARAMETERS,
        actuated=[x],
        max_force=20.0,
        angular=[phi1, phi2],
        zero_direction={phi1: "up", phi2: "up"},
        reward="alive",
        tolerance=1.0,
        state_cost=[0.1, 1.0, 1.0, 0.01, 0.01, 0.01],
        action_cost=0.001,
        bounds={x: (-3.0, 3.0)},
        terminate=sp.Or(sp.Abs(phi1) > 0.3, sp.Abs(phi2) > 0.3),
        initial_noise=[0.1, 0.05, 0.05, 0.05, 0.05, 0.05],
        velocity_scale=2.0,
        dt=0.02,
        substeps=2,
        success_tolerance=[3.0, 0.3, 0.3, 100.0, 100.0, 100.0],
    )


register_env()

if __name__ == "__main__":
    from examples.train_user_env import train_and_compare

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000)
    train_and_compare(ENV_ID, parser.parse_args().timesteps)
