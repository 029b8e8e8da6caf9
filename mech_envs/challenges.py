"""Challenges written once for every task: what corrupts an episode step by step, and its presets.

``challenge="easy" | "medium" | "hard"`` on any id (``"none"``, the default, is the v0 task bit for
bit) switches on, in the spirit of dm_control's Real-World RL suite (Dulac-Arnold et al. 2020):

=========================  =================================================================
knob                        what it does each step, per row
=========================  =================================================================
``observation_noise``       Gaussian noise on each observation entry, σ a fraction of the
                            entry's scale (its observation-space bound)
``dropped_observations``    the probability that an entry reads 0 this step
``stuck_observations``      the probability that an entry repeats its previous reading
``action_noise``            Gaussian noise on each action component (action units, before the
                            actuator's clip to [-1, 1])
``action_delay``            the agent's action reaches the actuator this many steps late
                            (zeros before the first)
``actuator_failure``        the probability that the actuator fails this step (a missed thrust,
                            as Zavoli & Federici 2021 model it): it delivers nothing for a
                            number of steps drawn uniformly in ``failure_steps``
``disturbance``             an external push in action units, Gaussian with this σ per
                            component, held for ``disturbance_steps`` steps on average: the
                            control formula feels it, the reward's action cost does not
``parameter_drift``         a slow random walk of the randomised scalar arguments found in the
                            record as themselves: ``p = p0 exp(σ W)``, W a walk of unit steps
=========================  =================================================================

and each task's own ``challenge_ranges`` (randomised physics that make sense for it; the
``randomize`` given with a challenge overrides them by name).  The agent sees the corrupted
observation; ``info["true_observation"]`` holds the uncorrupted one (for asymmetric actor-critics).

The randomness is a counter-based stream per row (SplitMix64 of the row's key, its step count and
the draw's place): the key is drawn from the episode's own generator at reset, after everything else
the episode draws, so sub-env *i* of ``reset(seed=s)`` replays ``gym.make(id).reset(seed=s + i)`` bit
for bit, and a batch of any size costs a few compiled loops a step, not a generator call per row.
"Gaussian" above means the standard normal's quantile function tabulated at 4097 points and
interpolated at a 32-bit uniform: a normal truncated at ±3.67 σ (P(|z| > 3.67) = 2.4e-4 for the
true one), ten times cheaper than Box–Muller's logarithm and cosine, which cost more than the step.  :class:`Channel` is the one implementation, run by the single env and by the vector envs alike.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from mech_envs import validation
from mech_envs.fast import inline, njit

PRESET_NAMES = ("none", "easy", "medium", "hard")


@dataclasses.dataclass(frozen=True)
class Challenge:
    """The knobs (module docstring); all off by default."""

    observation_noise: float = 0.0
    dropped_observations: float = 0.0
    stuck_observations: float = 0.0
    action_noise: float = 0.0
    action_delay: int = 0
    actuator_failure: float = 0.0
    failure_steps: tuple[int, int] = (10, 50)
    disturbance: float = 0.0
    disturbance_steps: int = 20
    parameter_drift: float = 0.0

    def __post_init__(self):
        for name in ("observation_noise", "action_noise", "disturbance", "parameter_drift"):
            validation.in_range(f"challenge {name}", getattr(self, name), 0.0, 10.0)
        for name in ("dropped_observations", "stuck_observations", "actuator_failure"):
            validation.in_range(f"challenge {name}", getattr(self, name), 0.0, 1.0)
        validation.integer(0, 1000)("challenge action_delay", self.action_delay)
        validation.integer(1, 10**6)("challenge disturbance_steps", self.disturbance_steps)
        low, high = (
            validation.integer(1, 10**6)("challenge failure_steps", v) for v in self.failure_steps
        )
        if low > high:
            raise ValueError(f"challenge failure_steps: {low} > {high}")

    @property
    def active(self) -> bool:
        return self != Challenge(
            failure_steps=self.failure_steps, disturbance_steps=self.disturbance_steps
        )

    @property
    def corrupts_observations(self) -> bool:
        return bool(self.observation_noise or self.dropped_observations or self.stuck_observations)


#: the presets' knobs (the tasks add their randomised physics, ``MechEnv.challenge_ranges``)
PRESETS = {
    "none": Challenge(),
    # observation noise is a fraction of each entry's observation-space bound (a clip limit, often
    # twice the entry's typical size): 0.02 of it is already 4 % of a spin rate
    "easy": Challenge(observation_noise=0.0025, action_noise=0.01),
    "medium": Challenge(
        observation_noise=0.005,
        dropped_observations=0.01,
        stuck_observations=0.01,
        action_noise=0.03,
        action_delay=1,
        actuator_failure=0.002,
        failure_steps=(5, 20),
        disturbance=0.05,
    ),
    "hard": Challenge(
        observation_noise=0.01,
        dropped_observations=0.05,
        stuck_observations=0.05,
        action_noise=0.1,
        action_delay=2,
        actuator_failure=0.005,
        failure_steps=(10, 50),
        disturbance=0.1,
        parameter_drift=0.002,
    ),
}


def around(value, *fractions) -> dict[str, tuple]:
    """Ranges ``value (1 ± f)`` for the presets easy, medium, hard, one fraction each (a task's
    ``challenge_ranges`` entry: ``{"mass": around(1.0, 0.05, 0.1, 0.2)}`` reads "±5 %, ±10 %, ±20 %")."""
    v = np.asarray(value, dtype=np.float64)
    shown = (lambda x: float(x)) if v.ndim == 0 else (lambda x: tuple(x.tolist()))
    return {
        name: (shown(v * (1 - f)), shown(v * (1 + f)))
        for name, f in zip(PRESET_NAMES[1:], fractions)
    }


def presets(**per_argument) -> dict[str, dict]:
    """A task's ``challenge_ranges`` from ``argument=around(...)`` (or ``{preset: (low, high)}``)."""
    out = {name: {} for name in PRESET_NAMES[1:]}
    for argument, ranges in per_argument.items():
        for name, pair in ranges.items():
            out[name][argument] = pair
    return out


