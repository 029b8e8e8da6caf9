"""SlidingWedge-v0: hold a ball at a target point of a frictionless incline by accelerating the wedge.

The physics lives in :mod:`mech_envs.systems.sliding_wedge`; this module holds the task, written
once (:mod:`mech_envs.envs.task`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.task import Argument, TaskLayout, fields, state_fields, timing
from mech_envs.formula import formula
from mech_envs.render.lagrangian_family import draw_wedge
from mech_envs.systems import lagrangian_family_fast as kernels
from mech_envs.systems.sliding_wedge import SlidingWedge, energies, rates

X = state_fields(SlidingWedge)
A = fields("accel", name="Action")
U = fields(*SlidingWedge.control_labels, name="Control")
P = fields(
    "dt",
    "substeps",
    "max_accel",
    "action_cost",
    "tolerance",
    "incline_length",
    "height",
    "mass",
    "gravity",
    "g_sin",
    "sin",
    "cos",
    "velocity_scale",
    name="Record",
)
M = fields("target", name="Memory")
V = fields("energy", "wedge_frame_energy", name="Invariants")
T = fields("tracking", "action", name="Terms")
I = fields("position_error", "is_success", name="Info")  # noqa: E741
O = fields("position", "velocity", "target", name="Observation")


class SlidingWedgeEnv(MechEnv):
    r"""Hold a ball at a target point of a frictionless incline by accelerating the wedge under it.

    ## Description
    A ball (a point mass) on a frictionless incline of angle α, a standard example of a moving
    (rheonomic) constraint.  The wedge moves along the floor with the acceleration ``a`` the agent
    chooses.  With the ball at distance q down the incline from the wedge's top corner ``x_w``,
    ``x = x_w + q cos α`` and ``y = H - q sin α``; Lagrange's equations (derived from T and V by
    :mod:`mech_envs.lagrangian` in the tests) give

        q'' = g sin α - a cos α,        x_w'' = a

    Zero action is the wedge at constant velocity, where ``q'' = g sin α``: the ball slides
    down.  Holding it still takes ``a = g tan α`` (5.66 m/s² at 30°), so the wedge keeps speeding
    up; only q and q' matter for the task, and the picture follows the wedge.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: the wedge's acceleration ``a = action * max_accel`` (m/s²),
    positive toward the foot of the incline.

    ## Observation Space
    ``Box(-5, 5, (3,), float32)`` (clipped):

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0 | 2 (q - q*) / L | -2 | 2 |
    | 1 | q' / sqrt(g L) | -5 | 5 |
    | 2 | 2 q* / L - 1 (the target) | -1 | 1 |

    ## Rewards
    ``r = 1 - |q - q*| / L - action_cost · action²`` per step, CartPole's shape: staying on the
    incline near the target pays, leaving it ends the income.

    ## Starting State
    ``q`` uniform in ``[0.25 L, 0.75 L]`` at rest on the incline, the wedge at rest at ``x_w = 0``;
    the target ``q*`` uniform in ``[0.25 L, 0.75 L]``, drawn each episode (before the state);
    ``reset(options={"target": q*})`` sets it; ``reset(options={"state": s})`` keeps the current one.

    ## Episode End
    Terminated when the ball leaves the incline (``q < 0`` or ``q > L``) or on numerical trouble;
    truncated after 200 steps (10 s).  ``info["is_success"]``: ``|q - q*| < tolerance · L`` and
    ``|q'| < tolerance · sqrt(g L)`` at that step.

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, *Classical Mechanics* §1.3-1.4 (constraints; Lagrange's equations).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/SlidingWedge-v0")
    >>> obs, info = env.reset(seed=0, options={"target": 1.0})
    >>> obs.shape, env.action_space.shape
    ((3,), (1,))
    >>> obs, reward, terminated, truncated, info = env.step([0.0])
    >>> round(float(env.unwrapped.state[1]), 3)  # q' = g sin α · dt after one step at zero action
    0.245
    """

    arguments = (
        Argument(
            "angle",
            float(np.radians(30.0)),
            "incline angle α, rad",
            validation.within(1e-6, np.pi / 2 - 1e-6),
            "30° (0.5236)",
        ),
        Argument("incline_length", 2.0, "L, m", validation.greater_than_zero),
        Argument("gravity", 9.81, "g, m/s²", validation.at_least_zero),
        Argument(
            "max_accel",
            10.0,
            "wedge acceleration at ``|action| = 1``, m/s²",
            validation.at_least_zero,
        ),
        Argument("action_cost", 0.01, "weight of action² in the reward", validation.at_least_zero),
        *timing(0.05),
        Argument(  # after timing: positional arguments keep their places
            "tolerance",
            0.05,
            "the success window, a fraction of L: the ball within tolerance · L of the target "
            "and slower than tolerance · sqrt(g L)",
            validation.within(1e-6, 1.0),
        ),
    )
    challenge_ranges = challenges.presets(
        angle=challenges.around(np.pi / 6, 0.02, 0.05, 0.1),
        max_accel=challenges.around(10.0, 0.1, 0.2, 0.3),
    )
    test_widths = {"angle": 0.2, "max_accel": 0.4}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        booleans=("is_success",),
    )
    episode_parameters = ("target",)

    def setup(self, render_mode):
        system = SlidingWedge(
            angle=self.angle, incline_length=self.incline_length, gravity=self.gravity
        )
        self.start_env(system, render_mode)
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (O._size,), dtype=np.float32)
        self.mass = system.mass
        self.set_derived()
        self.velocity_scale = float(np.sqrt(max(system.gravity, 1e-12) * system.incline_length))
        self.target_range = (0.25 * system.incline_length, 0.75 * system.incline_length)
        # The target of the current episode(s): a float for one env, a (B,) array for a batch of them
        # (an episode parameter: MechEnv keeps it in the episode's memory and binds it here).
        self.target = 0.5 * system.incline_length

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value), as the system
        derives them (:meth:`SlidingWedge.geometry`): read by setup and by a vector env whose rows
        draw their own angles (mech_envs.variation: arrays of rows)."""
        height, sin, cos, g_sin = SlidingWedge.geometry(
            a["angle"], a["incline_length"], a["gravity"]
        )
        return {"height": height, "sin": sin, "cos": cos, "g_sin": g_sin}

    # ----- random draws: one uniform number each for the target and the start -----------------
    # (lo + (hi - lo) * u is rng.uniform(lo, hi)'s arithmetic: the same bits; a vector env draws
    # them for every row it resets at once, often hundreds a step here)
    uniform_draws = (1, 1)

    def episode_of_uniforms(self, units):
        lo, hi = self.target_range
        return {"target": lo + (hi - lo) * units[:, 0]}

    def check_episode_parameter(self, name, value):
        return validation.in_range(name, value, 0.0, self.incline_length)

    def draws_of_uniforms(self, units):
        lo, hi = self.target_range
        draws = np.zeros((units.shape[0], 4))  # q, then the ball and the wedge at rest at x_w = 0
        draws[:, 0] = lo + (hi - lo) * units[:, 0]
        return draws

    # ----- the formulas ---------------------------------------------------------------------------
    @staticmethod
    @formula
    def control(x, a, p, u):
        u[U.a_wedge] = a[A.accel] * p[P.max_accel]

    @staticmethod
    @formula
    def advance(x, u, p):
        kernels._rk4_wedge(x, u, p[P.g_sin], p[P.cos], p[P.dt, 0], int(p[P.substeps, 0]))

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        dx[X.q], dx[X.q_dot], dx[X.x_wedge], dx[X.v_wedge] = rates(
            x[X.q], x[X.q_dot], x[X.x_wedge], x[X.v_wedge], u[U.a_wedge], p[P.g_sin], p[P.cos]
        )

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.tracking] = 1.0 - np.abs(x[X.q] - m[M.target]) / p[P.incline_length]
        terms[T.action] = -p[P.action_cost] * (a[A.accel] * a[A.accel])

    @staticmethod
    @formula
    def terminal(x, m, p):
        return np.logical_or(x[X.q] < 0.0, x[X.q] > p[P.incline_length])

    @staticmethod
    @formula
    def invariants(x, p, v):
        v[V.energy], v[V.wedge_frame_energy] = energies(
            x[X.q],
            x[X.q_dot],
            x[X.v_wedge],
            p[P.mass],
            p[P.gravity],
            p[P.height],
            p[P.sin],
            p[P.cos],
        )

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        error = x[X.q] - m[M.target]
        held = np.logical_and(
            np.abs(error) < p[P.tolerance] * p[P.incline_length],
            np.abs(x[X.q_dot]) < p[P.tolerance] * p[P.velocity_scale],
        )
        i[I.position_error] = error
        i[I.is_success] = np.logical_and(held, np.logical_not(terminated))

    @staticmethod
    @formula
    def observe(x, m, p, o):
        o[O.position] = 2.0 * (x[X.q] - m[M.target]) / p[P.incline_length]
        o[O.velocity] = x[X.q_dot] / p[P.velocity_scale]
        o[O.target] = 2.0 * m[M.target] / p[P.incline_length] - 1.0

    def render_frame(self, state):
        return draw_wedge(
            state,
            self.angle,
            self.incline_length,
            float(np.asarray(self.target).reshape(-1)[0]),
            tolerance=self.tolerance * self.incline_length,  # info's is_success
        )

    def caption_numbers(self, state, memory):
        target = float(np.asarray(self.target).reshape(-1)[0])
        return [
            f"ball at q {state[X.q]:.2f} m  target q* {target:.2f} m  error {state[X.q] - target:+.2f}",
            f"held: |q - q*| < {self.tolerance * self.incline_length:.2g} m, slow",
        ]
