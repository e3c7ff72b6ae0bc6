"""Sweep benchmark: cases per second of `jaxfatigue.sweep` (exact periodic fast path) for an
8-hour shift, against

- (a) a scipy `solve_ivp` loop, the way such models are usually run: per case and phase,
  kinematics, dynamics and Ma's ODE integrated by RK45 (rtol 1e-10) over every phase of the
  shift (a subset of cases is timed and reported per case);
- (b) a hand-vectorised NumPy implementation of the same periodic computation (all cases at
  once; uniform Gauss-Legendre pieces per phase, no splitting at torque zeros).

Also: the largest relative difference of their Γcem at the end of the shift, peak memory
(resident set), the cost of a 10-minute against an 8-hour shift, and 1,000,000 cases.
All measured in this one process. The cases are random layouts (seeded) generated here.
Run: `python experiments/benchmarks/sweep.py [--million]`; writes experiments/SWEEP_BENCHMARK.md.
"""

import argparse
import resource
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import jaxfatigue as jf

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


def point(px, pz, vx, vz, ax, az, fx, mt=2.0):
    """Torques and Chaffin capacities at hand states (arrays broadcast)."""
    lu, lf = A["lu"], A["lf"]
    c = (px**2 + pz**2 - lu**2 - lf**2) / (2 * lu * lf)
    te = np.arccos(np.clip(c, -1, 1))
    ts = np.arctan2(px, -pz) - np.arctan2(lf * np.sin(te), lu + lf * np.cos(te))
    s1, c1, s12, c12 = np.sin(ts), np.cos(ts), np.sin(ts + te), np.cos(ts + te)
    j11, j12, j21, j22 = lu * c1 + lf * c12, lf * c12, lu * s1 + lf * s12, lf * s12
    det = j11 * j22 - j12 * j21
    qd0, qd1 = (j22 * vx - j12 * vz) / det, (j11 * vz - j21 * vx) / det
    w1, w12 = qd0, qd0 + qd1
    bx = ax + lu * s1 * w1**2 + lf * s12 * w12**2
    bz = az - lu * c1 * w1**2 - lf * c12 * w12**2
    qdd0, qdd1 = (j22 * bx - j12 * bz) / det, (j11 * bz - j21 * bx) / det
    w = A["mf"] * A["cf"] + mt * lf
    m22 = A["if_"] + A["mf"] * A["cf"] ** 2 + mt * lf**2
    c2, s2 = np.cos(te), np.sin(te)
    m12 = m22 + lu * w * c2
    m11 = A["iu"] + A["mu"] * A["cu"] ** 2 + (A["mf"] + mt) * lu**2 + m22 + 2 * lu * w * c2
    h = lu * w * s2
    g1 = A["mu"] * A["cu"] + (A["mf"] + mt) * lu
    tau_s = m11 * qdd0 + m12 * qdd1 - h * (2 * qd0 * qd1 + qd1**2) + G * (g1 * s1 + w * s12)
    tau_e = m12 * qdd0 + m22 * qdd1 + h * qd0**2 + G * w * s12
    tau_s, tau_e = tau_s + j11 * fx, tau_e + j12 * fx
    ds, de = np.degrees(ts), np.degrees(te)
    sh_flex = (227.338 + 0.525 * de - 0.296 * ds) * 0.2854
    sh_ext = (204.562 + 0.099 * ds) * 0.4957
    el_ext = (264.153 + 0.575 * de - 0.425 * ds) * 0.2126
    el_flex = (336.29 + 1.544 * de - 0.0085 * de**2 - 0.5 * ds) * 0.1913
    return tau_s, tau_e, sh_flex, sh_ext, el_ext, el_flex


def hand(p0x, p0z, dx, dz, phase, u, tp, fpush, fpull):
    s, ds, dds = 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u
    sign = 1.0 if phase == 0 else -1.0
    sx, sz = (p0x, p0z) if phase == 0 else (p0x + dx, p0z + dz)
    fx = fpush if phase == 0 else -fpull
    return (
        sx + sign * s * dx,
        sz + sign * s * dz,
        sign * ds * dx / tp,
        sign * ds * dz / tp,
        sign * dds * dx / tp**2,
        sign * dds * dz / tp**2,
        fx,
    )


def group_rates(phase, u, c, i=None):
    """g = |Γ|/Γ_MVC of the working group of each joint in a phase (`phase` mode)."""
    sel = (lambda v: v) if i is None else (lambda v: v[i])
    hs = hand(
        sel(c["p0_x"]),
        sel(c["p0_z"]),
        sel(c["amplitude"]),
        0.0,
        phase,
        u,
        5.0,
        sel(c["push_force"]),
        10.0,
    )
    ts, te, sf, se, ee, ef = point(*hs)
    if phase == 0:
        return np.abs(ts) / sf, np.abs(te) / ee
    return np.abs(ts) / se, np.abs(te) / ef


def mvc0(c, i=None):
    sel = (lambda v: v) if i is None else (lambda v: v[i])
    p0x, p0z, a = sel(c["p0_x"]), sel(c["p0_z"]), sel(c["amplitude"])
    _, _, sf0, _, ee0, _ = point(p0x, p0z, 0 * p0x, 0 * p0x, 0 * p0x, 0 * p0x, 0 * p0x)
    _, _, _, sef, _, eff = point(p0x + a, p0z, 0 * p0x, 0 * p0x, 0 * p0x, 0 * p0x, 0 * p0x)
    return np.array([[sf0, sef], [ee0, eff]])


