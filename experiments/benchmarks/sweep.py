"""Sweep benchmark: cases per second of `jaxfatigue.sweep` (exact periodic fast path) for an
8-hour shift, against

- (a) a scipy `solve_ivp` loop, the way such models are usually run: per case and phase,
  kinematics, dynamics and Ma's ODE integrated by RK45 (rtol 1e-10, relative error control)
  over every phase of the shift (a subset of cases is timed and reported per case);
- (b) a hand-vectorised NumPy implementation of the same periodic method (chunks of cases:
  sign scan and secant steps for the torque zeros, Gauss-Lobatto pieces split at them, the
  same trigonometry-free kinematics and dynamics, the cycle count and secant steps for the
  risk crossing), computing every output a sweep case gives: Γcem at the start and at the
  end, the risk times, the peak relative loads and torques, the least margins, and whether
  the case is valid (reach, and the postures inside the range of motion), in the sweep's
  two passes (one torque zero per phase, then the cases with more again). (Before stop 34
  it computed Γcem at the end and the risk times only: that variant is timed too.)

Also: the largest relative differences of their Γcem at the end of the shift, and of
Γcem(end) and the risk times against diffrax (`jaxfatigue.simulate` at rtol 1e-12), peak
memory (resident set), the cost of a 10-minute against an 8-hour shift, the cold start of a
fresh process with and without JAX's persistent compilation cache, and 1,000,000 cases;
then the sweep and NumPy timings again in a child process whose CPU is split into one JAX
host device per core (2), as the `jaxfatigue sweep` command runs.
The NumPy and scipy models are written here from MODEL.md (Winter arm, male Chaffin), not
taken from the library.
All measured in this one process (the cold starts in child processes). The cases are random
layouts (seeded) generated here.
Run: `python experiments/benchmarks/sweep.py [--million]`; writes experiments/SWEEP_BENCHMARK.md.
"""

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
from scipy.integrate import solve_ivp

import jaxfatigue as jf

jax.config.update("jax_enable_x64", True)  # simulate in float64 (the sweep scopes it itself)

G = 9.81
K = (1.191, 0.705)  # min⁻¹, fitted to Frey-Law & Avin 2010 (experiments/IDENTIFY_K.md)


def cases(n, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "p0_x": rng.uniform(0.25, 0.45, n),
        "p0_z": rng.uniform(-0.2, 0.2, n),
        "amplitude": rng.uniform(0.1, 0.2, n),
        "push_force": rng.uniform(10, 30, n),
    }


# ---- independent NumPy model (Winter arm, closed-form IK and dynamics, Chaffin) ----------
def arm(stature=1.88, mass=90.0):
    lu, lfa, lh = 0.186 * stature, 0.146 * stature, 0.108 * stature
    mu, mfa, mh = 0.028 * mass, 0.016 * mass, 0.006 * mass
    c1, c2 = 0.430 * lfa, lfa + 0.506 * lh
    mf = mfa + mh
    cf = (mfa * c1 + mh * c2) / mf
    i_f = mfa * ((0.303 * lfa) ** 2 + (c1 - cf) ** 2) + mh * ((0.297 * lh) ** 2 + (c2 - cf) ** 2)
    return dict(
        lu=lu, mu=mu, cu=0.436 * lu, iu=mu * (0.322 * lu) ** 2, lf=c2, mf=mf, cf=cf, if_=i_f
    )


A = arm()


def point(px, pz, vx, vz, ax, az, fx, mt=2.0, angles=False):
    """Torques (and, if `angles`, the joint angles in degrees) at hand states (arrays
    broadcast): inverse kinematics by the law of cosines and the angle-addition formulas,
    q̇ = J⁻¹ v, q̈ = J⁻¹ (a − J̇ q̇), the two-link dynamics, Jᵀ F. No sin/cos."""
    lu, lf = A["lu"], A["lf"]
    r2 = px * px + pz * pz
    c2 = np.clip((r2 - lu * lu - lf * lf) / (2 * lu * lf), -1 + 1e-15, 1 - 1e-15)
    s2 = np.sqrt(1 - c2 * c2)
    kb = lu + lf * c2
    s1, c1 = (px * kb + pz * lf * s2) / r2, (px * lf * s2 - pz * kb) / r2
    s12, c12 = s1 * c2 + c1 * s2, c1 * c2 - s1 * s2
    j12, j22, det = lf * c12, lf * s12, lu * lf * s2
    qd0, qd1 = (j22 * vx - j12 * vz) / det, (-pz * vz - px * vx) / det
    w1, w12 = qd0, qd0 + qd1
    bx = ax + lu * s1 * w1**2 + lf * s12 * w12**2
    bz = az - lu * c1 * w1**2 - lf * c12 * w12**2
    qdd0, qdd1 = (j22 * bx - j12 * bz) / det, (-pz * bz - px * bx) / det
    w = A["mf"] * A["cf"] + mt * lf
    m22 = A["if_"] + A["mf"] * A["cf"] ** 2 + mt * lf**2
    m12 = m22 + lu * w * c2
    m11 = A["iu"] + A["mu"] * A["cu"] ** 2 + (A["mf"] + mt) * lu**2 + m22 + 2 * lu * w * c2
    h = lu * w * s2
    g1 = A["mu"] * A["cu"] + (A["mf"] + mt) * lu
    tau_s = m11 * qdd0 + m12 * qdd1 - h * (2 * qd0 * qd1 + qd1**2) + G * (g1 * s1 + w * s12)
    tau_e = m12 * qdd0 + m22 * qdd1 + h * qd0**2 + G * w * s12
    tau_s, tau_e = tau_s - pz * fx, tau_e + j12 * fx
    if not angles:
        return tau_s, tau_e
    # θs = φ − β from its sine and cosine (one atan2), on IK's branch (−π/2 − β, 3π/2 − β].
    a = np.arctan2(s1, c1)
    turn = ((px < 0) & (pz >= 0) & (a < 0)).astype(float) - ((px <= 0) & (pz < 0) & (a > 0))
    ds = np.degrees(a + 2 * np.pi * turn)
    de = np.degrees(np.arctan2(s2, c2))
    return tau_s, tau_e, ds, de


