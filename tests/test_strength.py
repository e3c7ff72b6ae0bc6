import jax
import numpy as np
import pytest

import jaxfatigue as jf


def test_chaffin_male_by_hand():
    # theta_s = 30°, theta_e = 90°, computed by hand from the paper's Table 1.
    mvc = jf.ChaffinStrength("male")(np.deg2rad([30.0, 90.0]))
    sh_flex = (227.338 + 0.525 * 90 - 0.296 * 30) * 0.2854  # 265.708 G = 75.8331
    sh_ext = (204.562 + 0.099 * 30) * 0.4957  # 207.532 G
    el_ext = (264.153 + 0.575 * 90 - 0.425 * 30) * 0.2126
    el_flex = (336.29 + 1.544 * 90 - 0.0085 * 8100 - 0.5 * 30) * 0.1913
    np.testing.assert_allclose(mvc, [[sh_flex, sh_ext], [el_ext, el_flex]], rtol=1e-12)
    np.testing.assert_allclose(mvc[0, 0], 75.83306, rtol=1e-6)
    np.testing.assert_allclose(mvc[1, 1], 391.4 * 0.1913, rtol=1e-12)


def test_chaffin_female_straight_arm():
    mvc = jf.ChaffinStrength("female")(np.zeros(2))
    np.testing.assert_allclose(
        mvc, [[227.338 * 0.1495, 204.562 * 0.2485], [264.153 * 0.1153, 336.29 * 0.1005]]
    )


def test_chaffin_gradient_in_degrees():
    g = jax.jacfwd(jf.ChaffinStrength("male"))(np.deg2rad(np.array([30.0, 90.0])))
    # d(shoulder extension)/d theta_s = 0.099 G per degree.
    np.testing.assert_allclose(g[0, 1, 0], 0.099 * 0.4957 * 180 / np.pi)


def test_bad_sex():
    with pytest.raises(ValueError, match="sex must be one of"):
        jf.ChaffinStrength("x")
