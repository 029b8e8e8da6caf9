"""The rigid-body tasks: IntermediateAxis-v0, NutationDamping-v0, HeavyTop-v0.

The physics is :class:`mech_envs.systems.rigid_body.RigidBody`; this module holds only the tasks:
what the agent sees, what it controls, how it is scored, when an episode ends.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import arrays, rotations, validation
from mech_envs import fast as fast_path
from mech_envs.envs.base import MechEnv
from mech_envs.envs.compiled import CompiledStep, Layout
from mech_envs.render.rigid_body import draw_box_body, draw_top
from mech_envs.systems.rigid_body import RigidBody


def spin_angle(w: np.ndarray, axis: int) -> np.ndarray:
    """Angle (rad) between the angular velocity and body axis ``+axis``; a flipped spin (and no spin
    at all) is π."""
    norm = arrays.norm(w)
    cos = np.divide(w[..., axis], norm, out=np.full(np.shape(norm), -1.0), where=norm > 0)
    return np.arccos(np.clip(cos, -1.0, 1.0))


MAX_TURN_PER_SUBSTEP = 0.5  # rad; RK4's local error grows as (|w| h)^5: past this it is no integrator


def step_too_coarse(env: MechEnv, state: np.ndarray) -> np.ndarray:
    """Rows whose spin turns the body by more than 0.5 rad in one RK4 substep (or are non-finite)."""
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite row's turn is inf or nan; it is flagged as non-finite
        turn = arrays.norm(state[..., 4:]) * (env.dt / env.substeps)
    return ~arrays.all_finite(state) | (turn > MAX_TURN_PER_SUBSTEP)


class _RigidBodyTask(MechEnv):
    """Shared by the free-body tasks: observation ``w / spin_rate``, box rendering."""

    numerically_bad = step_too_coarse

    observation_bound = 2.0  # |w| / spin_rate beyond this is clipped (documented in each env)

    def __init__(self, system: RigidBody, spin_rate: float, **kwargs):
        super().__init__(system, **kwargs)
        self.spin_rate = validation.positive("spin_rate", spin_rate)
        if self.spin_rate * self.dt / self.substeps > MAX_TURN_PER_SUBSTEP:
            raise ValueError(f"spin_rate * dt / substeps = {self.spin_rate * self.dt / self.substeps:.3g} rad exceeds "
                             f"{MAX_TURN_PER_SUBSTEP} rad per RK4 substep: raise substeps (or lower spin_rate)")
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (3,), dtype=np.float32)

    def observe(self, state: np.ndarray) -> np.ndarray:
        return state[..., 4:] / self.spin_rate

    def render_frame(self, state: np.ndarray) -> np.ndarray:
        return draw_box_body(state, self.system.inertia, self.system.angular_momentum(state))


class IntermediateAxisEnv(_RigidBodyTask):
    r"""Hold a triaxial body's spin about its unstable intermediate axis with small torques.

    ## Description
    A free rigid body with principal moments ``I1 > I2 > I3`` spins about body axis 2, the
    intermediate axis.  Euler's equations (the notes' eq. 3, with the control torque τ)

        I1 w1' = (I2 - I3) w2 w3 + τ1,   I2 w2' = (I3 - I1) w3 w1 + τ2,   I3 w3' = (I1 - I2) w1 w2 + τ3

    linearised about ``w = (0, Ω, 0)`` give ``w1'' = Ω² (I2 - I3)(I1 - I2) / (I1 I3) w1``: a
    hyperbolic point with growth rate ``λ = Ω sqrt((I1 - I2)(I2 - I3) / (I1 I3))`` (1/3 s⁻¹ for the
    notes' ``I = (1/2, 1/3, 1/4)`` at Ω = 1 rad/s).  Uncontrolled, a 2 % wobble grows into a full
    tumble — the spin flips to ``w2 < 0`` and back (the Dzhanibekov effect) — within the episode.
    The attitude is integrated as a unit quaternion (no gimbal lock).

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: body torque ``τ = action * max_torque``.

    | Num | Action | Unit |
    |-----|--------|------|
    | 0 | torque about body axis 1 / max_torque | N·m / N·m |
    | 1 | torque about body axis 2 / max_torque | N·m / N·m |
    | 2 | torque about body axis 3 / max_torque | N·m / N·m |

    ## Observation Space
    ``Box(-2, 2, (3,), float32)``: ``w / spin_rate`` (values beyond ±2 are clipped).

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-2 | body angular velocity w1, w2, w3 / spin_rate | -2 | 2 |

    ## Rewards
    With θ the angle between ``w`` and body axis +2 (a flipped spin counts as π):
    ``r = 1 - θ / max_angle - action_cost · |action|²``, as CartPole rewards staying alive.

    ## Starting State
    Uniformly random attitude; ``w1, w3`` uniform in ``±perturbation · spin_rate`` and
    ``w2 = spin_rate (1 + u)``, ``u`` uniform in ``±perturbation``.

    ## Episode End
    Terminated when θ > ``max_angle`` (the body has begun to tumble), when ``|w| < min_spin ·
    spin_rate`` (the spin has been braked away: holding a slower spin is easier, since λ ∝ Ω, so it
    must not pay), or on numerical trouble (``info["numerical_error"]``; including an RK4 substep that
    turns the body by more than 0.5 rad, ``|w| dt / substeps > 0.5``: raise ``substeps`` for faster
    spins); truncated after 300 steps (30 s) by ``gym.make``.
    ``info["is_success"]``: θ has stayed below ``success_angle`` (5°) all episode.

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | inertia | (0.5, 1/3, 0.25) | principal moments, kg·m², ``I2`` must be the intermediate one |
    | spin_rate | 1.0 | nominal spin Ω about axis 2, rad/s |
    | perturbation | 0.02 | initial rate perturbation, fraction of spin_rate |
    | max_torque | 0.005 | torque per axis at ``|action| = 1``, N·m |
    | max_angle | 20° | θ (rad) at which the episode terminates |
    | min_spin | 0.5 | ``|w| / spin_rate`` below which the episode terminates |
    | success_angle | 5° | θ (rad) that must never be exceeded for ``is_success`` |
    | action_cost | 0.01 | weight of ``|action|²`` in the reward |
    | dt, substeps | 0.1, 10 | control period (s) and RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, *Classical Mechanics* §5.5-5.6; the course notes, §3 (eq. 3, the triaxial example).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/IntermediateAxis-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((3,), (3,))
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 0.0, 0.0])
    >>> 0.9 < reward <= 1.0, terminated, info["spin_angle"] < 0.05
    (True, False, True)
    """

    def __init__(self, inertia=(0.5, 1 / 3, 0.25), spin_rate: float = 1.0, perturbation: float = 0.02, max_torque: float = 0.005,
                 max_angle: float = np.radians(20.0), success_angle: float = np.radians(5.0), action_cost: float = 0.01,
                 min_spin: float = 0.5, dt: float = 0.1, substeps: int = 10, render_mode: str | None = None):
        system = RigidBody(inertia)
        i1, i2, i3 = system.inertia
        if not (i1 > i2 > i3 or i1 < i2 < i3):
            raise ValueError(f"inertia {tuple(system.inertia)}: I2 must be the intermediate moment for this task")
        self.perturbation = validation.in_range("perturbation", perturbation, 0.0, 0.5)
        self.max_torque = validation.positive("max_torque", max_torque, allow_zero=True)
        self.max_angle = validation.in_range("max_angle", max_angle, 1e-6, np.pi)
        self.success_angle = validation.in_range("success_angle", success_angle, 0.0, np.pi)
        self.action_cost = validation.positive("action_cost", action_cost, allow_zero=True)
        self.min_spin = validation.in_range("min_spin", min_spin, 0.0, 1.0)
        super().__init__(system, spin_rate, dt=dt, substeps=substeps, max_control=self.max_torque, render_mode=render_mode)

    def sample_state(self, rng):
        return self.sample_states([rng])[0]

    def sample_states(self, rngs):
        # per row the wobble, then a uniformly random attitude (rotations.random: a normalised 4-D
        # Gaussian); the arithmetic for all rows at once
        p = self.perturbation
        draws = np.array([[*rng.uniform(-p, p, 3), *rng.standard_normal(4)] for rng in rngs])
        w = self.spin_rate * (np.array([0.0, 1.0, 0.0]) + draws[:, :3])
        return np.concatenate([rotations.normalize(draws[:, 3:]), w], axis=-1)

    def reward(self, previous, state, action):
        alignment = 1.0 - spin_angle(state[..., 4:], 1) / self.max_angle
        effort = -self.action_cost * arrays.sum_last(action**2)
        return alignment + effort, {"alignment": alignment, "action": effort}

    def is_terminal(self, state, memory):
        return (memory["spin_angle"] > self.max_angle) | (arrays.norm(state[..., 4:]) < self.min_spin * self.spin_rate)

    # the memory keeps the spin angle of the latest state too, so that the terminal test and the
    # info read it rather than computing it again (update_memory runs once per transition, first)
    def initial_memory(self, state):
        angle = spin_angle(state[..., 4:], 1)
        return {"worst_angle": angle, "spin_angle": angle}

    def update_memory(self, memory, state):
        angle = spin_angle(state[..., 4:], 1)
        return {"worst_angle": np.maximum(memory["worst_angle"], angle), "spin_angle": angle}

    def task_info(self, state, memory, terminated):
        info = super().task_info(state, memory, terminated)
        info.update(spin_angle=memory["spin_angle"], is_success=(memory["worst_angle"] <= self.success_angle) & ~terminated)
        return info

    def compiled_step(self):
        if fast_path.numba is None or not self.hooks_as_in(IntermediateAxisEnv):
            return None
        from mech_envs.envs import rigid_body_fast

        i1, i2, i3 = self.system.inertia
        return CompiledStep(rigid_body_fast.intermediate_axis_step, rigid_body_fast.intermediate_axis_begin,
                            [i1, i2, i3, self.max_torque, self.dt, self.substeps, self.spin_rate, self.max_angle, self.min_spin,
                             self.success_angle, self.action_cost, self._observation_bound()], INTERMEDIATE_AXIS_LAYOUT)


_FREE_BODY_INVARIANTS = (("energy", 1, float), ("angular_momentum", 3, float), ("energy_drift", 1, float), ("angular_momentum_drift", 1, float))
INTERMEDIATE_AXIS_LAYOUT = Layout(memory=("worst_angle", "spin_angle"), start=(("energy", 1), ("angular_momentum", 3)),
                                  terms=("alignment", "action"),
                                  info=(*_FREE_BODY_INVARIANTS, ("spin_angle", 1, float), ("is_success", 1, bool)), observation_dim=3)


class NutationDampingEnv(_RigidBodyTask):
    r"""Damp the nutation of an axisymmetric spinner with a single pair of thrusters.

    ## Description
    An axisymmetric body (``I1 = I2 ≠ I3``) spins at ``w3`` about its symmetry axis.  Euler's
    equations reduce to the notes' ``w1' = Ω w2 + τ1 / I1``, ``w2' = -Ω w1``, ``w3' = 0`` with
    ``Ω = (I1 - I3) / I1 · w3``: uncontrolled, the transverse rate ``(w1, w2)`` keeps its magnitude and
    rotates in the body frame at rate Ω (the body-frame precession; the spin axis cones in space).
    Only body axis 1 carries a thruster pair, so the agent must time its pulses to the rotation.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: torque about body axis 1, ``τ1 = action * max_torque`` (N·m).

    ## Observation Space
    ``Box(-2, 2, (3,), float32)``: ``w / spin_rate`` (clipped to ±2).

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-2 | body angular velocity w1, w2, w3 / spin_rate | -2 | 2 |

    ## Rewards
    ``r = -((w1² + w2²) / spin_rate² + action_cost · action²)``.

    ## Starting State
    Uniformly random attitude, ``w3 = spin_rate``, transverse rate of magnitude uniform in
    ``transverse_rate`` (rad/s) at a uniformly random phase.

    ## Episode End
    No failure state: truncated after 300 steps (30 s); terminated only on numerical trouble.
    ``info["is_success"]``: the transverse rate is below ``success_rate · spin_rate`` at that step.

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | inertia | (0.4, 0.4, 0.6) | principal moments, kg·m²; ``I1 = I2`` |
    | spin_rate | 1.0 | spin about axis 3, rad/s |
    | transverse_rate | (0.05, 0.2) | range of the initial transverse rate magnitude, rad/s |
    | max_torque | 0.01 | N·m at ``|action| = 1`` |
    | action_cost | 0.001 | weight of action² in the cost |
    | success_rate | 0.01 | transverse rate / spin_rate counted as damped |
    | dt, substeps | 0.1, 10 | control period (s), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §3 (axisymmetric bodies); Goldstein pp. 209-211.

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/NutationDamping-v0")
    >>> obs, info = env.reset(seed=1)
    >>> env.action_space.shape, obs.shape
    ((1,), (3,))
    """

    def __init__(self, inertia=(0.4, 0.4, 0.6), spin_rate: float = 1.0, transverse_rate=(0.05, 0.2), max_torque: float = 0.01,
                 action_cost: float = 0.001, success_rate: float = 0.01, dt: float = 0.1, substeps: int = 10, render_mode: str | None = None):
        system = RigidBody(inertia)
        if not system.symmetric:
            raise ValueError(f"inertia {tuple(system.inertia)}: this task needs an axisymmetric body, I1 = I2")
        low, high = validation.finite_vector("transverse_rate", transverse_rate, 2)
        if not 0.0 <= low <= high:
            raise ValueError(f"transverse_rate must be a range (low, high) with 0 <= low <= high, got {transverse_rate!r}")
        self.transverse_rate = (float(low), float(high))
        self.max_torque = validation.positive("max_torque", max_torque, allow_zero=True)
        self.action_cost = validation.positive("action_cost", action_cost, allow_zero=True)
        self.success_rate = validation.positive("success_rate", success_rate, allow_zero=True)
        super().__init__(system, spin_rate, dt=dt, substeps=substeps, max_control=self.max_torque, render_mode=render_mode)

    @property
    def action_dim(self) -> int:
        return 1

    def control(self, action, state):
        torque = action[..., :1] * self.max_torque
        return np.concatenate([torque, np.zeros_like(torque), np.zeros_like(torque)], axis=-1)

    @property
    def body_precession_rate(self) -> float:
        """The notes' Ω = (I1 - I3) / I1 · w3 at the nominal spin (rad/s)."""
        i1, _, i3 = self.system.inertia
        return (i1 - i3) / i1 * self.spin_rate

    def sample_state(self, rng):
        magnitude = rng.uniform(*self.transverse_rate)
        phase = rng.uniform(0.0, 2 * np.pi)
        w = np.array([magnitude * np.cos(phase), magnitude * np.sin(phase), self.spin_rate])
        return np.concatenate([rotations.random(rng), w])

    def reward(self, previous, state, action):
        nutation = -(state[..., 4] ** 2 + state[..., 5] ** 2) / self.spin_rate**2
        effort = -self.action_cost * arrays.sum_last(action**2)
        return nutation + effort, {"nutation": nutation, "action": effort}

    def task_info(self, state, memory, terminated):
        info = super().task_info(state, memory, terminated)
        transverse = np.hypot(state[..., 4], state[..., 5])
        info.update(transverse_rate=transverse, is_success=(transverse <= self.success_rate * self.spin_rate) & ~terminated)
        return info

    def compiled_step(self):
        if fast_path.numba is None or not self.hooks_as_in(NutationDampingEnv):
            return None
        from mech_envs.envs import rigid_body_fast

        i1, i2, i3 = self.system.inertia
        return CompiledStep(rigid_body_fast.nutation_damping_step, rigid_body_fast.nutation_damping_begin,
                            [i1, i2, i3, self.max_torque, self.dt, self.substeps, self.spin_rate, self.action_cost, self.success_rate,
                             self._observation_bound()], NUTATION_DAMPING_LAYOUT)


