"""Reorientation-v0: slew a triaxial body from rest to a random attitude, and stop there.

The physics is :class:`mech_envs.systems.rigid_body.RigidBody`; what the free-body tasks share is
:mod:`mech_envs.envs.rigid_body_common`; the body and its actuators are IntermediateAxis-v0's
(:mod:`mech_envs.envs.intermediate_axis`); this module holds the task, written once
(:mod:`mech_envs.envs.task`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.intermediate_axis import A, IntermediateAxisEnv, U
from mech_envs.envs.rigid_body_common import (
    FREE_BODY_RECORD,
    MAX_TURN_PER_SUBSTEP,
    FreeBodyTask,
    V,
    X,
    unit_quaternion,
)
from mech_envs.envs.task import Argument, TaskLayout, fields, timing
from mech_envs.formula import formula, norm3, where
from mech_envs.render.rigid_body import draw_box_body
from mech_envs.systems.rigid_body import RigidBody

P = fields(
    *FREE_BODY_RECORD,
    "max_torque",
    "success_angle",
    "success_rate",
    "hold_time",
    "rate_cost",
    "action_cost",
    name="Record",
)
# the attitude error of the latest state (the reward, the terminal test and the info read it) and
# the control steps it has stayed inside the success region
M = fields("attitude_error", "held_steps", name="Memory")
T = fields("attitude", "rate", "action", name="Terms")
I = fields("attitude_error", "rate", "held_time", "is_success", name="Info")  # noqa: E741
O = fields("qw", "qx", "qy", "qz", "w1", "w2", "w3", name="Observation")
D = fields("gauss_w", "gauss_x", "gauss_y", "gauss_z", name="Draws")
#: IntermediateAxis-v0's arguments that mean the same here (the body and its actuators)
SAME = {argument.name: argument for argument in IntermediateAxisEnv.arguments}


@formula
def attitude_error(x):
    """φ, the angle (rad, in [0, π]) of the rotation that takes the body from its attitude to the
    target's (the reference frame's): ``2 atan2(|q_v|, |q_w|)`` of the unit quaternion, the same
    for q and -q."""
    return 2.0 * np.arctan2(norm3(x[X.qx], x[X.qy], x[X.qz]), np.abs(x[X.qw]))


@formula
def held_long_enough(held_steps, p):
    """Whether ``held_steps`` control steps cover ``hold_time`` (to half a step: no rounding of
    the sum of dt decides it)."""
    return (held_steps + 0.5) * p[P.dt] >= p[P.hold_time]


class ReorientationEnv(FreeBodyTask):
    r"""Slew a triaxial body from rest to a random attitude with bounded torques, and stop it there.

    ## Description
    IntermediateAxis-v0's free body (``I = (1/2, 1/3, 1/4)`` kg·m²) starts at rest in a uniformly
    random attitude; the task is the spacecraft's rest-to-rest slew: turn it to the target attitude
    and bring it to rest there, with each body torque bounded by ``max_torque``.  The target is the
    reference frame (the identity quaternion): since the torques act in body axes and nothing acts
    from outside, a constant rotation of the reference frame changes nothing, so this is the slew
    from a fixed start to a uniformly random target (the rotation between them is uniformly
    random, its angle φ distributed as ``(1 - cos φ) / π`` on [0, π], mean 126°).  Euler's
    equations and ``q' = ½ q ⊗ (0, w)`` as IntermediateAxis-v0; the attitude is a unit quaternion.

    The classical yardstick is the eigenaxis slew: the rotation by φ about the one axis ê (fixed
    in the body and in space) that takes the start to the target.  About a principal axis ``i`` the
    torque bound gives the acceleration ``max_torque / I_i``, and bang-bang (full torque to half way,
    full braking after) takes ``T = 2 sqrt(φ I_i / max_torque)``: 11.2 s for φ = π about axis 1,
    7.9 s about axis 3 (``tests/test_reorientation.py`` runs the env through it).  It is not the
    fastest slew: with a torque bound on each axis, Bilimoria & Wie (1993) showed that the
    time-optimal rest-to-rest reorientation is not the eigenaxis rotation (for an inertially
    symmetric body turned by 180°, the optimal path nutates on the way and arrives sooner).
    ``benchmarks/slew_yardsticks.py`` finds such slews by direct shooting (torques constant on 40
    intervals, SLSQP; an upper bound of the optimum), and the classical controller
    (``controllers.EigenaxisSlew``: Wie's quaternion feedback with its rate command saturated,
    gains k = 1 s⁻², c = 2 s⁻¹, rate limit 0.5 rad/s) follows the eigenaxis at rate-limited speed;
    its slew time is counted to the start of the 2 s held at the target:

    | 180° slew | eigenaxis bang-bang | time-optimal (N = 40) | classical controller |
    |-----------|---------------------|-----------------------|----------------------|
    | sphere, I = 1, u = 1 (Bilimoria & Wie's case) | 3.545 | 3.244 (0.915) | — |
    | about axis 1 (I1 = 1/2) | 11.21 s | 8.78 s (0.783) | 17.9 s (1.60) |
    | about axis 2 (I2 = 1/3) | 9.15 s | 8.31 s (0.908) | 12.2 s (1.33) |
    | about axis 3 (I3 = 1/4) | 7.93 s | 7.57 s (0.955) | 12.3 s (1.55) |

    (ratios to the eigenaxis bang-bang in brackets).  Over the random starts of seeds 0-49 the
    controller succeeds in all 50 and its slews take 1.09-1.92 times (mean 1.51) the eigenaxis
    bang-bang time of their angle and axis, ``2 sqrt(φ / α)`` with ``α = max_torque / max_i |I_i
    ê_i|`` the acceleration about ê the bound allows from rest.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: body torque ``τ = action * max_torque``.

    | Num | Action | Unit |
    |-----|--------|------|
    | 0 | torque about body axis 1 / max_torque | N·m / N·m |
    | 1 | torque about body axis 2 / max_torque | N·m / N·m |
    | 2 | torque about body axis 3 / max_torque | N·m / N·m |

    ## Observation Space
    ``Box(-2, 2, (7,), float32)``: the attitude error and the body rate (values beyond ±2 clipped).

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-3 | attitude quaternion ``(qw, qx, qy, qz)`` relative to the target, sign chosen so that ``qw >= 0`` (the shorter way round) | -1 | 1 |
    | 4-6 | body angular velocity w1, w2, w3 / ``rate_scale`` (rad/s / rad/s) | -2 | 2 |

    ``(qx, qy, qz) = sin(φ/2) ê``: the eigenaxis in body axes (the same in the target's), scaled.

    ## Rewards
    With φ the attitude error, per step,

        r = -log(1 + φ / success_angle) / log(1 + π / success_angle) - rate_cost · |w| / rate_scale
            - action_cost · |action|²

    (the attitude term runs from -1 at φ = π to 0 at the target, steepest within a few degrees of
    it, where the 1° of success is decided; with ``-φ / π`` instead, PPO slewed to within 2.4° and
    stopped there, 0 % success).  Every step costs until the body is held at the target, when the
    episode ends: a faster slew earns more.

    ## Starting State
    At rest (``w = 0``) in a uniformly random attitude (a normalised 4-D Gaussian).

    ## Episode End
    Terminated with success when ``φ < success_angle`` (1°) and ``|w| < success_rate``
    (0.005 rad/s) have held together for ``hold_time`` (2 s), or on numerical trouble
    (``info["numerical_error"]``, as IntermediateAxis-v0); truncated after 400 steps (40 s) by
    ``gym.make``.  ``info["is_success"]``: held for ``hold_time`` (to half a control step);
    ``info["held_time"]``: the time held so far; ``info["attitude_error"]``: φ (rad);
    ``info["rate"]``: ``|w|`` (rad/s).

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    B. Wie, *Space Vehicle Dynamics and Control* (2nd ed., AIAA 2008) §7.3 (quaternion feedback
    control; eigenaxis rotations under slew-rate and control constraints); B. Wie, H. Weiss &
    A. Arapostathis, *J. Guid. Control Dyn.* 12 (1989) 375-380 (quaternion feedback regulator for
    eigenaxis rotations); B. Wie & J. Lu, *J. Guid. Control Dyn.* 18 (1995) 1372-1379 (feedback
    control logic for eigenaxis rotations under slew rate and control constraints); K. D. Bilimoria
    & B. Wie, *J. Guid. Control Dyn.* 16 (1993) 446-452 (time-optimal three-axis reorientation of
    a rigid spacecraft); Goldstein, *Classical Mechanics* (3rd ed.) §5.5 (Euler's equations).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/Reorientation-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, float(obs[0]) >= 0.0
    ((7,), (3,), True)
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 0.0, 0.0])
    >>> round(info["rate"], 12), terminated, -1.0 <= reward == info["reward_attitude"] < 0.0
    (0.0, False, True)
    """

    arguments = (
        SAME["inertia"],
        Argument(
            "max_torque",
            0.05,
            "torque per axis at ``|action| = 1``, N·m",
            validation.at_least_zero,
        ),
        Argument(
            "success_angle",
            float(np.radians(1.0)),
            "attitude error φ (rad) to stay below for ``hold_time``",
            validation.within(0.0, np.pi),
            "1° (0.01745)",
        ),
        Argument(
            "success_rate",
            0.005,
            "``|w|`` (rad/s) to stay below for ``hold_time``",
            validation.at_least_zero,
        ),
        Argument(
            "hold_time",
            2.0,
            "s that φ and ``|w|`` must stay below their bounds",
            validation.greater_than_zero,
        ),
        Argument(
            "rate_scale",
            0.5,
            "unit of the observed body rate, rad/s",
            validation.greater_than_zero,
        ),
        Argument(
            "rate_cost",
            0.1,
            "weight of ``|w| / rate_scale`` in the reward",
            validation.at_least_zero,
        ),
        Argument(
            "action_cost", 0.01, "weight of ``|action|²`` in the reward", validation.at_least_zero
        ),
        *timing(0.1),
    )
    challenge_ranges = challenges.presets(  # IntermediateAxis-v0's body boxes, its torque's spread
        inertia={
            level: ranges["inertia"]
            for level, ranges in IntermediateAxisEnv.challenge_ranges.items()
        },
        max_torque=challenges.around(0.05, 0.1, 0.2, 0.3),
    )
    test_widths = {"inertia": IntermediateAxisEnv.test_widths["inertia"], "max_torque": 0.4}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        draws=D,
        booleans=("is_success",),
    )

    def setup(self, render_mode):
        # the free-body record's rate unit; FreeBodyTask's turn-limit check reads it too, so that a
        # body turning at the observation's unit is one that RK4 follows (refused here by its name)
        turn = self.rate_scale * self.dt / self.substeps
        if turn > MAX_TURN_PER_SUBSTEP:
            raise ValueError(
                f"rate_scale * dt / substeps = {turn:.3g} rad exceeds {MAX_TURN_PER_SUBSTEP} rad "
                "per RK4 substep: raise substeps (or lower rate_scale)"
            )
        self.spin_rate = self.rate_scale
        self.start_free_body(RigidBody(self.inertia), render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)

    def draw(self, rng):
        # a uniformly random attitude (rotations.random: a normalised 4-D Gaussian)
        return rng.standard_normal(4)

    def render_frame(self, state):
        return draw_box_body(
            state,
            self.system.inertia,
            self.system.angular_momentum(state),
            target_attitude=np.array([1.0, 0.0, 0.0, 0.0]),
        )

    def caption_numbers(self, state, memory):
        angle = float(np.degrees(attitude_error(state)))
        held = float(memory["held_steps"]) * self.dt if "held_steps" in memory else 0.0
        rate = float(np.linalg.norm(state[X.w1 : X.w3 + 1]))
        return [
            f"attitude error φ {angle:6.2f}°  |w| {rate:.4f} rad/s  held {held:4.2f} s",
            f"success: φ < {np.degrees(self.success_angle):.3g}° and |w| < {self.success_rate:.3g}"
            f" rad/s for {self.hold_time:.3g} s",
        ]

    # ----- the formulas (the invariants, the dynamics and numerically_bad: FreeBodyTask's) -------
    @staticmethod
    @formula
    def initial_state(d, p, x):
        x[X.qw], x[X.qx], x[X.qy], x[X.qz] = unit_quaternion(
            d[D.gauss_w], d[D.gauss_x], d[D.gauss_y], d[D.gauss_z]
        )
        x[X.w1] = 0.0
        x[X.w2] = 0.0
        x[X.w3] = 0.0

    @staticmethod
    @formula
    def control(x, a, p, u):
        u[U.tau1] = a[A.tau1] * p[P.max_torque]
        u[U.tau2] = a[A.tau2] * p[P.max_torque]
        u[U.tau3] = a[A.tau3] * p[P.max_torque]

    @staticmethod
    @formula
    def begin(x, m, p):
        m[M.attitude_error] = attitude_error(x)
        m[M.held_steps] = 0.0

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        angle = attitude_error(x)
        still = norm3(x[X.w1], x[X.w2], x[X.w3]) < p[P.success_rate]
        inside = np.logical_and(angle < p[P.success_angle], still)
        m[M.attitude_error] = angle
        m[M.held_steps] = where(inside, m[M.held_steps] + 1.0, 0.0)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.attitude] = -np.log1p(m[M.attitude_error] / p[P.success_angle]) / np.log1p(
            np.pi / p[P.success_angle]
        )
        terms[T.rate] = -p[P.rate_cost] * norm3(x[X.w1], x[X.w2], x[X.w3]) / p[P.spin_rate]
        terms[T.action] = -p[P.action_cost] * (
            (a[A.tau1] * a[A.tau1] + a[A.tau2] * a[A.tau2]) + a[A.tau3] * a[A.tau3]
        )

    @staticmethod
    @formula
    def terminal(x, m, p):
        return held_long_enough(m[M.held_steps], p)

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.attitude_error] = m[M.attitude_error]
        i[I.rate] = norm3(x[X.w1], x[X.w2], x[X.w3])
        i[I.held_time] = m[M.held_steps] * p[P.dt]
        i[I.is_success] = held_long_enough(m[M.held_steps], p)

    @staticmethod
    @formula
    def observe(x, m, p, o):
        # q and -q are the same attitude: the sign with qw >= 0 is the shorter way round
        sign = where(x[X.qw] < 0.0, -1.0, 1.0)
        o[O.qw] = sign * x[X.qw]
        o[O.qx] = sign * x[X.qx]
        o[O.qy] = sign * x[X.qy]
        o[O.qz] = sign * x[X.qz]
        o[O.w1] = x[X.w1] / p[P.spin_rate]
        o[O.w2] = x[X.w2] / p[P.spin_rate]
        o[O.w3] = x[X.w3] / p[P.spin_rate]
