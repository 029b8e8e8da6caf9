"""The reference of KeplerRendezvous-v0: Zavoli & Federici's Earth-Mars rendezvous solved by direct
multiple shooting (CasADi and IPOPT), and the published figures it is held to.

The problem (Zavoli & Federici, JGCD 44(8) 2021, doi 10.2514/1.G005794; their data are
``missions/Earth_Mars.dat`` of github.com/LorenzoFederici/RobustTrajectoryDesignbyRL): maximise the
final mass of a 1000 kg craft with a 0.5 N, 2000 s engine flying from the Earth's state to Mars's
in the fixed time ``TIME_OF_FLIGHT`` (units of :mod:`mech_envs.systems.low_thrust`: AU, μ_sun = 1,
one year / 2π).  Their indirect-method optimum arrives with ``PUBLISHED_OPTIMUM_KG`` = 599.97 kg
(final mass fraction 0.59997121); their PPO agent, on an impulsive (Sims-Flanagan) model of 40
segments with the terminal constraint met to 10⁻³, reached ``PUBLISHED_RL_KG`` = 600.23 kg.

:func:`solve` discretises the thrust as the env does: ``segments`` equal segments of constant thrust
``T = T_max u_k`` (``|u_k| <= 1``), each integrated by ``substeps`` RK4 steps of the very equations
the env integrates (:func:`~mech_envs.systems.low_thrust.rocket_rates`).  The mass flow ``|T|/c``
is not smooth at zero thrust, so the throttle ``s_k = |u_k|`` is a variable of its own with
``|u_k|² <= s_k² , 0 <= s_k <= 1`` (tight at an optimum: thrust below the throttle wastes mass).

What it finds (``benchmarks/rendezvous_reference.py``, which prints it and stores the 40-segment
solutions in :mod:`mech_envs.systems.rendezvous_solution` for the env's controller): 603.456 kg on the env's
40 segments (2-5 s), 603.917 kg on 400 segments of one RK4 step (15-20 s; the continuous optimum to
~0.01 kg), each flown again by SciPy's DOP853 to Mars's state within 6·10⁻⁷ (603.453 and
603.913 kg with the mass flow of ``|u_k|``).  That is 0.58 % and 0.66 % *more* than the published
optimum, not the 0.5 % band around it that was asked for: with these equations and constants (the
mass flow of their data's first segment is ``T_max / c`` to 10⁻⁶, tests/test_kepler_rendezvous.py)
599.97 kg is a feasible final mass but not the optimum.  The thrust of their trajectory,
differentiated from ``Earth_Mars.dat`` and flown here bang-bang by DOP853 (a check made once, on
their file, not shipped), reaches Mars to 3·10⁻³ with ≈ 600.5 kg; its structure is one burn of
~2.2 time units, a coast and a final burn, where the optimum found here splits the first burn
with a short coast near 0.7 time units; the solver started from their trajectory converges to the
same 603.456 kg as from :func:`initial_guess`.  Their PPO's 600.23 kg, above their own optimum,
fits: it is not the optimum either.

CasADi is needed only to solve again (``pip install mech_envs[reference]``); the stored solution
is plain numbers.
"""

from __future__ import annotations

import numpy as np

from mech_envs.systems.low_thrust import exhaust_speed_unit, rocket_rates, thrust_unit

#: Earth_Mars.dat's first and last rows: (r, v) in AU and AU per time unit, μ_sun = 1
START = (-0.94050597, -0.34501610, 0.00000655, 0.32817739, -0.94271519, 0.00001456)
TARGET = (-1.15429151, 1.18288422, 0.05313444, -0.55154179, -0.49893452, 0.00309385)
#: the time of flight in time units (348.79 days)
TIME_OF_FLIGHT = 5.99979199
#: the published final masses, kg: the indirect optimum (fraction 0.59997121 of 1000 kg) and PPO's
PUBLISHED_OPTIMUM_KG = 599.97
PUBLISHED_RL_KG = 600.23


def initial_guess(segments: int, start=START, target=TARGET):
    """States (N + 1, 7) and controls (N, 3) to start the solver from: the radius, polar angle and
    height interpolated from start to target (counter-clockwise), circular speed, mass 1 -> 0.6."""
    r0, rf = np.asarray(start[:3]), np.asarray(target[:3])
    s = np.linspace(0.0, 1.0, segments + 1)
    a0, af = np.arctan2(r0[1], r0[0]), np.arctan2(rf[1], rf[0])
    af = af + 2 * np.pi * (af < a0)
    rho = np.hypot(r0[0], r0[1]) * (1 - s) + np.hypot(rf[0], rf[1]) * s
    angle, z = a0 * (1 - s) + af * s, r0[2] * (1 - s) + rf[2] * s
    speed = 1.0 / np.sqrt(rho)
    states = np.stack(
        [
            rho * np.cos(angle),
            rho * np.sin(angle),
            z,
            -speed * np.sin(angle),
            speed * np.cos(angle),
            np.zeros_like(s),
            1.0 - 0.4 * s,
        ],
        axis=1,
    )
    along = np.stack([-np.sin(angle[:-1]), np.cos(angle[:-1]), np.zeros(segments)], axis=1)
    return states, 0.5 * along


