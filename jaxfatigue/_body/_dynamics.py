"""Inverse dynamics of the two-body arm from its Lagrangian, by automatic differentiation."""

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._anthropometry import Arm
from ._kinematics import jacobian

GRAVITY = 9.81  # m/s², along −z (MODEL.md)


def _points(q, arm: Arm):
    """Positions `[x, z]` of the upper-arm CoM, forearm+hand CoM and hand point."""
    s1 = jnp.stack([jnp.sin(q[0]), -jnp.cos(q[0])])
    s12 = jnp.stack([jnp.sin(q[0] + q[1]), -jnp.cos(q[0] + q[1])])
    elbow = arm.upper_length * s1
    return arm.upper_com * s1, elbow + arm.fore_com * s12, elbow + arm.fore_length * s12


def kinetic_energy(
    q: Float[ArrayLike, "2"], qd: Float[ArrayLike, "2"], arm: Arm, tool_mass=0.0
) -> Float[Array, ""]:
    """Kinetic energy E (J) of upper arm, forearm + hand and the point-mass tool.

    **Arguments:** joint angles `q` (rad) and velocities `qd` (rad/s), `(2,)` each; the
    [`jaxfatigue.Arm`][]; `tool_mass` (kg) at the hand point.
    """
    q, qd = jnp.asarray(q, dtype=float), jnp.asarray(qd, dtype=float)
    _, (vu, vf, vh) = jax.jvp(lambda x: _points(x, arm), (q,), (qd,))
    return 0.5 * (
        arm.upper_mass * vu @ vu
        + arm.fore_mass * vf @ vf
        + tool_mass * vh @ vh
        + arm.upper_inertia * qd[0] ** 2
        + arm.fore_inertia * (qd[0] + qd[1]) ** 2
    )


def potential_energy(q: Float[ArrayLike, "2"], arm: Arm, tool_mass=0.0) -> Float[Array, ""]:
    """Gravitational potential energy U (J), zero at shoulder height."""
    pu, pf, ph = _points(jnp.asarray(q), arm)
    return GRAVITY * (arm.upper_mass * pu[1] + arm.fore_mass * pf[1] + tool_mass * ph[1])


def lagrangian(
    q: Float[ArrayLike, "2"], qd: Float[ArrayLike, "2"], arm: Arm, tool_mass=0.0
) -> Float[Array, ""]:
    """The Lagrangian L = E − U (J) of arm and tool."""
    return kinetic_energy(q, qd, arm, tool_mass) - potential_energy(q, arm, tool_mass)


def inverse_dynamics(
    q: Float[ArrayLike, "2"],
    qd: Float[ArrayLike, "2"],
    qdd: Float[ArrayLike, "2"],
    arm: Arm,
    *,
    tool_mass: Float[ArrayLike, ""] = 0.0,
    hand_force: Float[ArrayLike, "2"] | None = None,
) -> Float[Array, "2"]:
    """Joint torques the muscles must produce, `Γ = d/dt ∂L/∂q̇ − ∂L/∂q + Jᵀ F`.

    The Lagrangian terms are derived by automatic differentiation (`d/dt ∂L/∂q̇` is the
    Jacobian-vector product of `∂L/∂q̇` along `(q̇, q̈)`).

    **Arguments:**

    - `q`, `qd`, `qdd`: joint angles (rad), velocities (rad/s), accelerations (rad/s²),
      `(2,)` each, ordered `[theta_s, theta_e]`.
    - `arm`: the [`jaxfatigue.Arm`][].
    - `tool_mass`: point mass at the hand point, kg (keyword-only).
    - `hand_force`: force `[Fx, Fz]` (N) the hand applies **on the environment**
      (keyword-only; default none).

    **Returns:** `[Γ_s, Γ_e]`, N·m, flexion positive.

    **References:** W. Khalil, E. Dombre, *Modeling, Identification and Control of Robots*,
    Butterworth-Heinemann 2002, ch. 9. doi:10.1016/B978-190399666-9/50009-9
    """
    q, qd, qdd = (jnp.asarray(x, dtype=float) for x in (q, qd, qdd))
    dl_dqd = jax.grad(lagrangian, argnums=1)
    dl_dq = jax.grad(lagrangian, argnums=0)
    _, ddt_dl_dqd = jax.jvp(lambda a, b: dl_dqd(a, b, arm, tool_mass), (q, qd), (qd, qdd))
    tau = ddt_dl_dqd - dl_dq(q, qd, arm, tool_mass)
    if hand_force is not None:
        tau = tau + jacobian(q, arm).T @ jnp.asarray(hand_force)
    return tau


