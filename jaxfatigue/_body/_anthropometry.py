"""Operator anthropometry: the two-body arm (upper arm; forearm + hand) from segment tables."""

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Real

from .._validation import as_float_array, check, check_choice, is_traced, non_negative, positive

Sex = Literal["male", "female"]
SEXES: tuple[str, ...] = ("male", "female")


class Segment(eqx.Module):
    """One body segment as anthropometric tables give it.

    **Arguments:**

    - `length`: segment length, m.
    - `mass`: segment mass, kg.
    - `com`: centre of mass from the proximal joint, as a fraction of `length`.
    - `gyration`: radius of gyration about the centre of mass, as a fraction of `length`.
    """

    length: Float[Array, ""] = eqx.field(converter=as_float_array)
    mass: Float[Array, ""] = eqx.field(converter=as_float_array)
    com: Float[Array, ""] = eqx.field(converter=as_float_array)
    gyration: Float[Array, ""] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check("segment length", self.length, positive, "> 0 m")
        check("segment mass", self.mass, non_negative, ">= 0 kg")
        check("segment com", self.com, non_negative, ">= 0 (fraction of length)")
        check("segment gyration", self.gyration, non_negative, ">= 0 (fraction of length)")


class Arm(eqx.Module):
    """The paper's arm (assumption A2): two rigid bodies in the sagittal plane.

    Body 1 is the upper arm (shoulder to elbow); body 2 is forearm, wrist and hand as one rigid
    body from the elbow to the **hand point**, the hand's centre of mass, where the tool and the
    hand force act.

    **Arguments:**

    - `upper_length`: shoulder-to-elbow length h_u, m.
    - `upper_mass`: upper-arm mass, kg.
    - `upper_com`: distance shoulder to upper-arm centre of mass, m.
    - `upper_inertia`: upper-arm moment of inertia about its centre of mass, kg·m².
    - `fore_length`: elbow-to-hand-point length, m.
    - `fore_mass`: forearm + hand mass, kg.
    - `fore_com`: distance elbow to the forearm + hand centre of mass, m.
    - `fore_inertia`: forearm + hand moment of inertia about its centre of mass, kg·m².
    """

    upper_length: Float[Array, ""] = eqx.field(converter=as_float_array)
    upper_mass: Float[Array, ""] = eqx.field(converter=as_float_array)
    upper_com: Float[Array, ""] = eqx.field(converter=as_float_array)
    upper_inertia: Float[Array, ""] = eqx.field(converter=as_float_array)
    fore_length: Float[Array, ""] = eqx.field(converter=as_float_array)
    fore_mass: Float[Array, ""] = eqx.field(converter=as_float_array)
    fore_com: Float[Array, ""] = eqx.field(converter=as_float_array)
    fore_inertia: Float[Array, ""] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check("upper_length", self.upper_length, positive, "> 0 m")
        check("fore_length", self.fore_length, positive, "> 0 m")
        for name in ("upper_mass", "upper_inertia", "fore_mass", "fore_inertia"):
            check(name, getattr(self, name), non_negative, ">= 0")

    @classmethod
    def from_segments(cls, upper_arm: Segment, forearm: Segment, hand: Segment) -> "Arm":
        """Combine measured or tabulated segments into the two-body arm.

        Forearm and hand are merged into one body (masses added, centres of mass averaged,
        inertias moved by the parallel-axis theorem). The hand point is the hand's centre of
        mass, at `forearm.length + hand.com * hand.length` from the elbow.
        """
        if not is_traced((upper_arm, forearm, hand)):  # NumPy: no eager JAX operations
            upper_arm, forearm, hand = (
                jax.tree_util.tree_map(np.asarray, s) for s in (upper_arm, forearm, hand)
            )
        c1 = forearm.com * forearm.length
        c2 = forearm.length + hand.com * hand.length
        m = forearm.mass + hand.mass
        c = (forearm.mass * c1 + hand.mass * c2) / m
        inertia = forearm.mass * (
            (forearm.gyration * forearm.length) ** 2 + (c1 - c) ** 2
        ) + hand.mass * ((hand.gyration * hand.length) ** 2 + (c2 - c) ** 2)
        return cls(
            upper_length=upper_arm.length,
            upper_mass=upper_arm.mass,
            upper_com=upper_arm.com * upper_arm.length,
            upper_inertia=upper_arm.mass * (upper_arm.gyration * upper_arm.length) ** 2,
            fore_length=c2,
            fore_mass=m,
            fore_com=c,
            fore_inertia=inertia,
        )


