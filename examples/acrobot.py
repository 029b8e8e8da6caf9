"""Gymnasium's Acrobot, re-derived from T and V and registered as a compiled env.

Two links hang from a pivot (θ1 from hanging, θ2 relative to link 1); each link has mass m, length
1, its centre of mass at 0.5 and a moment of inertia I = 1 about it (Gymnasium's values); a torque
acts at the second joint.  These T and V give Gymnasium's Acrobot-v1 ``_dsdt`` (its "book"
dynamics; tests/test_user_systems.py compares them).  The task: raise the tip above the bar
(Acrobot's goal, which terminates), with continuous torque in [-1, 1] N·m and the alive reward
counted down: each step costs until the tip is up.

    python examples/acrobot.py --timesteps 50000
    python -m training.train --env examples/AcrobotFromTV-v0 --gym-packages examples.acrobot
"""

import argparse

import sympy as sp

from mech_envs.lagrangian import LagrangianModel, register

ENV_ID = "examples/AcrobotFromTV-v0"
t = sp.symbols("t")
m1, m2, l1, lc1, lc2, I1, I2, g = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2 g", positive=True)
theta1, theta2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
PARAMETERS = {m1: 1.0, m2: 1.0, l1: 1.0, lc1: 0.5, lc2: 0.5, I1: 1.0, I2: 1.0, g: 9.8}


def tip_height():
    return -l1 * sp.cos(theta1) - sp.cos(theta1 + theta2)  # link 2 has length 1


def model() -> LagrangianModel:
    c1 = (lc1 * sp.sin(theta1), -lc1 * sp.cos(theta1))
    joint = (l1 * sp.sin(theta1), -l1 * sp.cos(theta1))
    c2 = (joint[0] + lc2 * sp.sin(theta1 + theta2), joint[1] - lc2 * sp.cos(theta1 + theta2))
    speed2 = lambda p: p[0].diff(t) ** 2 + p[1].diff(t) ** 2  # noqa: E731
    T = (
        m1 * speed2(c1) / 2
        + I1 * theta1.diff(t) ** 2 / 2
        + m2 * speed2(c2) / 2
        + I2 * (theta1 + theta2).diff(t) ** 2 / 2
    )
    V = m1 * g * c1[1] + m2 * g * c2[1]
    return LagrangianModel(T=T, V=V, coordinates=[theta1, theta2], time=t)


def register_env() -> None:
    register(
        ENV_ID,
        model(),
        max_episode_steps=500,
        parameters=PARAMETERS,
        actuated=[theta2],
        max_force=1.0,
        angular=[theta1, theta2],
        target=[float(sp.pi), 0.0, 0.0, 0.0],
        initial_state=[0.0, 0.0, 0.0, 0.0],
        state_cost=[1.0, 1.0, 0.0, 0.0],
        reward="quadratic",
        action_cost=0.0,
        terminate=tip_height().subs(l1, PARAMETERS[l1]) > 1.0,
        initial_noise=0.1,
        velocity_scale=4 * float(sp.pi),
        dt=0.2,
        substeps=4,
        success_tolerance=[3.2, 3.2, 100.0, 100.0],
    )


register_env()

if __name__ == "__main__":
    from examples.train_user_env import train_and_compare

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=50_000)
    train_and_compare(ENV_ID, parser.parse_args().timesteps)
