from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)

# The suite's compiled programs are kept on disk between its processes (the two xdist workers,
# the default run and the slow set): JAX's persistent compilation cache, in the checkout's
# `.pytest_cache` (git-ignored; a clean checkout starts empty). A program compiled by one worker
# is loaded, not recompiled, by the other and by the slow set. Only this test process is
# configured (the CLI's own cache is tested in its subprocesses, which set theirs), and JAX
# leaves out programs with host callbacks (Equinox's in-graph checks), so what the tests
# compute is unchanged: a kept program is the same XLA executable.
_CACHE = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-compilation-cache"
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
try:  # JAX bounds the cache (least recently used out) only with `filelock` installed
    import filelock  # noqa: F401

    jax.config.update("jax_compilation_cache_max_size", 2 * 1024**3)
except ImportError:  # unbounded: `rm -rf .pytest_cache` clears it
    pass


@pytest.fixture(scope="session")
def operator():
    import jaxfatigue as jf

    return jf.winter_operator()


def _mappings() -> int:
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Free the compiled programs when a worker holds many: every XLA CPU executable keeps
    ~3 memory mappings per compiled module (~600 for a `simulate`), and at the kernel's
    `vm.max_map_count` (65,530 here) the next compile dies inside XLA (SIGSEGV or abort in
    `backend_compile_and_load`), as CI's slow set did after ~80 compile-heavy tests in one
    worker. `jax.clear_caches()` releases them. Only between test modules: cleared in the
    middle of `test_fit_population.py` (per test), a later NumPyro run failed inside its
    sampler's vmap."""
    yield
    if _mappings() > 30_000:
        import gc

        jax.clear_caches()
        gc.collect()