def chaffin(ds, de):
    """Γ_MVC (N·m) of shoulder flexion/extension and elbow extension/flexion (male)."""
    sh_flex = (227.338 + 0.525 * de - 0.296 * ds) * 0.2854
    sh_ext = (204.562 + 0.099 * ds) * 0.4957
    el_ext = (264.153 + 0.575 * de - 0.425 * ds) * 0.2126
    el_flex = (336.29 + 1.544 * de - 0.0085 * de**2 - 0.5 * ds) * 0.1913
    return sh_flex, sh_ext, el_ext, el_flex


def hand(c, phase, u, tp=5.0, fpull=10.0):
    """Hand state at normalised time `u` of a phase (cubic time law), arrays broadcast."""
    s, ds, dds = 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u
    sign = 1.0 if phase == 0 else -1.0
    dx = c["amplitude"]
    sx = c["p0_x"] if phase == 0 else c["p0_x"] + dx
    fx = c["push_force"] if phase == 0 else -fpull
    zero = 0 * u
    return (
        sx + sign * s * dx,
        c["p0_z"] + zero,
        sign * ds * dx / tp,
        zero,
        sign * dds * dx / tp**2,
        zero,
        fx + zero,
    )


def torque_zeros(c, phase, max_roots, coarse=17, steps=8):
    """Up to `max_roots` zeros in (0, 1) of the joint torques, both joints together (padded
    with 1), and whether a case has more: a sign scan on `coarse` points, then `steps`
    bracketed secant (Illinois) steps. Shapes (max_roots, n) and (n,)."""
    u = np.linspace(0, 1, coarse)[:, None]
    taus = np.stack(point(*hand(c, phase, u)), axis=1)  # (coarse, 2, n)
    n = taus.shape[2]
    change = (taus[:-1] * taus[1:] < 0).reshape(-1, n)  # interval-major, then joint
    rank = np.cumsum(change, axis=0)
    cols = np.arange(n)
    roots = []
    for r in range(1, max_roots + 1):
        has = rank[-1] >= r
        pick = np.argmax(change & (rank == r), axis=0)
        i, j = pick // 2, pick % 2
        lo, hi = u[i, 0], u[i + 1, 0]
        flo, fhi = taus[i, j, cols], taus[i + 1, j, cols]
        side = np.zeros_like(lo)
        for _ in range(steps):
            x = np.clip((lo * fhi - hi * flo) / np.where(fhi != flo, fhi - flo, 1.0), 0, 1)
            fx = np.where(j == 0, *point(*hand(c, phase, x)))
            left = fx * flo > 0
            lo, flo = np.where(left, x, lo), np.where(left, fx, flo)
            hi, fhi = np.where(left, hi, x), np.where(left, fhi, fx)
            fhi = np.where(left & (side == 1), fhi / 2, fhi)
            flo = np.where(~left & (side == -1), flo / 2, flo)
            side = np.where(left, 1, -1)
        x = np.clip((lo * fhi - hi * flo) / np.where(fhi != flo, fhi - flo, 1.0), 0, 1)
        roots.append(np.where(has, x, 1.0))
    return np.stack(roots).reshape(max_roots, n), rank[-1] > max_roots


def lobatto(n):
    """Gauss-Lobatto nodes (both ends included) and weights on [-1, 1]."""
    p = np.polynomial.legendre.Legendre.basis(n - 1)
    xi = np.concatenate([[-1.0], np.sort(p.deriv().roots().real), [1.0]])
    return xi, 2.0 / (n * (n - 1) * p(xi) ** 2)