NUTATION_DAMPING_LAYOUT = Layout(memory=(), start=(("energy", 1), ("angular_momentum", 3)), terms=("nutation", "action"),
                                 info=(*_FREE_BODY_INVARIANTS, ("transverse_rate", 1, float), ("is_success", 1, bool)), observation_dim=3)


def euler_quaternion(phi, theta, psi) -> np.ndarray:
    """Quaternion of the z-x-z Euler angles (φ about z, θ about the line of nodes, ψ about axis 3):
    the product ``q_z(φ) ⊗ q_x(θ) ⊗ q_z(ψ)`` multiplied out (tests/test_rigid_body.py checks it
    against the product), since resets call it once per episode."""
    phi, theta, psi = np.asarray(phi, dtype=float), np.asarray(theta, dtype=float), np.asarray(psi, dtype=float)
    c, s = np.cos(0.5 * theta), np.sin(0.5 * theta)
    plus, minus = 0.5 * (phi + psi), 0.5 * (phi - psi)
    return np.stack(np.broadcast_arrays(c * np.cos(plus), s * np.cos(minus), s * np.sin(minus), c * np.sin(plus)), axis=-1)


class HeavyTopEnv(MechEnv):
    r"""Bring a nodding heavy top into nutation-free steady precession at a target inclination.

    ## Description
    A symmetric top spins on a fixed tip under gravity (Lagrange's top).  The notes' Lagrangian in
    Euler angles is ``L = ½ I1 (φ'² sin²θ + θ'²) + ½ I3 (ψ' + φ' cos θ)² - M g R cos θ`` (the notes
    print ``sin²φ``; the standard result, Goldstein eq. 5.62, has ``sin²θ``).  φ and ψ are cyclic, so
    ``p_φ`` (= ``L_z``) and ``p_ψ`` (= ``I3 w3``) are conserved.  Steady precession at inclination θ
    with rate Φ requires ``I1 Φ² cos θ - I3 w3 Φ + M g R = 0``: two roots, slow and fast.  Released
    at rest in φ and θ, the top nods (nutates) between two inclinations while precessing.  The body
    is integrated as a quaternion with Euler's equations and the gravity torque
    (:class:`~mech_envs.systems.rigid_body.RigidBody`); the Euler-angle form is a test.

    Defaults model a real toy top: a 100 g disc of radius 2.5 cm (``I3 = ½ m r²``) whose centre of
    mass sits 2 cm above the tip (``I1 = ¼ m r² + m R²`` about the tip), spun at 200 rad/s (32 rev/s),
    three times the sleeping-top threshold ``w3 = 2 sqrt(I1 M g R) / I3`` ≈ 67 rad/s.  Its nutation
    period is ≈ 2π I1 / (I3 w3) ≈ 56 ms and its slow precession ≈ 3 rad/s, hence the 5 ms control step.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: a transverse torque held fixed in space over each control step,
    ``τ = max_torque (a0 ê_θ + a1 ê_φ)``, in the nodal frame of the symmetry axis at the start of
    the step: ``ê_θ`` tilts the axis away from the vertical, ``ê_φ`` pushes it along the precession.
    (A body-fixed torque would have to turn at the 200 rad/s spin to act in a steady direction.)

    ## Observation Space
    ``Box(-5, 5, (4,), float32)`` (clipped), with θ* the target, Φ* the slow steady-precession rate at
    θ* for the current spin, ``θ_scale = 0.25`` rad and ``rate_scale = M g R / (I3 spin_rate)``:

    | Num | Observation |
    |-----|-------------|
    | 0 | (θ - θ*) / θ_scale |
    | 1 | θ' / rate_scale (nodding) |
    | 2 | (φ' - Φ*) sin θ / rate_scale (precession-rate error) |
    | 3 | w3 / spin_rate - 1 |

    ## Rewards
    ``r = exp(-(o0² + o1² + o2²)) - action_cost |action|²``: 1 in steady precession at θ*.

    ## Starting State
    Inclination uniform in ``initial_inclination`` (rad), azimuth and spin phase uniform, angular
    velocity ``spin_rate`` along the symmetry axis only (no precession: the top will nod).

    ## Episode End
    Terminated when the disc reaches the table (θ > 80°) or on numerical trouble; truncated after
    400 steps (2 s).  ``info["is_success"]``: ``|θ - θ*| < 2°`` and the rate error
    ``sqrt(o1² + o2²) < 0.15`` at that step.

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | inertia | (5.5625e-5, 5.5625e-5, 3.125e-5) | moments about the tip, kg·m² |
    | mass | 0.1 | kg |
    | com_distance | 0.02 | tip to centre of mass R, m |
    | gravity | 9.81 | m/s² |
    | spin_rate | 200 | initial spin w3, rad/s |
    | initial_inclination | (15°, 45°) | range of the release inclination, rad |
    | target_inclination | 30° | θ*, rad |
    | max_torque | 0.2 M g R | N·m at ``|action| = 1`` |
    | action_cost | 0.01 | weight of ``|action|²`` |
    | dt, substeps | 0.005, 10 | control period (s), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, *Classical Mechanics* §5.7 (the heavy symmetric top); the course notes §3.

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/HeavyTop-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((4,), (2,))
    """

    theta_scale = 0.25
    fall_inclination = np.radians(80.0)
    numerically_bad = step_too_coarse
    compiled_helpers = ("nodal_frame", "steady_precession_rate")  # task helpers the compiled step stands for too

    def __init__(self, inertia=(5.5625e-5, 5.5625e-5, 3.125e-5), mass: float = 0.1, com_distance: float = 0.02, gravity: float = 9.81,
                 spin_rate: float = 200.0, initial_inclination=(np.radians(15.0), np.radians(45.0)), target_inclination: float = np.radians(30.0),
                 max_torque: float | None = None, action_cost: float = 0.01, dt: float = 0.005, substeps: int = 10, render_mode: str | None = None):
        system = RigidBody(inertia, mass=mass, com_distance=validation.positive("com_distance", com_distance), gravity=validation.positive("gravity", gravity),
                           torque_frame="inertial")
        self.spin_rate = validation.positive("spin_rate", spin_rate)
        low, high = validation.finite_vector("initial_inclination", initial_inclination, 2)
        if not 0.0 < low <= high < self.fall_inclination:
            raise ValueError(f"initial_inclination must be a range (low, high) with 0 < low <= high < 80° (in rad), got {initial_inclination!r}")
        self.initial_inclination = (float(low), float(high))
        self.target_inclination = validation.in_range("target_inclination", target_inclination, 1e-3, np.radians(75.0))
        self.max_torque = 0.2 * system.mgR if max_torque is None else validation.positive("max_torque", max_torque, allow_zero=True)
        self.action_cost = validation.positive("action_cost", action_cost, allow_zero=True)
        self.rate_scale = system.mgR / (system.inertia[2] * self.spin_rate)
        super().__init__(system, dt=dt, substeps=substeps, max_control=self.max_torque, render_mode=render_mode)
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (4,), dtype=np.float32)

    @property
    def action_dim(self) -> int:
        return 2

    # ----- the top's geometry, batched -------------------------------------------------------
    def nodal_frame(self, state: np.ndarray):
        """Inclination θ, axis e3, and the unit vectors ê_θ, ê_φ perpendicular to it (inertial frame);
        once per state (:meth:`MechEnv.derived`): ``observe``, ``is_terminal`` and ``task_info`` need it, and
        ``control`` on the next step."""
        return self.derived("nodal_frame", state, self._nodal_frame)

    def _nodal_frame(self, state: np.ndarray):
        e3 = self.system.symmetry_axis(state[..., :4])
        sin_theta = np.hypot(e3[..., 0], e3[..., 1])
        theta = np.arctan2(sin_theta, e3[..., 2])
        upright = sin_theta <= 1e-12  # at θ = 0 the azimuth is undefined; take φ = 0 there
        cos_phi = e3[..., 0] / np.where(upright, 1.0, sin_theta)
        sin_phi = e3[..., 1] / np.where(upright, 1.0, sin_theta)
        if upright.any():
            cos_phi, sin_phi = np.where(upright, 1.0, cos_phi), np.where(upright, 0.0, sin_phi)
        cos_theta = np.cos(theta)
        e_theta = np.empty(e3.shape)
        e_theta[..., 0], e_theta[..., 1], e_theta[..., 2] = cos_theta * cos_phi, cos_theta * sin_phi, -np.sin(theta)
        e_phi = np.zeros(e3.shape)
        e_phi[..., 0], e_phi[..., 1] = -sin_phi, cos_phi
        return theta, e3, e_theta, e_phi

    def steady_precession_rate(self, w3, theta) -> np.ndarray:
        """Slow root Φ of ``I1 Φ² cos θ - I3 w3 Φ + M g R = 0`` (I1 → (I1 + I2) / 2 for an asymmetric body)."""
        i1 = 0.5 * (self.system.inertia[0] + self.system.inertia[1])
        h = self.system.inertia[2] * w3
        c = i1 * np.cos(theta)
        disc = np.sqrt(np.maximum(h * h - 4.0 * c * self.system.mgR, 0.0))
        # the slow root in the cancellation-free form 2 M g R / (h + sqrt(h² - 4 c M g R)); a top that
        # no longer spins (h + disc -> 0) has no steady precession: report 0 rather than inf
        denominator = h + disc
        safe = np.where(denominator > 0.0, denominator, 1.0)
        return np.where(denominator > 0.0, 2.0 * self.system.mgR / safe, 0.0)

    def observe(self, state):
        # once per state: reward, task_info and the observation itself all observe the new state
        return self.derived("observation", state, self._observe)

    def _observe(self, state):
        theta, e3, e_theta, e_phi = self.nodal_frame(state)
        # ė3 = ω x e3 = R (w x ê3) = R (w2, -w1, 0): the axis' velocity from the body rates, one rotation
        w = state[..., 4:]
        axis_rate = rotations.rotate(state[..., :4], np.stack([w[..., 1], -w[..., 0], np.zeros_like(w[..., 0])], axis=-1))
        phi_star = self.steady_precession_rate(state[..., 6], self.target_inclination)
        return np.stack([
            (theta - self.target_inclination) / self.theta_scale,
            arrays.dot(axis_rate, e_theta) / self.rate_scale,
            (arrays.dot(axis_rate, e_phi) - phi_star * np.sin(theta)) / self.rate_scale,
            state[..., 6] / self.spin_rate - 1.0,
        ], axis=-1)

    def control(self, action, state):
        _, _, e_theta, e_phi = self.nodal_frame(state)
        return self.max_torque * (action[..., :1] * e_theta + action[..., 1:2] * e_phi)

    def sample_state(self, rng):
        return self.sample_states([rng])[0]

    def sample_states(self, rngs):
        # per row the inclination, azimuth and spin phase; the quaternions for all rows at once
        theta, phi, psi = np.array([(rng.uniform(*self.initial_inclination), rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi))
                                    for rng in rngs]).T
        spin = np.broadcast_to([0.0, 0.0, self.spin_rate], (len(rngs), 3))
        return np.concatenate([euler_quaternion(phi, theta, psi), spin], axis=-1)

    def reward(self, previous, state, action):
        o = self.observe(state)
        o0, o1, o2 = o[..., 0], o[..., 1], o[..., 2]
        closeness = np.exp(-((o0 * o0 + o1 * o1) + o2 * o2))
        effort = -self.action_cost * arrays.sum_last(action**2)
        return closeness + effort, {"precession": closeness, "action": effort}

    def is_terminal(self, state, memory):
        return self.nodal_frame(state)[0] > self.fall_inclination

    def task_info(self, state, memory, terminated):
        o = self.observe(state)
        theta = self.nodal_frame(state)[0]
        success = (np.abs(theta - self.target_inclination) < np.radians(2.0)) & (np.hypot(o[..., 1], o[..., 2]) < 0.15)
        # the energy, L_z and w3 are in info as the invariants
        return {"inclination": theta, "is_success": success & ~terminated}

    def compiled_step(self):
        if fast_path.numba is None or not self.system.symmetric or not self.hooks_as_in(HeavyTopEnv, *self.compiled_helpers):
            return None
        from mech_envs.envs import rigid_body_fast

        s = self.system
        return CompiledStep(rigid_body_fast.heavy_top_step, rigid_body_fast.heavy_top_begin,
                            [*s.inertia, s.mgR, self.max_torque, self.dt, self.substeps, self.target_inclination, self.theta_scale,
                             self.rate_scale, self.spin_rate, self.fall_inclination, self.action_cost, self._observation_bound()],
                            HEAVY_TOP_LAYOUT)

    def render_frame(self, state):
        return draw_top(state, self.system.com_distance, radius=0.025, angular_momentum=self.system.angular_momentum(state))


_TOP_INVARIANTS = ("energy", "angular_momentum_z", "spin")
HEAVY_TOP_LAYOUT = Layout(memory=(), start=[(name, 1) for name in _TOP_INVARIANTS], terms=("precession", "action"),
                          info=[(name, 1, float) for name in _TOP_INVARIANTS] + [(f"{name}_drift", 1, float) for name in _TOP_INVARIANTS]
                          + [("inclination", 1, float), ("is_success", 1, bool)], observation_dim=4)