def resolve(challenge) -> tuple[str, Challenge]:
    """``challenge=`` as (preset name, knobs): a preset's name, or a dict of knobs (over ``"none"``,
    or over the preset named by its ``"preset"`` key)."""
    if isinstance(challenge, str):
        validation.one_of("challenge", challenge, PRESET_NAMES)
        return challenge, PRESETS[challenge]
    if isinstance(challenge, Challenge):
        return "custom", challenge
    if not isinstance(challenge, Mapping):
        raise TypeError(
            f"challenge must be one of {list(PRESET_NAMES)} or a dict of knobs, got {validation.shown(challenge)}"
        )
    knobs = dict(challenge)
    base = knobs.pop("preset", "none")
    validation.one_of('challenge["preset"]', base, PRESET_NAMES)
    fields = {f.name for f in dataclasses.fields(Challenge)}
    unknown = sorted(set(knobs) - fields)
    if unknown:
        raise ValueError(f"challenge: unknown knobs {unknown}; the knobs are {sorted(fields)}")
    return "custom", dataclasses.replace(PRESETS[base], **knobs)


# ----- the per-row random stream -----------------------------------------------------------------
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(k) for k in (30, 27, 31, 11))
#: the draws of one step, by purpose (each its own place in the stream)
_PLACES = {
    name: k
    for k, name in enumerate(
        ("obs", "drop", "stuck", "act", "fail", "fail_len", "push", "push_new", "drift", "shown")
    )
}
_WIDTH = 64  # places per purpose: a component index lies below it
_PURPOSES = len(_PLACES)
_ACT, _FAIL, _PUSH_NEW, _PUSH, _STUCK = (
    _PLACES[name] for name in ("act", "fail", "push_new", "push", "stuck")
)


def _hash(key, count, place, j):
    """SplitMix64's finaliser of draw ``j`` at ``place`` in step ``count`` of the stream ``key``."""
    z = (
        key
        + ((count * np.uint64(_WIDTH * _PURPOSES) + np.uint64(place * _WIDTH)) + np.uint64(j))
        * _GOLDEN
    )
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


def _uniform_at(key, count, place, j):
    """A uniform in [0, 1) (53 bits): draw ``j`` at ``place``."""
    return np.float64(_hash(key, count, place, j) >> _S11) * (1.0 / 9007199254740992.0)


def _normal_table(bins: int) -> np.ndarray:
    """The standard normal's quantile function at the ``bins + 1`` points ``(k + ½)/(bins + 1)``
    (statistics.NormalDist's): a draw interpolates it linearly at a uniform."""
    from statistics import NormalDist

    unit = NormalDist()
    return np.array([unit.inv_cdf((k + 0.5) / (bins + 1)) for k in range(bins + 1)])


