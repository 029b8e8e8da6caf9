"""The Lagrangian-family tasks: SlidingWedge-v0 and SphericalPendulum-v0.

The physics lives in :mod:`mech_envs.systems.sliding_wedge` and
:mod:`mech_envs.systems.spherical_pendulum`; this module holds only the tasks.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import arrays, rotations, validation
from mech_envs import fast as fast_path
from mech_envs.envs.base import MechEnv
from mech_envs.envs.compiled import CompiledStep, Layout
from mech_envs.render.lagrangian_family import draw_spherical_pendulum, draw_wedge
from mech_envs.systems.sliding_wedge import SlidingWedge
from mech_envs.systems.spherical_pendulum import SphericalPendulum


class SlidingWedgeEnv(MechEnv):
    r"""Hold a ball at a target point of a frictionless incline by accelerating the wedge under it.

    ## Description
    The notes' first example: a ball (a point mass) on a frictionless incline of angle α.  The
    wedge moves along the floor with the acceleration ``a`` the agent chooses.  With the ball at
    distance q down the incline from the wedge's top corner ``x_w``, ``x = x_w + q cos α`` and
    ``y = H - q sin α``; Lagrange's equations (derived from T and V by :mod:`mech_envs.lagrangian`
    in the tests) give

        q'' = g sin α - a cos α,        x_w'' = a

    Zero action is the notes' wedge at constant velocity, where ``q'' = g sin α``: the ball slides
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
    truncated after 200 steps (10 s).  ``info["is_success"]``: ``|q - q*| < 0.05 L`` and
    ``|q'| < 0.05 sqrt(g L)`` at that step.

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | angle | 30° (0.5236) | incline angle α, rad |
    | incline_length | 2.0 | L, m |
    | gravity | 9.81 | g, m/s² |
    | max_accel | 10.0 | wedge acceleration at ``|action| = 1``, m/s² |
    | action_cost | 0.01 | weight of action² in the reward |
    | dt, substeps | 0.05, 10 | control period (s) and RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §2.1 (the sliding wedge); Goldstein, *Classical Mechanics* §1.4.

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/SlidingWedge-v0")
    >>> obs, info = env.reset(seed=0, options={"target": 1.0})
    >>> obs.shape, env.action_space.shape
    ((3,), (1,))
    >>> obs, reward, terminated, truncated, info = env.step([0.0])
    >>> round(float(env.unwrapped.state[1]), 3)  # q' = g sin α · dt after one step at zero action
    0.245
    """

    def __init__(self, angle: float = np.radians(30.0), incline_length: float = 2.0, gravity: float = 9.81, max_accel: float = 10.0,
                 action_cost: float = 0.01, dt: float = 0.05, substeps: int = 10, render_mode: str | None = None):
        system = SlidingWedge(angle=angle, incline_length=incline_length, gravity=gravity)
        self.max_accel = validation.positive("max_accel", max_accel, allow_zero=True)
        self.action_cost = validation.positive("action_cost", action_cost, allow_zero=True)
        super().__init__(system, dt=dt, substeps=substeps, max_control=self.max_accel, render_mode=render_mode)
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (3,), dtype=np.float32)
        self.velocity_scale = float(np.sqrt(max(system.gravity, 1e-12) * system.incline_length))
        self.target_range = (0.25 * system.incline_length, 0.75 * system.incline_length)
        # The target of the current episode(s): a float for one env, a (B,) array for a batch of them
        # (an episode parameter: MechEnv keeps it in the episode's memory and binds it here).
        self.target = 0.5 * system.incline_length

    episode_parameters = ("target",)

    def sample_episode(self, rng):
        # rng.uniform(lo, hi) computes lo + (hi - lo) * rng.random(): the same bits, 4x faster (~0.3 µs
        # against 1.2 µs), and a vector env draws this once per row it resets (often hundreds a step here)
        lo, hi = self.target_range
        return {"target": lo + (hi - lo) * rng.random()}

    def check_episode_parameter(self, name, value):
        return validation.in_range(name, value, 0.0, self.system.incline_length)

    def sample_state(self, rng):
        lo, hi = self.target_range  # rng.uniform(lo, hi), see sample_episode
        return np.array([lo + (hi - lo) * rng.random(), 0.0, 0.0, 0.0])

    def observe(self, state):
        length = self.system.incline_length
        return np.stack([2.0 * (state[..., 0] - self.target) / length, state[..., 1] / self.velocity_scale,
                         np.broadcast_to(2.0 * np.asarray(self.target) / length - 1.0, state.shape[:-1])], axis=-1)

    def reward(self, previous, state, action):
        tracking = 1.0 - np.abs(state[..., 0] - self.target) / self.system.incline_length
        effort = -self.action_cost * arrays.sum_last(action**2)  # np.sum(axis=-1)'s bits without its overhead
        return tracking + effort, {"tracking": tracking, "action": effort}

    def is_terminal(self, state, memory):
        return (state[..., 0] < 0.0) | (state[..., 0] > self.system.incline_length)

    def task_info(self, state, memory, terminated):
        error = state[..., 0] - self.target
        held = (np.abs(error) < 0.05 * self.system.incline_length) & (np.abs(state[..., 1]) < 0.05 * self.velocity_scale)
        return {"position_error": error, "is_success": held & ~terminated}

    def compiled_step(self):
        if fast_path.numba is None or not self.hooks_as_in(SlidingWedgeEnv):
            return None
        from mech_envs.envs import lagrangian_family_fast

        s = self.system
        return CompiledStep(lagrangian_family_fast.sliding_wedge_step, lagrangian_family_fast.sliding_wedge_begin,
                            [self.max_accel, self.dt, self.substeps, s._g_sin, s._cos, np.sin(s.angle), s.incline_length, s.height, s.mass,
                             s.gravity, self.velocity_scale, self.action_cost, self._observation_bound()], SLIDING_WEDGE_LAYOUT)

    def render_frame(self, state):
        s = self.system
        return draw_wedge(state, s.angle, s.incline_length, float(np.asarray(self.target).reshape(-1)[0]))


class SphericalPendulumEnv(MechEnv):
    r"""Swing a spherical pendulum up from anywhere on its sphere and balance it upright.

    ## Description
    A bob of mass m on a massless rod of length l hangs from a universal joint; z points up.  In
    the notes' coordinates (θ from the upward vertical, φ the azimuth) Lagrange gives
    ``θ'' = φ'² sin θ cos θ + (g/l) sin θ`` and ``d/dt (m l² sin²θ φ') = 0`` (φ is cyclic), but these
    are singular at both poles and the task lives at the upper one.  The bob is therefore
    integrated in Cartesian form, ``m r'' = -m g ẑ + τ × r / l² - m λ r``, with the rod's tension λ
    (Baumgarte-stabilised) and a projection onto ``|r| = l`` after every control step
    (:class:`~mech_envs.systems.spherical_pendulum.SphericalPendulum`).  The pivot torque is
    limited to ≈ 0.2 m g l, so the bob must be pumped up over several swings, as in Pendulum-v1.
    A horizontal torque changes ``L_z`` only through its part perpendicular to a tilted rod, so
    spinning around the vertical must be removed on the way up.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the horizontal torque at the pivot, ``(τx, τy) = action * max_torque`` (N·m).

    ## Observation Space
    ``Box(low, high, (6,), float32)``, with ``ω0 = sqrt(g / l)`` (values beyond ±5 clipped):

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-2 | the bob's unit vector r / l (z up) | -1 | 1 |
    | 3-5 | angular velocity ω = r × v / l², divided by ω0 | -5 | 5 |

    ## Rewards
    ``r = -(ψ² + 0.1 |ω|² + 0.001 |τ|²)``, ψ the rod's angle from upright (rad), ω in rad/s, τ in N·m,
    as Pendulum-v1's cost.

    ## Starting State
    Uniformly random on the sphere; angular velocity perpendicular to the rod with components
    uniform in ``±initial_rate`` (rad/s) before projection.

    ## Episode End
    No failure state: truncated after 300 steps (15 s); terminated only on numerical trouble
    (non-finite state, or ``||r| - l| > 1e-6 l`` after projection).  ``info["is_success"]``:
    ψ < 0.1 rad and ``|ω| < 0.5 ω0`` at that step.

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | mass | 1.0 | bob mass, kg |
    | length | 1.0 | rod length, m |
    | gravity | 9.81 | m/s² |
    | max_torque | 2.0 | N·m per axis at ``|action| = 1`` |
    | initial_rate | 0.5 | initial angular velocity scale, rad/s |
    | dt, substeps | 0.05, 10 | control period (s), RK4 steps per control step |
    | trail_length | 40 | bob positions drawn as the trail (rendering only) |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §2.1-2.2 (the spherical pendulum, cyclic φ); Goldstein §3.6 / problem 1.21;
    J. Baumgarte, *Comput. Methods Appl. Mech. Eng.* 1 (1972) 1-16 (constraint stabilisation).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/SphericalPendulum-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((6,), (2,))
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 0.0])
    >>> abs(info["constraint_error"]) < 1e-12
    True
    """

    observation_bound = 5.0
    constraint_tolerance = 1e-6

    def __init__(self, mass: float = 1.0, length: float = 1.0, gravity: float = 9.81, max_torque: float = 2.0, initial_rate: float = 0.5,
                 dt: float = 0.05, substeps: int = 10, trail_length: int = 40, render_mode: str | None = None):
        system = SphericalPendulum(mass=mass, length=length, gravity=gravity)
        self.max_torque = validation.positive("max_torque", max_torque, allow_zero=True)
        self.initial_rate = validation.positive("initial_rate", initial_rate, allow_zero=True)
        self.trail_length = validation.integer_at_least("trail_length", trail_length, 0)
        super().__init__(system, dt=dt, substeps=substeps, max_control=self.max_torque, render_mode=render_mode)
        self.natural_rate = float(np.sqrt(max(system.gravity, 1e-12) / system.length))
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(np.array([-1, -1, -1, -b, -b, -b], dtype=np.float32),
                                                np.array([1, 1, 1, b, b, b], dtype=np.float32), dtype=np.float32)

    def sample_state(self, rng):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        omega = rng.uniform(-self.initial_rate, self.initial_rate, 3)
        omega -= (omega @ n) * n
        r = self.system.length * n
        return np.concatenate([r, rotations.cross(omega, r)])

    def _of(self, name: str, state: np.ndarray) -> np.ndarray:
        """``self.system.<name>(state)`` once per state (:meth:`MechEnv.derived`): one step asks for ψ
        and ω of the same state in ``reward``, ``task_info`` and ``observe``, and for ``|r| - l`` in
        ``numerically_bad`` and ``task_info`` (at B = 4096 ~0.2 ms of a ~2 ms vector step)."""
        return self.derived(name, state, getattr(self.system, name))

    def observe(self, state):
        n = state[..., :3] / self.system.length
        return np.concatenate([n, self._of("angular_velocity", state) / self.natural_rate], axis=-1)

    def reward(self, previous, state, action):
        tilt = self._of("tilt", state)
        omega = self._of("angular_velocity", state)
        torque = action * self.max_torque
        terms = {"tilt": -tilt**2, "rate": -0.1 * arrays.sum_last(omega**2), "action": -0.001 * arrays.sum_last(torque**2)}
        return terms["tilt"] + terms["rate"] + terms["action"], terms

    def numerically_bad(self, state):
        drift = np.abs(self._of("constraint_error", state)) > self.constraint_tolerance * self.system.length
        return super().numerically_bad(state) | drift

    def task_info(self, state, memory, terminated):
        tilt = self._of("tilt", state)
        rate = arrays.norm(self._of("angular_velocity", state))
        return {"tilt": tilt, "constraint_error": self._of("constraint_error", state),  # batched_info copies them
                "is_success": (tilt < 0.1) & (rate < 0.5 * self.natural_rate) & ~terminated}

    def compiled_step(self):
        if fast_path.numba is None or not self.hooks_as_in(SphericalPendulumEnv):
            return None
        from mech_envs.envs import lagrangian_family_fast

        s = self.system
        return CompiledStep(lagrangian_family_fast.spherical_pendulum_step, lagrangian_family_fast.spherical_pendulum_begin,
                            [self.max_torque, self.dt, self.substeps, s.mass, s.gravity, s.stabilization, s.length, self.natural_rate,
                             self.constraint_tolerance, self._observation_bound()], SPHERICAL_PENDULUM_LAYOUT)

    def render_frame(self, state):
        trail = self.trail_states()[:, :3] if self.trail_length else None
        return draw_spherical_pendulum(state, self.system.length, trail)


SLIDING_WEDGE_LAYOUT = Layout(memory=("target",), start=(("energy", 1), ("wedge_frame_energy", 1)), terms=("tracking", "action"),
                              info=(("energy", 1, float), ("wedge_frame_energy", 1, float), ("energy_drift", 1, float),
                                    ("wedge_frame_energy_drift", 1, float), ("position_error", 1, float), ("is_success", 1, bool)),
                              observation_dim=3)
SPHERICAL_PENDULUM_LAYOUT = Layout(memory=(), start=(("energy", 1), ("angular_momentum_z", 1)), terms=("tilt", "rate", "action"),
                                   info=(("energy", 1, float), ("angular_momentum_z", 1, float), ("energy_drift", 1, float),
                                         ("angular_momentum_z_drift", 1, float), ("tilt", 1, float), ("constraint_error", 1, float),
                                         ("is_success", 1, bool)),
                                   observation_dim=6)
