"""Posture-dependent joint strength Γ_MVC (Chaffin's static strength prediction)."""

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._validation import as_float_array, check, check_choice, positive
from ._anthropometry import SEXES


class AbstractStrength(eqx.Module):
    """A strength model: maximal voluntary joint torques as a function of posture.

    Subclasses implement `__call__(q) -> Γ_MVC` of shape `(2, 2)`, laid out as every
    joint × group array in jaxfatigue: rows `[shoulder, elbow]`, columns `[push, pull]`, i.e.
    `[[shoulder flexion, shoulder extension], [elbow extension, elbow flexion]]`, in N·m.
    """

    @abc.abstractmethod
    def __call__(self, q: Float[ArrayLike, "2"]) -> Float[Array, "2 2"]:
        raise NotImplementedError


# (constant, coefficients...) and the sex gains G, from the paper's Table 1 (Chaffin 1999).
_GAINS = {
    "male": {"elbow_flex": 0.1913, "elbow_ext": 0.2126, "sh_flex": 0.2854, "sh_ext": 0.4957},
    "female": {"elbow_flex": 0.1005, "elbow_ext": 0.1153, "sh_flex": 0.1495, "sh_ext": 0.2485},
}


class ChaffinStrength(AbstractStrength):
    """Chaffin's static strength prediction as tabulated in the paper (Table 1).

    With `θs`, `θe` in **degrees** (MODEL.md angles):

    - elbow flexion `(336.29 + 1.544 θe − 0.0085 θe² − 0.5 θs) G`
    - elbow extension `(264.153 + 0.575 θe − 0.425 θs) G`
    - shoulder flexion `(227.338 + 0.525 θe − 0.296 θs) G`
    - shoulder extension `(204.562 + 0.099 θs) G`

    **Arguments:**

    - `sex`: `"male"` or `"female"` (static), selecting the gains G.

    **References:** D. B. Chaffin, G. B. J. Andersson, B. J. Martin, *Occupational
    Biomechanics*, 3rd ed., Wiley 1999. ISBN 978-0-471-24697-8. Sakka et al. 2015, Table 1,
    doi:10.1504/IJHFMS.2015.068117
    """

    sex: str = eqx.field(static=True, default="male")

    def __check_init__(self):
        check_choice("sex", self.sex, SEXES)

    def __call__(self, q: Float[ArrayLike, "2"]) -> Float[Array, "2 2"]:
        """Γ_MVC (N·m), shape `(2, 2)` (rows shoulder/elbow, columns push/pull), at joint
        angles `q = [theta_s, theta_e]` in **radians**."""
        g = _GAINS[self.sex]
        ts, te = jnp.rad2deg(jnp.asarray(q))
        elbow_flex = (336.29 + 1.544 * te - 0.0085 * te**2 - 0.5 * ts) * g["elbow_flex"]
        elbow_ext = (264.153 + 0.575 * te - 0.425 * ts) * g["elbow_ext"]
        sh_flex = (227.338 + 0.525 * te - 0.296 * ts) * g["sh_flex"]
        sh_ext = (204.562 + 0.099 * ts) * g["sh_ext"]
        return jnp.array([[sh_flex, sh_ext], [elbow_ext, elbow_flex]])


class ScaledStrength(AbstractStrength):
    """Another strength model's Γ_MVC times a factor per joint: one person's strength
    relative to the equation's (population-mean) prediction, for both groups of the joint.

    **Arguments:**

    - `base`: the strength model (e.g. [`jaxfatigue.ChaffinStrength`][]).
    - `factor`: `[shoulder, elbow]` multipliers, `> 0` (1: the equation).

    **Raises:** `ValueError` for a factor that is not `> 0` and finite.
    """

    base: AbstractStrength
    factor: Float[Array, "2"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        if jnp.shape(self.factor) != (2,):
            raise ValueError(f"factor must have shape (2,), got {jnp.shape(self.factor)}")
        check("strength factor", self.factor, positive, "> 0")

    @property
    def sex(self) -> str:
        return self.base.sex

    def __call__(self, q: Float[ArrayLike, "2"]) -> Float[Array, "2 2"]:
        return self.base(q) * self.factor[:, None]
