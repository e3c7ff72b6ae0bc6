"""Independent NumPy/SciPy reference implementation of the model, for the tests only.

Written from MODEL.md and the textbook two-link equations, not from the library: closed-form
mass matrix, Coriolis and gravity terms; inverse kinematics by Newton iteration on the forward
kinematics; Chaffin's table; fatigue ODE with scipy's solve_ivp phase by phase.
"""

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81


def winter(stature=1.88, mass=90.0):
    lu, lfa, lh = 0.186 * stature, 0.146 * stature, 0.108 * stature
    mu, mfa, mh = 0.028 * mass, 0.016 * mass, 0.006 * mass
    c1, c2 = 0.430 * lfa, lfa + 0.506 * lh
    mf = mfa + mh
    cf = (mfa * c1 + mh * c2) / mf
    i_f = (
        mfa * (0.303 * lfa) ** 2
        + mfa * (c1 - cf) ** 2
        + mh * (0.297 * lh) ** 2
        + mh * (c2 - cf) ** 2
    )
    return dict(
        lu=lu, mu=mu, cu=0.436 * lu, iu=mu * (0.322 * lu) ** 2, lf=c2, mf=mf, cf=cf, if_=i_f
    )


def fk(q, a):
    return np.array(
        [
            a["lu"] * np.sin(q[0]) + a["lf"] * np.sin(q[0] + q[1]),
            -a["lu"] * np.cos(q[0]) - a["lf"] * np.cos(q[0] + q[1]),
        ]
    )


def jac(q, a):
    s = q[0] + q[1]
    return np.array(
        [
            [a["lu"] * np.cos(q[0]) + a["lf"] * np.cos(s), a["lf"] * np.cos(s)],
            [a["lu"] * np.sin(q[0]) + a["lf"] * np.sin(s), a["lf"] * np.sin(s)],
        ]
    )


def ik_newton(p, a, q_guess=(0.8, 1.5)):
    q = np.array(q_guess, dtype=float)
    for _ in range(100):
        r = fk(q, a) - p
        if np.max(np.abs(r)) < 1e-15:
            break
        q = q - np.linalg.solve(jac(q, a), r)
    return q


def torques(q, qd, qdd, a, mt, force):
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = (
        a["iu"]
        + a["mu"] * a["cu"] ** 2
        + a["if_"]
        + a["mf"] * (a["lu"] ** 2 + a["cf"] ** 2 + 2 * a["lu"] * a["cf"] * c2)
        + mt * (a["lu"] ** 2 + a["lf"] ** 2 + 2 * a["lu"] * a["lf"] * c2)
    )
    m12 = (
        a["if_"]
        + a["mf"] * (a["cf"] ** 2 + a["lu"] * a["cf"] * c2)
        + mt * (a["lf"] ** 2 + a["lu"] * a["lf"] * c2)
    )
    m22 = a["if_"] + a["mf"] * a["cf"] ** 2 + mt * a["lf"] ** 2
    h = a["lu"] * s2 * (a["mf"] * a["cf"] + mt * a["lf"])
    cor = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    w1 = a["mu"] * a["cu"] + (a["mf"] + mt) * a["lu"]
    w2 = a["mf"] * a["cf"] + mt * a["lf"]
    grav = G * np.array([w1 * np.sin(q[0]) + w2 * np.sin(q[0] + q[1]), w2 * np.sin(q[0] + q[1])])
    mass = np.array([[m11, m12], [m12, m22]])
    return mass @ qdd + cor + grav + jac(q, a).T @ force


def chaffin(q, sex="male"):
    g = {
        "male": (0.1913, 0.2126, 0.2854, 0.4957),
        "female": (0.1005, 0.1153, 0.1495, 0.2485),
    }[sex]
    ts, te = np.degrees(q)
    ef = (336.29 + 1.544 * te - 0.0085 * te**2 - 0.5 * ts) * g[0]
    ee = (264.153 + 0.575 * te - 0.425 * ts) * g[1]
    sf = (227.338 + 0.525 * te - 0.296 * ts) * g[2]
    se = (204.562 + 0.099 * ts) * g[3]
    return np.array([[sf, se], [ee, ef]])


def hand(phase, u, p0, pf, t_push, t_pull, f_push, f_pull):
    if phase == 0:
        start, delta, dur, fx = p0, pf - p0, t_push, f_push
    else:
        start, delta, dur, fx = pf, p0 - pf, t_pull, -f_pull
    s, ds, dds = 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u
    return start + s * delta, ds * delta / dur, dds * delta / dur**2, np.array([fx, 0.0])


def state(phase, u, task, a, sex="male", signed=False):
    p, v, acc, force = hand(phase, u, *task["path"])
    q = ik_newton(p, a)
    jm = jac(q, a)
    qd = np.linalg.solve(jm, v)
    # J̇ q̇ by central differences of J along q̇ (independent of the library's closed form).
    eps = 1e-6
    jdot = (jac(q + eps * qd, a) - jac(q - eps * qd, a)) / (2 * eps)
    qdd = np.linalg.solve(jm, acc - jdot @ qd)
    tau = torques(q, qd, qdd, a, task["tool_mass"], force)
    signed_load = np.array([[tau[0], -tau[0]], [-tau[1], tau[1]]])
    load = signed_load if signed else np.abs(signed_load)
    active = np.array([[phase == 0, phase == 1]] * 2)
    return q, tau, chaffin(q, sex), load, active


def simulate_scipy(task, a, k_per_min, n_phases, *, signed=False, rtol=1e-12, atol=1e-12):
    """Integrate the 4 groups' Γcem phase by phase; returns (phase ends times, Γcem there)."""
    p0, pf, t_push, t_pull = task["path"][:4]
    q0, qf = ik_newton(p0, a), ik_newton(pf, a)
    y = np.array([[chaffin(q0)[0, 0], chaffin(qf)[0, 1]], [chaffin(q0)[1, 0], chaffin(qf)[1, 1]]])
    k = np.asarray(k_per_min)[:, None] / 60.0
    t, out_t, out_y = 0.0, [0.0], [y.copy()]
    for j in range(n_phases):
        phase = j % 2
        dur = t_push if phase == 0 else t_pull

        def rhs(s, yy, phase=phase, dur=dur):
            _, _, mvc, load, active = state(phase, s / dur, task, a, signed=signed)
            return np.where(active, -k * load / mvc * yy.reshape(2, 2), 0.0).ravel()

        sol = solve_ivp(rhs, (0.0, dur), y.ravel(), method="DOP853", rtol=rtol, atol=atol)
        y = sol.y[:, -1].reshape(2, 2)
        t += dur
        out_t.append(t)
        out_y.append(y.copy())
    return np.array(out_t), np.array(out_y)