def numpy_periodic(c, minutes, pieces=16, nodes=4):
    """All cases at once: per-cycle integrals by composite Gauss-Legendre, then Γcem(end)."""
    xi, w = np.polynomial.legendre.leggauss(nodes)
    u = ((np.arange(pieces)[:, None] + (xi[None, :] + 1) / 2) / pieces).reshape(-1)
    wu = np.tile(w / 2 / pieces, pieces)
    ints = np.zeros((2, 2, len(c["p0_x"])))
    for phase in (0, 1):
        gs, ge = group_rates(phase, u[:, None], {k: v[None, :] for k, v in c.items()})
        ints[0, phase] = 5.0 * wu @ gs
        ints[1, phase] = 5.0 * wu @ ge
    n_cycles = minutes * 60.0 / 10.0  # whole cycles in these benchmarks
    k = np.array(K)[:, None, None] / 60.0
    return mvc0(c) * np.exp(-k * n_cycles * ints)


def scipy_case(c, i, minutes):
    """One case, phase by phase with solve_ivp (RK45, rtol 1e-10): Γcem at the end."""
    y = mvc0(c, i).copy()
    k = np.array(K) / 60.0
    for j in range(round(minutes * 6) * 2):
        phase = j % 2

        def rhs(t, yy, phase=phase):
            gs, ge = group_rates(phase, t / 5.0, c, i)
            return [-k[0] * gs * yy[0], -k[1] * ge * yy[1]]

        sol = solve_ivp(rhs, (0.0, 5.0), y[:, phase], rtol=1e-10, atol=1e-10)
        y[:, phase] = sol.y[:, -1]
    return y


def timed(f, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(million: bool):
    n = 100_000
    c = cases(n)
    fixed8 = {"minutes": 480.0, "k_shoulder": K[0], "k_elbow": K[1]}
    fixed10 = {"minutes": 10.0, "k_shoulder": K[0], "k_elbow": K[1]}

    t0 = time.perf_counter()
    jf.sweep(c, grid=False, fixed=fixed8)
    cold = time.perf_counter() - t0
    t8, res8 = timed(lambda: jf.sweep(c, grid=False, fixed=fixed8))
    t10, res10 = timed(lambda: jf.sweep(c, grid=False, fixed=fixed10))
    rss_sweep = rss_mb()
    tn, cem_np = timed(lambda: numpy_periodic(c, 480.0))
    rss_np = rss_mb()
    sub = 2
    t_sc, cem_sc = timed(lambda: [scipy_case(c, i, 480.0) for i in range(sub)], repeat=1)
    per_scipy = t_sc / sub

    jax_cem = res8.cem_final  # (n, 2, 2)
    np_cem = np.moveaxis(cem_np, -1, 0)
    diff_np = np.max(np.abs(np_cem / jax_cem - 1))
    diff_sc = max(np.max(np.abs(cem_sc[i] / jax_cem[i] - 1)) for i in range(sub))
    # The diffrax path (simulate) on a few cases, 10-minute shifts (cost grows with length).
    diff_ode = 0.0
    for i in range(3):
        p0 = np.array([c["p0_x"][i], c["p0_z"][i]])
        task = jf.Task(
            p0=p0,
            pf=p0 + np.array([c["amplitude"][i], 0.0]),
            push_force=c["push_force"][i],
            duration=600.0,
        )
        s = jf.simulate(task, model=jf.Ma2009(*K), rtol=1e-12, atol=1e-12, max_steps=200_000)
        s = s.summary
        diff_ode = max(diff_ode, float(np.max(np.abs(res10.cem_final[i] / s.cem_final - 1))))

    per8 = t8 / n
    lines = [
        "# Sweep benchmark",
        "",
        f"{n:,} random layouts (p0, amplitude, push force), 8-hour shift (2,880 cycles), "
        "Ma2009 with the fitted k, float64, this machine's CPU, one process "
        "(`python experiments/benchmarks/sweep.py`).",
        "",
        "| | per case | cases/s | vs sweep |",
        "|---|---|---|---|",
        f"| `jaxfatigue.sweep` (periodic, warm, best of 3) | {per8 * 1e6:.1f} µs | "
        f"{1 / per8:,.0f} | 1 |",
        f"| hand-vectorised NumPy (same periodic method) | {tn / n * 1e6:.1f} µs | "
        f"{n / tn:,.0f} | {tn / t8:.2f}× slower |",
        f"| scipy `solve_ivp` loop ({sub} cases timed) | {per_scipy:.2f} s | "
        f"{1 / per_scipy:.3f} | {per_scipy / per8:,.0f}× slower |",
        "",
        f"- cold first sweep (trace + compile + run): {cold:.1f} s",
        f"- 10-minute vs 8-hour shift: {t10 / n * 1e6:.1f} vs {per8 * 1e6:.1f} µs per case "
        f"(ratio {t8 / t10:.3f})",
        f"- largest relative difference in Γcem(end): NumPy {diff_np:.2e}, scipy loop "
        f"{diff_sc:.2e}, diffrax `simulate` at rtol 1e-12 (3 cases, 10 min) {diff_ode:.2e}",
        f"- peak resident memory: {rss_sweep:.0f} MB after the sweeps, {rss_np:.0f} MB after "
        "NumPy (chunks of 4,096 cases bound the sweep's share)",
    ]
    if million:
        big = cases(1_000_000, seed=1)
        t0 = time.perf_counter()
        rb = jf.sweep(big, grid=False, fixed=fixed8)
        tb = time.perf_counter() - t0
        lines.append(
            f"- 1,000,000 cases, 8-hour shift: {tb:.1f} s ({rb.valid.sum():,} valid), "
            f"peak resident memory {rss_mb():.0f} MB"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    Path(__file__).resolve().parents[1].joinpath("SWEEP_BENCHMARK.md").write_text(text)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--million", action="store_true", help="also time 1,000,000 cases")
    main(ap.parse_args().million)