def solve(
    segments: int = 40,
    substeps: int = 10,
    thrust_n: float = 0.5,
    specific_impulse_s: float = 2000.0,
    initial_mass_kg: float = 1000.0,
    start=START,
    target=TARGET,
    time_of_flight: float = TIME_OF_FLIGHT,
    guess=None,
    tolerance: float = 1e-10,
    verbose: bool = False,
) -> dict:
    """The mass-optimal rendezvous on ``segments`` segments of constant thrust (module docstring).

    Returns ``controls`` (N, 3): ``u_k = T_k / T_max``, the env's actions; ``states`` (N + 1, 7)
    at the segments' ends (r, v, m / m0); ``final_mass_kg``; IPOPT's ``status``; the ``defect``:
    the largest mismatch of the multiple-shooting continuity and the terminal constraints."""
    import casadi

    if hasattr(casadi.GlobalOptions, "setNumpyMode"):  # rocket_rates' np.sqrt on symbols, as before
        casadi.GlobalOptions.setNumpyMode(-1)
    thrust, c = thrust_unit(thrust_n, initial_mass_kg), exhaust_speed_unit(specific_impulse_s)
    h = time_of_flight / segments / substeps
    x, u = casadi.SX.sym("x", 7), casadi.SX.sym("u", 3)

    def f(state, force):
        return casadi.vertcat(*rocket_rates(*casadi.vertsplit(state), *force, 1.0, c))

    # the RK4 of the drivers (mech_envs.integrators.rk4), with the throttle s as the thrust's size
    s = casadi.SX.sym("s")
    force = [thrust * u[0], thrust * u[1], thrust * u[2]]

    def g(state):
        d = f(state, force)
        return casadi.vertcat(d[:6], -thrust * s / c)

    y = x
    for _ in range(substeps):
        k1 = g(y)
        k2 = g(y + 0.5 * h * k1)
        k3 = g(y + 0.5 * h * k2)
        k4 = g(y + h * k3)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    segment = casadi.Function("segment", [x, u, s], [y])

    opti = casadi.Opti()
    X, U, S = opti.variable(7, segments + 1), opti.variable(3, segments), opti.variable(segments)
    opti.minimize(-X[6, -1])
    opti.subject_to(X[:, 0] == casadi.DM([*start, 1.0]))
    opti.subject_to(X[:6, -1] == casadi.DM(list(target)))
    for k in range(segments):
        opti.subject_to(X[:, k + 1] == segment(X[:, k], U[:, k], S[k]))
        opti.subject_to(casadi.sumsqr(U[:, k]) <= S[k] * S[k])
    opti.subject_to(opti.bounded(0.0, S, 1.0))
    states, controls = guess if guess is not None else initial_guess(segments, start, target)
    opti.set_initial(X, np.asarray(states).T)
    opti.set_initial(U, np.asarray(controls).T)
    opti.set_initial(S, np.linalg.norm(controls, axis=1) + 1e-3)
    opti.solver(
        "ipopt",
        {"print_time": verbose},
        {
            "tol": tolerance,
            "constr_viol_tol": tolerance,
            "max_iter": 3000,
            "print_level": 5 if verbose else 0,
        },
    )
    try:
        solution = opti.solve()
        status = "solved"
    except RuntimeError:  # not converged: report the last iterate
        solution, status = opti.debug, "not solved"
    xs, us = np.array(solution.value(X)).T, np.array(solution.value(U)).T
    ss = np.array(solution.value(S)).reshape(-1)
    # the defect of the env's own dynamics: |T| for the mass flow, not the throttle variable
    flown = [
        np.array(segment(xs[k], us[k], np.linalg.norm(us[k]))).ravel() for k in range(segments)
    ]
    defect = max(
        float(np.max(np.abs(np.array(flown) - xs[1:]))),
        float(np.max(np.abs(xs[-1, :6] - np.asarray(target)))),
    )
    return {
        "controls": us,
        "throttle": ss,
        "states": xs,
        "final_mass_kg": float(xs[-1, 6] * initial_mass_kg),
        "status": status,
        "defect": defect,
        "segments": segments,
        "substeps": substeps,
    }


def refined(solution: dict, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """An initial guess on ``segments`` segments (a multiple of the solution's) from a solution:
    each segment's control repeated, the states interpolated linearly between its nodes."""
    n = solution["segments"]
    factor = segments // n
    if factor * n != segments:
        raise ValueError(f"segments must be a multiple of {n}, got {segments}")
    old = np.linspace(0.0, 1.0, n + 1)
    new = np.linspace(0.0, 1.0, segments + 1)
    states = np.stack([np.interp(new, old, column) for column in solution["states"].T], axis=1)
    return states, np.repeat(solution["controls"], factor, axis=0)
