"""Cold (trace + compile + run) vs warm (run only) cost of `simulate` for the paper's task,
measured in one process, and the cost of the `jaxfatigue simulate` command as a whole.

    python experiments/benchmarks/simulate_timing.py
"""

import statistics
import subprocess
import sys
import time

import jax

import jaxfatigue as jf


def timed(f):
    t = time.perf_counter()
    jax.block_until_ready(f())
    return time.perf_counter() - t


def main():
    with jax.enable_x64(True):
        cold = timed(lambda: jf.simulate().summary)
        warm = [timed(lambda: jf.simulate().summary) for _ in range(5)]
        k = [timed(lambda: jf.simulate(model=jf.Ma2009(0.2, 0.3)).summary) for _ in range(3)]
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "jaxfatigue", "simulate"], check=True, capture_output=True
    )
    cli = time.perf_counter() - t
    w = statistics.median(warm)
    print("simulate, paper 20 cm task (37 min, 444 phases, 28,860 samples), this machine:")
    print(f"  cold (first call: trace + compile + run): {cold:.2f} s")
    print(f"  warm (same inputs, median of 5):          {w:.3f} s   cold/warm = {cold / w:.0f}x")
    print(f"  warm, new k values (median of 3):         {statistics.median(k):.3f} s")
    print(f"  `python -m jaxfatigue simulate` process:  {cli:.2f} s (imports + cold call)")


if __name__ == "__main__":
    main()