_BINS = 4096
_QUANTILES = _normal_table(_BINS)  # ±3.67 at the ends: the draws are a normal truncated there
_S32, _S20 = np.uint64(32), np.uint64(20)
_LOW32, _LOW20 = np.uint64(0xFFFFFFFF), np.uint64(0xFFFFF)


def _normal_at(key, count, place, j):
    """A standard normal draw ``j`` at ``place``: two from each 64-bit hash (its halves), each the
    tabulated quantile function at a 32-bit uniform (12 bits pick the bin, 20 interpolate): no
    logarithm or cosine per draw, which would cost more than the whole step."""
    z = _hash(key, count, place, j // 2)
    half = (z >> _S32) if j % 2 == 0 else (z & _LOW32)
    k = int(half >> _S20)
    t = np.float64(half & _LOW20) * (1.0 / 1048576.0)
    return _QUANTILES[k] + t * (_QUANTILES[k + 1] - _QUANTILES[k])


_hash, _uniform_at, _normal_at = inline(_hash), inline(_uniform_at), inline(_normal_at)


def _gaussian_rows(key, count, place, width, out):
    """``out`` (B, width): standard normal draws (:func:`_normal_at`) of rows with ``key`` (B,) at
    step ``count`` (B,), for ``place``."""
    for r in range(key.shape[0]):
        for j in range(width):
            out[r, j] = _normal_at(key[r], count[r], place, j)
    return out


def _act_rows(
    key,
    count,
    actions,
    delayed,
    failing,
    push,
    noise,
    failure,
    fail_low,
    fail_high,
    disturbance,
    renew,
    out,
):
    """:meth:`Channel.act` on every row, in place on the row's ``delayed`` (B, k, m), ``failing``
    (B,) and ``push`` (B, m); ``out`` (B, m) the delivered actions."""
    m, k = actions.shape[1], delayed.shape[1]
    for r in range(key.shape[0]):
        kr, cr = key[r], count[r]
        for j in range(m):
            if k:
                out[r, j] = delayed[r, 0, j]
                for i in range(k - 1):
                    delayed[r, i, j] = delayed[r, i + 1, j]
                delayed[r, k - 1, j] = actions[r, j]
            else:
                out[r, j] = actions[r, j]
            if noise:
                out[r, j] += noise * _normal_at(kr, cr, _ACT, j)
        if failure:
            if failing[r] == 0 and _uniform_at(kr, cr, _FAIL, 0) < failure:
                span = fail_high - fail_low + 1
                failing[r] = fail_low + int(np.floor(span * _uniform_at(kr, cr, _FAIL, 1)))
            if failing[r] > 0:
                for j in range(m):
                    out[r, j] = 0.0
                failing[r] -= 1
        if disturbance and (cr == 0 or _uniform_at(kr, cr, _PUSH_NEW, 0) < renew):
            for j in range(m):
                push[r, j] = disturbance * _normal_at(kr, cr, _PUSH, j)
    return out


def _observe_rows(
    key, count, place, observations, last, scale, low, high, noise, stuck, dropped, out
):
    """:meth:`Channel.observe` on every row (``stuck`` and ``dropped`` 0 at a start), clipped to
    ``[low, high]``; ``last`` (B, d) becomes the observations shown."""
    d = observations.shape[1]
    for r in range(key.shape[0]):
        kr, cr = key[r], count[r]
        for j in range(d):
            value = np.float64(observations[r, j])
            if noise:
                value += noise * scale[j] * _normal_at(kr, cr, place, j)
            if stuck and _uniform_at(kr, cr, _STUCK, j) < stuck:
                value = last[r, j]
            if dropped and _uniform_at(kr, cr, _STUCK, d + j) < dropped:
                value = 0.0
            out[r, j] = min(max(value, low[j]), high[j])
            last[r, j] = out[r, j]
    return out


# compiled where numba is (a step's draws for 4096 rows in tens of µs; numpy's uint64 arrays took
# milliseconds), the same loops in Python without it; one process uses one of the two throughout
_gaussian_rows = njit(_gaussian_rows)
_act_rows, _observe_rows = njit(_act_rows), njit(_observe_rows)


def _gaussian(key, count, place, width) -> np.ndarray:
    """(B, width) draws of a standard normal truncated at ±3.67 (module docstring)."""
    with np.errstate(over="ignore"):
        return _gaussian_rows(key, count, place, width, np.empty((key.shape[0], width)))


class Channel:
    """The challenge's state of ``rows`` episodes (B = 1 for the single env), stepped with them.

    ``space`` is the observation space (its bounds are the entries' scales, and what a corrupted
    observation is clipped to); ``drift_slots`` the record slots that drift."""

    def __init__(self, challenge: Challenge, rows: int, action_dim: int, space, drift_slots=()):
        self.challenge, self.rows, self.action_dim = challenge, rows, action_dim
        self.low = space.low.astype(np.float64)
        self.high = space.high.astype(np.float64)
        bound = np.maximum(np.abs(space.low), np.abs(space.high)).astype(np.float64)
        self.scale = np.where(np.isfinite(bound), bound, 1.0)
        self.drift_slots = np.asarray(drift_slots, dtype=np.intp)
        self.key = np.zeros(rows, dtype=np.uint64)
        self.count = np.zeros(rows, dtype=np.uint64)
        self.delayed = np.zeros((rows, challenge.action_delay, action_dim))
        self.failing = np.zeros(rows, dtype=np.int64)  # steps of failure left
        self.push = np.zeros((rows, action_dim))
        self.last = np.zeros((rows, self.scale.size))  # the latest observation shown
        self.walk = np.zeros((rows, self.drift_slots.size))
        self.base = np.zeros((self.drift_slots.size, rows))  # the drifting slots at reset

    def start(self, rows, rngs, parameters=None) -> None:
        """New episodes in ``rows``: each key drawn from its episode's generator (last of all its
        draws), the delays, failures, pushes and drifts cleared; ``parameters`` (P, B) the record."""
        rows = np.asarray(rows, dtype=np.intp)
        # one raw 64-bit draw of each generator (a tenth of rng.integers' cost, a row at a reset)
        self.key[rows] = [rng.bit_generator.random_raw() for rng in rngs]
        self.count[rows] = 0
        self.delayed[rows] = 0.0
        self.failing[rows] = 0
        self.push[rows] = 0.0
        self.walk[rows] = 0.0
        if parameters is not None and self.drift_slots.size:
            self.base[:, rows] = parameters[self.drift_slots][:, rows]

    def shown(self, rows, observations) -> np.ndarray:
        """What ``rows`` show at their start (float32 (k, d)): the observation with its noise (no
        drop or stick: there is no previous reading)."""
        rows = np.asarray(rows, dtype=np.intp)
        c = self.challenge
        last = np.empty((rows.size, self.scale.size))
        out = np.empty((rows.size, self.scale.size), dtype=np.float32)
        _observe_rows(
            self.key[rows],
            self.count[rows],
            _PLACES["shown"],
            observations,
            last,
            self.scale,
            self.low,
            self.high,
            c.observation_noise,
            0.0,
            0.0,
            out,
        )
        self.last[rows] = last
        return out

    def act(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The actions (B, m) the actuator delivers this step, and the disturbance push (B, m), or
        None without one."""
        c = self.challenge
        low, high = c.failure_steps
        out = np.empty_like(actions, dtype=np.float64)
        _act_rows(
            self.key,
            self.count,
            np.asarray(actions, dtype=np.float64),
            self.delayed,
            self.failing,
            self.push,
            c.action_noise,
            c.actuator_failure,
            low,
            high,
            c.disturbance,
            1.0 / c.disturbance_steps,
            out,
        )
        return out, (self.push if c.disturbance else None)

    def observe(self, observations: np.ndarray) -> np.ndarray:
        """The observations (B, d) the agent sees this step (after :meth:`act` and the step), float32
        within the observation space."""
        c = self.challenge
        out = np.empty(observations.shape, dtype=np.float32)
        _observe_rows(
            self.key,
            self.count,
            _PLACES["obs"],
            observations,
            self.last,
            self.scale,
            self.low,
            self.high,
            c.observation_noise,
            c.stuck_observations,
            c.dropped_observations,
            out,
        )
        return out

    def drift(self, parameters: np.ndarray) -> None:
        """One step of the drifting slots of ``parameters`` (P, B), in place."""
        c = self.challenge
        if c.parameter_drift and self.drift_slots.size:
            self.walk += _gaussian(self.key, self.count, _PLACES["drift"], self.drift_slots.size)
            parameters[self.drift_slots] = self.base * np.exp(c.parameter_drift * self.walk.T)

    def advance(self) -> None:
        """After a step: every row one further in its stream."""
        self.count += np.uint64(1)
