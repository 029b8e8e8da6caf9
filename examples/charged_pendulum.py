"""A charged spherical pendulum in a uniform magnetic field, from T, V and a velocity-dependent
potential U, registered as a compiled env.

A bob of mass m and charge e on a rod of length l, θ from the downward vertical and φ about it, in
gravity g and the field ``B = B ẑ``.  The Lorentz force ``e v × B`` has the velocity-dependent
potential ``U = -e v·A`` with ``A = ½ B × r`` (Goldstein §1.5), so ``L = T - V - U`` with
``v·A = ½ B l² sin²θ φ'``.  φ is cyclic: its canonical momentum
``p_φ = m l² sin²θ φ' + ½ e B l² sin²θ`` (not the mechanical ``m l² sin²θ φ'``) is conserved.
tests/test_hamiltonian.py integrates Newton's ``m r'' = -m g ẑ + e v × B + λ r`` beside it.

The task: a torque on θ alone (so p_φ stays conserved, an invariant of every step) raises the
circling bob from θ ≈ 0.5 to the cone θ* = 1 and holds it there.

    python examples/charged_pendulum.py --timesteps 100000
"""

import argparse

import sympy as sp

from mech_envs.lagrangian import HamiltonianModel, LagrangianModel, register

ENV_ID = "examples/ChargedSphericalPendulum-v0"
t = sp.symbols("t")
m, l, g = sp.symbols("m l g", positive=True)
e, B = sp.symbols("e B", real=True)  # charge and field: either sign
theta, phi = sp.Function("theta")(t), sp.Function("phi")(t)
p_theta, p_phi = sp.Function("p_theta")(t), sp.Function("p_phi")(t)
PARAMETERS = {m: 1.0, l: 1.0, g: 9.81, e: 1.0, B: 2.0}  # cyclotron rate e B / m = 2 s⁻¹


def bob():
    """The bob's position r and the vector potential A = ½ B × r of the uniform field B ẑ."""
    r = sp.Matrix(
        [l * sp.sin(theta) * sp.cos(phi), l * sp.sin(theta) * sp.sin(phi), -l * sp.cos(theta)]
    )
    A = sp.Matrix([-B * r[1] / 2, B * r[0] / 2, 0])
    return r, A


def model() -> LagrangianModel:
    r, A = bob()
    v = r.diff(t)
    T = m * v.dot(v) / 2
    V = m * g * r[2]
    U = -e * v.dot(A)  # the Lorentz force's velocity-dependent potential (no electric field)
    return LagrangianModel(T=T, V=V, coordinates=[theta, phi], time=t, U=U)


def hamiltonian_model() -> HamiltonianModel:
    """The same system from its Hamiltonian, ``|p - e A|² / 2m + V`` in spherical coordinates."""
    rho2 = l**2 * sp.sin(theta) ** 2
    H = (
        p_theta**2 / (2 * m * l**2)
        + (p_phi - e * B * rho2 / 2) ** 2 / (2 * m * rho2)
        - m * g * l * sp.cos(theta)
    )
    return HamiltonianModel(H, [theta, phi], [p_theta, p_phi], t)


def arguments() -> dict:
    """The env's arguments: registered by this function's name, so the spec is JSON."""
    return dict(
        model=model(),
        parameters=PARAMETERS,
        actuated=[theta],
        max_force=15.0,
        angular=[theta, phi],
        target=[1.0, 0.0, 0.0, 0.0],
        state_cost=[1.0, 0.0, 0.1, 0.0],
        initial_state=[0.5, 0.0, 0.0, 2.0],
        initial_noise=[0.1, 3.14, 0.2, 0.5],
        bounds={theta: (0.05, 3.0)},  # off the poles, where (θ, φ) are singular
        velocity_scale=5.0,
        dt=0.05,
        substeps=5,
        success_tolerance=[0.05, 100.0, 0.1, 100.0],
    )


def register_env() -> None:
    register(ENV_ID, f"{__name__}:arguments", max_episode_steps=200)


register_env()

if __name__ == "__main__":
    from examples.train_user_env import train_and_compare

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000)
    train_and_compare(ENV_ID, parser.parse_args().timesteps)