class Operator(eqx.Module):
    """A person doing the task: their arm and their sex (which selects Chaffin's gains).

    **Arguments:**

    - `arm`: the two-body [`jaxfatigue.Arm`][].
    - `sex`: `"male"` or `"female"` (static).
    """

    arm: Arm
    sex: str = eqx.field(static=True, default="male")

    def __check_init__(self):
        check_choice("sex", self.sex, SEXES)


# Winter, Biomechanics and Motor Control of Human Movement (4th ed., 2009), Table 4.1:
# (length / stature, mass / body mass, CoM from proximal / length, gyration about CoM / length).
WINTER_UPPER_ARM = (0.186, 0.028, 0.436, 0.322)
WINTER_FOREARM = (0.146, 0.016, 0.430, 0.303)
WINTER_HAND = (0.108, 0.006, 0.506, 0.297)


#: Shoulder (acromion) height / stature: Winter (2009), Fig. 4.1 (after Drillis & Contini).
WINTER_SHOULDER_HEIGHT = 0.818


def shoulder_height(stature: Real[ArrayLike, ""]) -> Array:
    """The height of the shoulder joint above the floor for a standing operator, m:
    `0.818 × stature` (the origin of the task's frame, from a workstation's floor).

    **Arguments:**

    - `stature`: body height, m.

    **Returns:** the height, m (the same shape).

    **References:** D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed.,
    Wiley 2009, Fig. 4.1 (segment lengths as fractions of the body height, after Drillis &
    Contini 1966), doi:10.1002/9780470549148.
    """
    return WINTER_SHOULDER_HEIGHT * jnp.asarray(stature)


def winter_arm_lengths(stature: float) -> tuple[float, float]:
    """The upper-arm and fore (elbow to hand point) lengths (m) of
    [`winter_operator`][]`(stature)`'s arm, in plain floats: `0.186 H` and
    `(0.146 + 0.506 · 0.108) H`."""
    h = float(stature)
    return WINTER_UPPER_ARM[0] * h, (WINTER_FOREARM[0] + WINTER_HAND[2] * WINTER_HAND[0]) * h


def winter_operator(
    stature: Real[ArrayLike, ""] = 1.88,
    mass: Real[ArrayLike, ""] = 90.0,
    *,
    sex: Sex = "male",
) -> Operator:
    """An operator whose arm follows Winter's segment table (MODEL.md § Anthropometry).

    Defaults are the paper's operator: male, 1.88 m, 90 kg. Differentiable in `stature` and
    `mass`. Winter's table is not sex-specific; `sex` selects Chaffin's strength gains.

    **Arguments:**

    - `stature`: body height H, m.
    - `mass`: body mass M, kg.
    - `sex`: `"male"` or `"female"` (keyword-only).

    **Returns:** an [`jaxfatigue.Operator`][].

    **Raises:** `ValueError` if `stature` or `mass` is not positive, or `sex` is unknown.

    **References:** D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed.,
    Wiley 2009, Table 4.1. doi:10.1002/9780470549148
    """
    stature = check("stature", stature, positive, "> 0 m")
    mass = check("mass", mass, positive, "> 0 kg")
    check_choice("sex", sex, SEXES)
    concrete = not is_traced((stature, mass))
    # Concrete values are combined in NumPy (no JAX op to dispatch), then become arrays.
    xp = np if concrete else jnp
    stature = xp.asarray(stature, dtype=float)
    mass = xp.asarray(mass, dtype=float)

    def seg(row):
        lf, mf, cf, gf = row
        return Segment(lf * stature, mf * mass, cf, gf)

    arm = Arm.from_segments(seg(WINTER_UPPER_ARM), seg(WINTER_FOREARM), seg(WINTER_HAND))
    return Operator(arm, sex=sex)
