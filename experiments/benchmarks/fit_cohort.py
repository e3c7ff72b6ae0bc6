"""Cohort fit benchmark: 1,000 synthetic subjects, each with 9 endurance times per joint
(f = 0.1 … 0.9, true k log-normal around 1 min⁻¹, log-normal noise of SD 0.1), fitted

- by `jaxfatigue.fit`: one vmapped, jitted L-BFGS optimisation, endurance times from diffrax
  (an event per hold), gradients and Hessians through the solve in forward mode;
- one subject at a time by `scipy.optimize.least_squares` on the closed form
  MET = −ln f / (k f) (log residuals, log-parameters: the same problem).

All in this process, on this machine. Run: `python experiments/benchmarks/fit_cohort.py`.
The synthetic data are generated here (seeded); nothing is read from data/.
"""

import os
import statistics
import time

import jax
import numpy as np
from scipy.optimize import least_squares

import jaxfatigue as jf

S, LOADS = 1000, np.linspace(0.1, 0.9, 9)


def met(k, f):
    return -np.log(f) / (k / 60.0 * f)


def cohort(seed=0):
    rng = np.random.default_rng(seed)
    k_true = rng.lognormal(0.0, 0.4, (S, 2))
    et = met(k_true[:, :, None], LOADS[None, None, :]) * np.exp(
        0.1 * rng.standard_normal((S, 2, len(LOADS)))
    )
    subject = np.repeat([f"s{i}" for i in range(S)], 2 * len(LOADS))
    joint = np.tile(np.repeat([0, 1], len(LOADS)), S)
    f = np.tile(LOADS, 2 * S)
    return k_true, et, jf.EnduranceData(joint, f, et.reshape(-1), subject=subject)


def scipy_fit(et):
    j = np.repeat([0, 1], len(LOADS))
    f = np.tile(LOADS, 2)
    y = np.log(et.reshape(-1))

    def residuals(u):
        return np.log(met(np.exp(u)[j], f)) - y

    out = least_squares(residuals, np.log([0.17, 0.24]))
    return np.exp(out.x)


def main():
    with jax.enable_x64(True):
        k_true, et, data = cohort()
        t = time.perf_counter()
        res = jf.fit(jf.Ma2009(), data)
        jax.block_until_ready(res.value)
        cold = time.perf_counter() - t
        warm = []
        for _ in range(3):
            t = time.perf_counter()
            res = jf.fit(jf.Ma2009(), data)
            jax.block_until_ready(res.value)
            warm.append(time.perf_counter() - t)
    scipy_times, k_scipy = [], None
    for _ in range(3):
        t = time.perf_counter()
        k_scipy = np.array([scipy_fit(et[i]) for i in range(S)])
        scipy_times.append(time.perf_counter() - t)
    warm_s, scipy_s = statistics.median(warm), statistics.median(scipy_times)
    value, converged = np.asarray(res.value), np.asarray(res.converged)
    steps = np.asarray(res.num_steps)
    print(f"machine: {os.cpu_count()} CPU cores, jax {jax.__version__}, {jax.devices()[0]}")
    print(f"{S} subjects x 18 endurance points, float64")
    print(f"jaxfatigue.fit cold (trace + compile + run): {cold:7.2f} s")
    print(f"jaxfatigue.fit warm (median of 3):            {warm_s:7.2f} s")
    print(f"scipy least_squares loop (median of 3):       {scipy_s:7.2f} s")
    print(f"ratio scipy / jaxfatigue: warm {scipy_s / warm_s:.2f}x, cold {scipy_s / cold:.2f}x")
    print(
        f"converged: {int(converged.sum())}/{S}; steps max {int(steps.max())}; "
        f"max |k_jax - k_scipy| / k = {np.max(np.abs(value - k_scipy) / k_scipy):.2e}; "
        f"median |k - k_true| / k_true = {np.median(np.abs(value - k_true) / k_true):.3f}"
    )


if __name__ == "__main__":
    main()