def numpy_periodic(c, minutes, pieces=4, nodes=6, max_roots=4, full=True):
    """The fast path's method for many cases at once (phase mode): per phase, breakpoints at
    `pieces` uniform points and the torque zeros, `nodes`-point Gauss-Lobatto per piece
    (shared ends evaluated once); Γcem(end) = Γcem(0) exp(−k n I) over the n whole cycles of
    the shift (10 s each); and the first risk crossing of each group from the cycle count and
    secant steps on the piece's interpolating polynomial. Returns Γcem(end) and the risk times
    (s, inf if not reached), each (2, 2, n), and which cases have more torque zeros in a
    phase than `max_roots` (n,); with `full`, also the other outputs of a sweep case, as a
    dict: Γcem(0), the peak relative load and torque, the least margin (each (2, 2, n)) and
    whether the case is valid ([`numpy_valid`][], (n,))."""
    xi, wq = lobatto(nodes)
    vinv = np.linalg.inv(np.vander(xi, nodes, increasing=True))
    powers = np.arange(nodes)
    qmat = ((xi[:, None] ** (powers + 1) - (-1.0) ** (powers + 1)) / (powers + 1)) @ vinv
    n = len(c["p0_x"])
    cols = np.arange(n)
    k = np.array(K) / 60.0
    log0 = np.log(mvc0(c))
    n_cycles = minutes * 60.0 / 10.0  # whole cycles in these benchmarks
    cem, risk = np.zeros((2, 2, n)), np.full((2, 2, n), np.inf)
    peak, torque_peak, least = np.zeros((2, 2, n)), np.zeros((2, 2, n)), np.zeros((2, 2, n))
    too_many = np.zeros(n, dtype=bool)
    for phase in (0, 1):
        uniform = np.broadcast_to(np.linspace(0, 1, pieces + 1)[:, None], (pieces + 1, n))
        zeros, more = torque_zeros(c, phase, max_roots)
        too_many |= more
        b = np.concatenate([uniform, zeros])
        b.sort(axis=0)
        n_p = b.shape[0] - 1
        half = (b[1:] - b[:-1]) / 2  # (P, n)
        x = b[:-1, None] + half[:, None] * (xi[None, :, None] + 1)  # (P, N, n)
        u = np.concatenate([x[:, :-1].reshape(-1, n), b[-1:]])  # (S, n)
        node = np.arange(n_p)[:, None] * (nodes - 1) + np.arange(nodes)[None, :]  # (P, N)
        ts, te, ds, de = point(*hand(c, phase, u), angles=True)
        sf, se, ee, ef = chaffin(ds, de)
        mvcs = (sf, ee) if phase == 0 else (se, ef)
        for j, (tau, mvc) in enumerate(zip((ts, te), mvcs, strict=True)):
            load = np.abs(tau)
            g = load / mvc  # (S, n)
            gn = g[node]  # (P, N, n)
            piece_int = half * np.einsum("m,pmn->pn", wq, gn)
            cum_b = np.concatenate([np.zeros((1, n)), np.cumsum(piece_int, axis=0)])
            cum_x = cum_b[:-1, None] + half[:, None] * np.einsum("im,pmn->pin", qmat[:-1], gn)
            cum = np.concatenate([cum_x.reshape(-1, n), cum_b[-1:]])  # (S, n)
            decay = k[j] * 5.0 * cum_b[-1]  # per cycle
            cem[j, phase] = np.exp(log0[j, phase] - n_cycles * decay)
            # Risk: the margin log Γcem − log Γ_joint in cycle c is A − c decay − φ(s).
            phi = np.log(np.maximum(load, 1e-300)) + k[j] * 5.0 * cum
            psi = phi.max(axis=0)
            if full:
                peak[j, phase], torque_peak[j, phase] = g.max(axis=0), load.max(axis=0)
                # Least margin: each sample in the last cycle that reaches it, the last whole
                # one (the shift ends as a cycle would begin: a phase starting exactly at
                # the end does not happen, so its push's first sample is not reached again).
                c_s = np.full((u.shape[0], 1), n_cycles - 1.0)
                log_m = np.where(load > 0, log0[j, phase] - c_s * decay - phi, np.inf)
                least[j, phase] = np.expm1(log_m.min(axis=0))
            gap = log0[j, phase] - psi
            c_star = np.ceil(np.where(gap <= 0, 0.0, gap / decay))
            level = log0[j, phase] - c_star * decay
            hit = phi >= level
            hit = np.where(hit.any(axis=0), hit, phi == psi)
            first = np.argmax(hit, axis=0)
            p = np.clip((first - 1) // (nodes - 1), 0, n_p - 1)
            a_p, half_p = b[p, cols], np.maximum(half[p, cols], 1e-300)
            cg = vinv @ gn[p, :, cols].T  # (N, n) monomial coefficients on the piece
            cl = vinv @ load[node][p, :, cols].T
            prim = cg / (powers + 1)[:, None]
            prim0 = np.sum(prim * ((-1.0) ** (powers + 1))[:, None], axis=0)
            cum_a = cum_b[p, cols]

            def margin(
                uu, prim=prim, prim0=prim0, cl=cl, a_p=a_p, half_p=half_p, j=j, c0=cum_a, lv0=level
            ):
                sv = np.clip((uu - a_p) / half_p - 1.0, -1.0, 1.0)
                pw = sv[None, :] ** powers[:, None]
                integral = c0 + half_p * (np.sum(prim * pw, axis=0) * sv - prim0)
                lv = np.maximum(np.sum(cl * pw, axis=0), 1e-300)
                return lv0 - np.log(lv) - k[j] * 5.0 * integral

            lo, hi = u[np.maximum(first - 1, 0), cols], u[first, cols]
            m_lo, m_hi, side = margin(lo), margin(hi), np.zeros(n)
            for _ in range(8):  # Illinois steps, as the fast path
                den = m_hi - m_lo
                xs = np.where(den != 0, (lo * m_hi - hi * m_lo) / np.where(den != 0, den, 1), lo)
                xs = np.clip(xs, np.minimum(lo, hi), np.maximum(lo, hi))
                m_x = margin(xs)
                left = m_x > 0
                lo, m_lo = np.where(left, xs, lo), np.where(left, m_x, m_lo)
                hi, m_hi = np.where(left, hi, xs), np.where(left, m_hi, m_x)
                m_hi = np.where(left & (side == 1), m_hi / 2, m_hi)
                m_lo = np.where(~left & (side == -1), m_lo / 2, m_lo)
                side = np.where(left, 1, -1)
            den = m_hi - m_lo
            xs = np.where(den != 0, (lo * m_hi - hi * m_lo) / np.where(den != 0, den, 1), lo)
            u_star = np.where(first == 0, 0.0, np.where(m_lo > 0, xs, lo))
            t_star = c_star * 10.0 + 5.0 * phase + 5.0 * u_star
            in_time = (t_star < minutes * 60) | ((t_star <= minutes * 60) & (u_star > 0))
            risk[j, phase] = np.where(in_time, t_star, np.inf)
    if not full:
        return cem, risk, too_many
    others = {
        "mvc_initial": np.exp(log0),
        "peak_load": peak,
        "torque_peak": torque_peak,
        "least_margin": least,
        "valid": numpy_valid(c),
    }
    return cem, risk, too_many, others


ROM_DEG = (-60.0, 180.0, 0.0, 150.0)  # AAOS: shoulder, elbow (MODEL.md's angles), degrees


def numpy_valid(c, samples=33):
    """The sweep's checks of a case's inputs, as NumPy: finite, the path inside the arm's
    reach (p0, pf, and its point nearest the shoulder outside the inner disc), and the
    `samples` postures along it inside the AAOS range of motion (the elbow compared through
    its cosine). Shape (n,)."""
    lu, lf = A["lu"], A["lf"]
    ok = np.all([np.isfinite(v) for v in c.values()], axis=0)
    p0 = np.stack([c["p0_x"], c["p0_z"]])
    d = np.stack([c["amplitude"], 0.0 * c["amplitude"]])
    r_in, r_out = abs(lu - lf), lu + lf
    for p in (p0, p0 + d):
        r = np.hypot(*p)
        ok &= (r > r_in) & (r < r_out)
    lam = np.clip(-np.sum(p0 * d, axis=0) / np.maximum(np.sum(d * d, axis=0), 1e-300), 0, 1)
    ok &= np.hypot(*(p0 + lam * d)) > r_in
    lam = np.linspace(0.0, 1.0, samples)[:, None]
    px, pz = p0[0] + lam * d[0], p0[1] + lam * d[1]
    r2 = px * px + pz * pz
    c2 = np.clip((r2 - lu * lu - lf * lf) / (2 * lu * lf), -1 + 1e-15, 1 - 1e-15)
    s2 = np.sqrt(1 - c2 * c2)
    kb = lu + lf * c2
    a = np.arctan2((px * kb + pz * lf * s2) / r2, (px * lf * s2 - pz * kb) / r2)
    turn = ((px < 0) & (pz >= 0) & (a < 0)).astype(float) - ((px <= 0) & (pz < 0) & (a > 0))
    theta_s = np.degrees(a + 2 * np.pi * turn)
    cos_lo, cos_hi = np.cos(np.radians(np.clip(ROM_DEG[2:], 0.0, 180.0)))
    inside = (theta_s >= ROM_DEG[0]) & (theta_s <= ROM_DEG[1]) & (c2 <= cos_lo) & (c2 >= cos_hi)
    return ok & np.all(inside, axis=0)


def numpy_chunked(c, minutes, chunk=2048, full=True):
    """`numpy_periodic` in chunks of cases (2,048 was the fastest of 512 to 100,000 here:
    the temporaries stay in cache), in the sweep's two passes: one torque zero per phase
    refined, then the cases with more again with four. Returns Γcem(end) and the risk times,
    and with `full` the dict of the other outputs (each with the cases on its last axis)."""
    n = len(c["p0_x"])
    cem, risk = np.zeros((2, 2, n)), np.zeros((2, 2, n))
    others = {}

    def put(out, idx):
        cem[..., idx], risk[..., idx] = out[0], out[1]
        for key, v in (out[3] if full else {}).items():
            others.setdefault(key, np.zeros((*v.shape[:-1], n), v.dtype))[..., idx] = v
        return out[2]

    again = []
    for s in range(0, n, chunk):
        part = {k: v[s : s + chunk] for k, v in c.items()}
        more = put(numpy_periodic(part, minutes, max_roots=1, full=full), slice(s, s + chunk))
        again.append(s + np.flatnonzero(more))
    again = np.concatenate(again)
    for s in range(0, len(again), chunk):
        sel = again[s : s + chunk]
        put(numpy_periodic({k: v[sel] for k, v in c.items()}, minutes, full=full), sel)
    return (cem, risk, others) if full else (cem, risk)


def mvc0(c, i=None):
    """Γcem(0): push groups at p0, pull groups at pf. Shape (2, 2[, n])."""
    sel = (lambda v: v) if i is None else (lambda v: v[i])
    z = 0 * sel(c["p0_x"])
    _, _, ds0, de0 = point(sel(c["p0_x"]), sel(c["p0_z"]), z, z, z, z, z, angles=True)
    xf = sel(c["p0_x"]) + sel(c["amplitude"])
    _, _, dsf, def_ = point(xf, sel(c["p0_z"]), z, z, z, z, z, angles=True)
    sf0, _, ee0, _ = chaffin(ds0, de0)
    _, sef, _, eff = chaffin(dsf, def_)
    return np.array([[sf0, sef], [ee0, eff]])


def group_rates(phase, u, c, i):
    """g = |Γ|/Γ_MVC of the working group of each joint at one instant of case i."""
    ci = {k: v[i] for k, v in c.items()}
    ts, te, ds, de = point(*hand(ci, phase, u), angles=True)
    sf, se, ee, ef = chaffin(ds, de)
    if phase == 0:
        return abs(ts) / sf, abs(te) / ee
    return abs(ts) / se, abs(te) / ef


def scipy_case(c, i, minutes):
    """One case, phase by phase with solve_ivp (RK45, rtol 1e-10, relative error control
    only, since Γcem falls by tens of e-folds in a shift): Γcem at the end."""
    y = mvc0(c, i).copy()
    k = np.array(K) / 60.0
    for j in range(round(minutes * 6) * 2):
        phase = j % 2

        def rhs(t, yy, phase=phase):
            gs, ge = group_rates(phase, t / 5.0, c, i)
            return [-k[0] * gs * yy[0], -k[1] * ge * yy[1]]

        sol = solve_ivp(rhs, (0.0, 5.0), y[:, phase], rtol=1e-10, atol=1e-300)
        y[:, phase] = sol.y[:, -1]
    return y


def diffrax_diffs(c, idx, minutes, res, samples):
    """Largest relative differences between `res` (a sweep of the cases) and `simulate` at
    rtol 1e-12, in Γcem at the end of the shift and in the risk times (where reached)."""
    d_cem = d_risk = 0.0
    for i in idx:
        p0 = np.array([c["p0_x"][i], c["p0_z"][i]])
        task = jf.Task(
            p0=p0,
            pf=p0 + np.array([c["amplitude"][i], 0.0]),
            push_force=c["push_force"][i],
            duration=minutes * 60.0,
        )
        s = jf.simulate(
            task,
            model=jf.Ma2009(*K),
            tolerances=jf.Tolerances(1e-12, 1e-12, 4_000_000),
            samples_per_phase=samples,
        ).summary
        d_cem = max(d_cem, float(np.max(np.abs(res.cem_final[i] / s.cem_final - 1))))
        risk, ref = res.risk_time[i], np.asarray(s.risk_time)
        assert np.array_equal(np.isfinite(risk), np.isfinite(ref)), (risk, ref)
        reached = np.isfinite(ref)
        if reached.any():
            d_risk = max(d_risk, float(np.max(np.abs(risk[reached] / ref[reached] - 1))))
    return d_cem, d_risk


def timed(f, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def cpu_ticks():
    """(stolen, all) CPU ticks of this machine so far, from /proc/stat (Linux; None
    elsewhere): the time the hypervisor gave other guests, which slows every timing here."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return fields[7], sum(fields[:8])  # user nice system idle iowait irq softirq steal


def stolen_since(start):
    """Share of the machine's CPU time stolen since `cpu_ticks()` gave `start` (None if
    unknown)."""
    end = cpu_ticks()
    if start is None or end is None or end[1] == start[1]:
        return None
    return (end[0] - start[0]) / (end[1] - start[1])


def paired(c, fixed, pairs=5, max_pairs=15, max_stolen=0.02, subset=False):
    """The sweep and the NumPy baseline timed in alternation (the order rotated every
    round), so that a change in the machine's speed during the run falls on both, until
    `pairs` rounds ran with at most `max_stolen` of the CPU taken by the hypervisor
    (/proc/stat `steal`: another guest's load), or `max_pairs` ran. With `subset`, each
    round also times NumPy computing Γcem at the end and the risk times only. Returns the
    best time of each (s) and the median and range of the rounds' ratios (NumPy / sweep),
    over the clean rounds (all if fewer than `pairs` were clean), how many rounds ran and
    how many were clean, the share of CPU stolen over all of them; and the last sweep's
    result and NumPy's."""
    jf.sweep(c, grid=False, fixed=fixed)  # warm
    runners = {
        "sweep": lambda: jf.sweep(c, grid=False, fixed=fixed),
        "numpy": lambda: numpy_chunked(c, fixed["minutes"]),
    }
    if subset:
        runners["numpy_subset"] = lambda: numpy_chunked(c, fixed["minutes"], full=False)
    names = list(runners)
    first, rounds, last = cpu_ticks(), [], {}
    while len(rounds) < max_pairs and sum(r["clean"] for r in rounds) < pairs:
        start, t = cpu_ticks(), {}
        k = len(rounds) % len(names)
        for name in names[k:] + names[:k]:
            t0 = time.perf_counter()
            last[name] = runners[name]()
            t[name] = time.perf_counter() - t0
        stolen = stolen_since(start)
        rounds.append({**t, "clean": stolen is None or stolen <= max_stolen})
    clean = [r for r in rounds if r["clean"]]
    use = clean if len(clean) >= pairs else rounds
    times = {name: np.array([r[name] for r in use]) for name in names}
    summary = {
        "stolen": stolen_since(first),
        "pairs": len(use),
        "ran": len(rounds),
        "clean": len(clean),
        "max_stolen": max_stolen,
    }
    for name in names:
        summary[name] = float(times[name].min())
        if name != "sweep":
            ratios = times[name] / times["sweep"]
            key = "ratio" if name == "numpy" else f"ratio_{name}"
            summary[key] = float(np.median(ratios))
            summary[f"{key}_range"] = (float(ratios.min()), float(ratios.max()))
    return summary, last["sweep"], last["numpy"]


_CHILD = """
import sys, time
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
sys.path.insert(0, sys.argv[2])
from sweep import K, cases
import jaxfatigue as jf
c = cases(2048)
t = time.perf_counter()
jf.sweep(c, grid=False, fixed={"minutes": 480.0, "k_shoulder": K[0], "k_elbow": K[1]})
print(time.perf_counter() - t)
"""


def cold_starts():
    """The first sweep (2,048 cases) of a fresh process, twice, with JAX's persistent
    compilation cache in a new directory (what the `jaxfatigue` command switches on): the
    first run compiles and fills the cache, the second loads from it."""
    with tempfile.TemporaryDirectory() as cache:
        out = []
        for _ in range(2):
            run = subprocess.run(
                [sys.executable, "-c", _CHILD, cache, str(Path(__file__).parent)],
                capture_output=True, text=True, check=True,
            )  # fmt: skip
            out.append(float(run.stdout.strip().splitlines()[-1]))
    return out


_DEVICES_CHILD = """
import json, sys, time
import jax, numpy as np
jax.config.update("jax_enable_x64", True)
sys.path.insert(0, sys.argv[1])
from sweep import K, cases, paired, rss_mb
import jaxfatigue as jf
c = cases(100_000)
fixed = {"minutes": 480.0, "k_shoulder": K[0], "k_elbow": K[1]}
out, res, _ = paired(c, fixed)
np.save(sys.argv[2], res.cem_final)
out["devices"] = len(jax.local_devices())
if sys.argv[3] == "1":
    big = cases(1_000_000, seed=1)
    runs = []
    for _ in range(2):
        t0 = time.perf_counter()
        jf.sweep(big, grid=False, fixed=fixed)
        runs.append(time.perf_counter() - t0)
    out["million"], out["rss"] = runs[1], rss_mb()
print(json.dumps(out))
"""


def host_devices(million: bool, n_devices: int = 2):
    """The sweep and NumPy timings of `main` (100,000 cases; 1,000,000 with `million`) in a
    child process whose CPU is split into `n_devices` JAX host devices (one per core: what
    the `jaxfatigue sweep` command sets up), and its Γcem at the end."""
    import json
    import os

    with tempfile.TemporaryDirectory() as tmp:
        cem_file = str(Path(tmp) / "cem.npy")
        flag = f"--xla_force_host_platform_device_count={n_devices}"
        env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} {flag}".strip()}
        args = [str(Path(__file__).parent), cem_file, "1" if million else "0"]
        out = subprocess.run(
            [sys.executable, "-c", _DEVICES_CHILD, *args], env=env, capture_output=True,
            text=True, check=True,
        )  # fmt: skip
        res = json.loads(out.stdout.strip().splitlines()[-1])
        return res, np.load(cem_file)


def one_core():
    """The sweep and NumPy timings of `main` (100,000 cases) in a child process pinned to
    one core (`sched_setaffinity`, as `taskset -c 0` does): XLA's thread pool then has one
    thread, as NumPy has, so the ratio compares the two core for core. In `main` the sweep
    uses both cores (XLA's intra-op threads) while NumPy uses one: that ratio is the one a
    user on this whole machine sees."""
    import json
    import os

    with tempfile.TemporaryDirectory() as tmp:
        cem_file = str(Path(tmp) / "cem.npy")
        env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
        out = subprocess.run(
            [sys.executable, "-c", _DEVICES_CHILD, str(Path(__file__).parent), cem_file, "0"],
            env=env, capture_output=True, text=True, check=True,
            preexec_fn=lambda: os.sched_setaffinity(0, {0}),
        )  # fmt: skip
        return json.loads(out.stdout.strip().splitlines()[-1])


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(million: bool):
    n = 100_000
    c = cases(n)
    fixed8 = {"minutes": 480.0, "k_shoulder": K[0], "k_elbow": K[1]}
    fixed10 = {"minutes": 10.0, "k_shoulder": K[0], "k_elbow": K[1]}

    fresh, cached = cold_starts()
    t0 = time.perf_counter()
    jf.sweep(c, grid=False, fixed=fixed8)
    cold = time.perf_counter() - t0
    t10, _ = timed(lambda: jf.sweep(c, grid=False, fixed=fixed10), repeat=5)
    rss_sweep = rss_mb()
    pair, res8, (cem_np, risk_np, others_np) = paired(c, fixed8, subset=True)
    t8, tn, t_subset = pair["sweep"], pair["numpy"], pair["numpy_subset"]
    rss_np = rss_mb()
    sub = 2
    t_sc, cem_sc = timed(lambda: [scipy_case(c, i, 480.0) for i in range(sub)], repeat=1)
    per_scipy = t_sc / sub

    jax_cem = res8.cem_final  # (n, 2, 2)
    np_cem = np.moveaxis(cem_np, -1, 0)
    diff_np = np.max(np.abs(np_cem / jax_cem - 1))
    np_risk = np.moveaxis(risk_np, -1, 0)
    assert np.array_equal(np.isfinite(np_risk), np.isfinite(res8.risk_time))
    both = np.isfinite(np_risk)
    diff_np_risk = np.max(np.abs(np_risk[both] / res8.risk_time[both] - 1))
    assert np.array_equal(others_np["valid"], res8.valid)
    diff_others = {
        key: float(np.max(np.abs(np.moveaxis(others_np[key], -1, 0) / getattr(res8, key) - 1)))
        for key in ("mvc_initial", "peak_load", "torque_peak")
    }
    # NumPy's least margin is the least at the nodes; the sweep's is also located between
    # them, so it is lower by the dip between two nodes: an absolute difference, >= 0.
    margin_np = np.moveaxis(others_np["least_margin"], -1, 0)
    fin = np.isfinite(margin_np) & np.isfinite(res8.least_margin)
    dip = margin_np[fin] - res8.least_margin[fin]
    diff_sc = max(np.max(np.abs(cem_sc[i] / jax_cem[i] - 1)) for i in range(sub))
    # The diffrax path (simulate, rtol 1e-12) on a few cases: Γcem(end) over the full 8 hours;
    # risk times over 1 hour with 1,025 samples per phase (simulate locates a crossing by
    # interpolating between its samples, so it needs that many to resolve 1e-7).
    ode_cem8, _ = diffrax_diffs(c, (0, 1), 480.0, res8, 65)
    res60 = jf.sweep({k: v[:2] for k, v in c.items()}, grid=False, fixed={**fixed8, "minutes": 60})
    ode_cem60, ode_risk60 = diffrax_diffs(c, (0, 1), 60.0, res60, 1025)

    # Writing the results: the CSV of all 100,000 rows (and its units file).
    out_csv = Path(tempfile.mkdtemp()) / "sweep.csv"
    t_csv_repr, _ = timed(lambda: res8.to_csv(out_csv, digits=None), repeat=3)
    t_csv, _ = timed(lambda: res8.to_csv(out_csv), repeat=3)
    csv_mb = out_csv.stat().st_size / 1e6

    per8 = t8 / n
    dev, cem_dev = host_devices(million)
    core = one_core()
    diff_dev = float(np.max(np.abs(cem_dev / jax_cem - 1)))
    per_dev = dev["sweep"] / n
    lines = [
        "# Sweep benchmark",
        "",
        f"{n:,} random layouts (p0, amplitude, push force), 8-hour shift (2,880 cycles), "
        "Ma2009 with the fitted k, float64, this machine's CPU, one process "
        "(`python experiments/benchmarks/sweep.py`).",
        "",
        "| | per case | cases/s | vs sweep |",
        "|---|---|---|---|",
        f"| `jaxfatigue.sweep` (periodic, warm, best of {pair['pairs']}) | "
        f"{per8 * 1e6:.1f} µs | {1 / per8:,.0f} | 1 |",
        "| hand-vectorised NumPy, same method and outputs (Γcem at the start and end, risk "
        "times, peaks, least margins, validity), chunks of 2,048 "
        f"(best of {pair['pairs']}) | {tn / n * 1e6:.1f} µs | "
        f"{n / tn:,.0f} | {tn / t8:.2f}× slower |",
        "| the same NumPy, Γcem at the end and risk times only (the baseline before stop 34; "
        f"best of {pair['pairs']}) | {t_subset / n * 1e6:.1f} µs | {n / t_subset:,.0f} | "
        f"{t_subset / t8:.2f}× slower |",
        f"| scipy `solve_ivp` loop ({sub} cases timed) | {per_scipy:.2f} s | "
        f"{1 / per_scipy:.3f} | {per_scipy / per8:,.0f}× slower |",
        "",
        *timing_notes(pair),
        "",
        f"**On {dev['devices']} host devices** (one per core, "
        "`XLA_FLAGS=--xla_force_host_platform_device_count=2`: what the `jaxfatigue sweep` "
        "command sets up; a child process, each chunk sharded over the devices), with the "
        "NumPy baseline timed again in that process:",
        "",
        "| | per case | cases/s | vs sweep |",
        "|---|---|---|---|",
        f"| `jaxfatigue.sweep`, {dev['devices']} host devices (best of {dev['pairs']}) | "
        f"{per_dev * 1e6:.1f} µs | {1 / per_dev:,.0f} | 1 |",
        f"| hand-vectorised NumPy, as above (best of {dev['pairs']}) | "
        f"{dev['numpy'] / n * 1e6:.1f} µs | {n / dev['numpy']:,.0f} | "
        f"{dev['numpy'] / dev['sweep']:.2f}× slower |",
        "",
        *timing_notes(dev),
        "",
        "**Core for core** (a child process pinned to one core with `sched_setaffinity`, "
        "as `taskset -c 0` does: XLA's thread pool then has one thread, as NumPy has):",
        "",
        "| | per case | cases/s | vs sweep |",
        "|---|---|---|---|",
        f"| `jaxfatigue.sweep`, one core (best of {core['pairs']}) | "
        f"{core['sweep'] / n * 1e6:.1f} µs | {n / core['sweep']:,.0f} | 1 |",
        f"| hand-vectorised NumPy, as above (best of {core['pairs']}) | "
        f"{core['numpy'] / n * 1e6:.1f} µs | {n / core['numpy']:,.0f} | "
        f"{versus(core['numpy'] / core['sweep'])} |",
        "",
        *timing_notes(core),
        "",
        "**Which ratio a claim uses.** The first table is the whole machine as a user runs "
        f"it: the sweep on both cores, NumPy on one (NumPy {versus(tn / t8)}). Core for core "
        f"(last table) NumPy is {versus(core['numpy'] / core['sweep'])}: that compares the "
        "methods and their kernels; the difference between the two is the second core, "
        "which NumPy does not use. A one-core sweep takes "
        f"{core['sweep'] / t8:.2f}× the two-core one's time. NumPy's least margin is the "
        "least over the quadrature nodes; the sweep also locates it between them (Newton "
        "steps on the piece holding it), so it does more work per case.",
        "",
        f"- Γcem at the end on {dev['devices']} devices against one: largest relative "
        f"difference {diff_dev:.1e}",
        f"- cold first sweep (trace + compile + run): {cold:.1f} s here, "
        f"{cold - t8:.1f} s beyond a warm sweep; the first sweep (2,048 cases) of a fresh "
        f"process: {fresh:.1f} s, and {cached:.1f} s with JAX's persistent compilation "
        "cache filled by an earlier process (the `jaxfatigue` command keeps one)",
        f"- 10-minute vs 8-hour shift: {t10 / n * 1e6:.1f} vs {per8 * 1e6:.1f} µs per case "
        f"(ratio {t8 / t10:.3f})",
        "- largest relative difference from the sweep, Γcem at the end of the shift: NumPy "
        f"{diff_np:.1e} and risk times {diff_np_risk:.1e} (all cases; NumPy's other outputs: "
        + ", ".join(f"{key} {v:.1e}" for key, v in diff_others.items())
        + f"; the least margin, NumPy's at the nodes minus the sweep's located between them: "
        f"{dip.min():.1e} to {dip.max():.1e}, absolute; the same valid cases), scipy loop "
        f"{diff_sc:.1e} ({sub} cases), diffrax "
        f"`simulate` at rtol 1e-12 {ode_cem8:.1e} (2 cases, 8 h) and {ode_cem60:.1e} (2 cases, "
        f"1 h); risk times against diffrax (1 h, 1,025 samples per phase): {ode_risk60:.1e}",
        f"- peak resident memory: {rss_sweep:.0f} MB after the sweeps, {rss_np:.0f} MB after "
        "NumPy (chunks of 2,048 cases bound the sweep's share)",
        f"- writing the CSV of the {n:,} cases ({csv_mb:.0f} MB, 37 columns, floats as "
        f"`%.12g`, the default; best of 3): {t_csv:.2f} s, {t_csv / t8:.2f}× the sweep "
        f"itself; with `digits=None` (floats by `repr`): {t_csv_repr:.2f} s, "
        f"{t_csv_repr / t8:.2f}× the sweep",
    ]
    if million:
        big = cases(1_000_000, seed=1)
        runs = []
        for _ in range(2):  # the first may compile a program the 100,000 cases did not need
            t0 = time.perf_counter()
            rb = jf.sweep(big, grid=False, fixed=fixed8)
            runs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        rb.to_csv(out_csv)
        tc = time.perf_counter() - t0
        lines.append(
            f"- 1,000,000 cases, 8-hour shift: {runs[1]:.1f} s warm ({rb.valid.sum():,} "
            f"valid; the first run {runs[0]:.1f} s, with the compilation of any program the "
            f"100,000 cases had not needed, e.g. the second pass's), peak resident memory "
            f"{rss_mb():.0f} MB; writing their CSV ({out_csv.stat().st_size / 1e6:.0f} MB): "
            f"{tc:.1f} s"
        )
    if million:
        lines.append(
            f"- 1,000,000 cases on {dev['devices']} host devices: {dev['million']:.1f} s warm, "
            f"peak resident memory of that process {dev['rss']:.0f} MB"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(__file__).resolve().parents[1] / "SWEEP_BENCHMARK.md"
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)  # atomic: an interrupted run leaves the previous report


def versus(ratio: float) -> str:
    """A time ratio against the sweep's (`other / sweep`) in words."""
    return f"{ratio:.2f}× slower" if ratio >= 1 else f"{1 / ratio:.2f}× faster"


def timing_notes(pair):
    """The lines that say how `paired` timed the sweep and NumPy, and how busy the host was."""
    lo, hi = pair["ratio_range"]
    stolen = pair["stolen"]
    subset = ""
    if "ratio_numpy_subset" in pair:
        slo, shi = pair["ratio_numpy_subset_range"]
        subset = (
            f" (NumPy with Γcem and the risk times only: {pair['ratio_numpy_subset']:.2f}, "
            f"range {slo:.2f}–{shi:.2f})"
        )
    steal = "unknown" if stolen is None else f"{stolen:.0%}"
    kept = (
        f"the {pair['pairs']} rounds with at most {pair['max_stolen']:.0%} of the CPU stolen"
        if pair["clean"] >= pair["pairs"]
        else f"all {pair['ran']} rounds (only {pair['clean']} had at most "
        f"{pair['max_stolen']:.0%} of the CPU stolen)"
    )
    return [
        f"The sweep and NumPy timed in alternation, {pair['ran']} rounds; used: {kept}. "
        f"NumPy / sweep per round: median {pair['ratio']:.2f} (range {lo:.2f}–{hi:.2f})"
        f"{subset}. "
        "Share of the machine's CPU time the hypervisor gave other guests over all rounds "
        f"(/proc/stat `steal`): {steal}.",
    ]


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--million", action="store_true", help="also time 1,000,000 cases")
    main(ap.parse_args().million)
