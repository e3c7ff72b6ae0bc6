import jax
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture(scope="session")
def operator():
    import jaxfatigue as jf

    return jf.winter_operator()