def closed_form_dynamics(
    q: Float[ArrayLike, "2"],
    qd: Float[ArrayLike, "2"],
    qdd: Float[ArrayLike, "2"],
    arm: Arm,
    *,
    tool_mass: Float[ArrayLike, ""] = 0.0,
    hand_force: Float[ArrayLike, "2"] | None = None,
) -> Float[Array, "2"]:
    """The same torques as [`jaxfatigue.body.inverse_dynamics`][], `Γ = M(q) q̈ + C(q, q̇) + G(q)
    + Jᵀ F`, from the textbook two-link terms written out (about half the floating-point work
    of the autodiff form; the sweeps' fast path uses it, and the tests check that both agree).

    Arguments, returns and units as [`jaxfatigue.body.inverse_dynamics`][].

    **References:** W. Khalil, E. Dombre, *Modeling, Identification and Control of Robots*,
    Butterworth-Heinemann 2002, ch. 9. doi:10.1016/B978-190399666-9/50009-9
    """
    q, qd, qdd = (jnp.asarray(x, dtype=float) for x in (q, qd, qdd))
    trig = (jnp.sin(q[0]), jnp.cos(q[0]), jnp.sin(q[1]), jnp.cos(q[1]))
    trig = (*trig, jnp.sin(q[0] + q[1]), jnp.cos(q[0] + q[1]))
    force = (0.0, 0.0) if hand_force is None else (hand_force[0], hand_force[1])
    return two_link_torques(trig, qd, qdd, arm, tool_mass, force)


def two_link_torques(trig, qd, qdd, arm: Arm, tool_mass, force) -> Float[Array, "2"]:
    """The textbook two-link terms of [`jaxfatigue.body.closed_form_dynamics`][] from the sines and
    cosines `trig = (sin θs, cos θs, sin θe, cos θe, sin(θs+θe), cos(θs+θe))`, however they
    were obtained (the fast path forms them without trigonometric functions); `qd`, `qdd`
    `(2,)` rad/s, rad/s² (arrays, or pairs of scalars); `tool_mass` kg; `force = (Fx, Fz)` N
    at the hand. Returns `[Γs, Γe]` (N·m)."""
    s1, c1, s2, c2, s12, c12 = trig
    lu, lf, mt = arm.upper_length, arm.fore_length, tool_mass
    mf, cf = arm.fore_mass, arm.fore_com
    w = mf * cf + mt * lf  # first moment of forearm + tool about the elbow
    m22 = arm.fore_inertia + mf * cf**2 + mt * lf**2
    m12 = m22 + lu * w * c2
    m11 = arm.upper_inertia + arm.upper_mass * arm.upper_com**2 + (mf + mt) * lu**2
    m11 = m11 + m22 + 2 * lu * w * c2
    h = lu * w * s2
    tau_s = m11 * qdd[0] + m12 * qdd[1] - h * (2 * qd[0] * qd[1] + qd[1] ** 2)
    tau_e = m12 * qdd[0] + m22 * qdd[1] + h * qd[0] ** 2
    w1 = arm.upper_mass * arm.upper_com + (mf + mt) * lu
    tau_s = tau_s + GRAVITY * (w1 * s1 + w * s12)
    tau_e = tau_e + GRAVITY * w * s12
    fx, fz = force
    # Jᵀ F with J = ∂[x, z]/∂q (see jacobian).
    tau_s = tau_s + (lu * c1 + lf * c12) * fx + (lu * s1 + lf * s12) * fz
    tau_e = tau_e + lf * c12 * fx + lf * s12 * fz
    return jnp.stack([tau_s, tau_e])
