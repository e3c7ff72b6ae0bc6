"""Joint range of motion: the postures a body can take, from published goniometry norms.

MODEL.md's angles map directly onto the clinical ones: `theta_s` (upper arm from the downward
vertical, flexion positive) is shoulder flexion (negative: extension) in the sagittal plane,
and `theta_e` is elbow flexion (0 = straight arm).
"""

import math
import warnings

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

AAOS = (
    "American Academy of Orthopaedic Surgeons, Joint Motion: Method of Measuring and "
    "Recording, 1965; average ranges as tabulated by C. C. Norkin, D. J. White, Measurement "
    "of Joint Motion: A Guide to Goniometry, F. A. Davis (Table A.1): shoulder flexion 180°, "
    "extension 60°; elbow flexion 150°, extension 0°"
)
BOONE_AZEN_1979 = (
    "D. C. Boone, S. P. Azen, Normal range of motion of joints in male subjects, J. Bone "
    "Joint Surg. Am. 61(5):756-759, 1979 (109 males, 18 months to 54 years; means as "
    "tabulated by Norkin & White, Table A.1): shoulder flexion 167°, extension 62°; elbow "
    "flexion 143°"
)

JOINT_NAMES = ("shoulder", "elbow")
MOTIONS = (("extension", "flexion"), ("extension", "flexion"))


class RangeOfMotion(eqx.Module):
    """Limits of the two joints' sagittal motion, in **degrees** (MODEL.md's angles; static
    floats, not differentiated):

    - `shoulder_min`, `shoulder_max`: `theta_s` limits, i.e. −(shoulder extension) and
      shoulder flexion (default −60° and 180°, AAOS).
    - `elbow_min`, `elbow_max`: `theta_e` limits, i.e. −(elbow hyperextension) and elbow
      flexion (default 0° and 150°, AAOS).
    - `citation`: the source (static).

    The sources give population means of healthy adults' passive or active range, not
    sex-specific values (Boone & Azen measured males only): a posture at the limit is already
    extreme for half of the population, so treat the limits as the outer edge of what can be
    recommended, not as a comfort zone. Chaffin's strength equations (MODEL.md) state no
    validity range of their own in the sources available to us, so none is applied.

    **Raises:** `ValueError` if a limit is not finite or `min >= max`.

    **References:** AAOS 1965 and Boone & Azen 1979 (doi:10.2106/00004623-197961050-00017),
    both as tabulated in Norkin & White, *Measurement of Joint Motion*, Table A.1.
    """

    shoulder_min: float = eqx.field(static=True, converter=float, default=-60.0)
    shoulder_max: float = eqx.field(static=True, converter=float, default=180.0)
    elbow_min: float = eqx.field(static=True, converter=float, default=0.0)
    elbow_max: float = eqx.field(static=True, converter=float, default=150.0)
    citation: str = eqx.field(static=True, default=AAOS)

    def __check_init__(self):
        for joint in JOINT_NAMES:
            lo, hi = getattr(self, f"{joint}_min"), getattr(self, f"{joint}_max")
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(
                    f"{joint} range of motion must be finite with min < max (degrees), got "
                    f"[{lo!r}, {hi!r}]"
                )

    @classmethod
    def aaos(cls) -> "RangeOfMotion":
        """AAOS (1965) average ranges: shoulder −60° … 180°, elbow 0° … 150° (the default)."""
        return cls(citation=AAOS)

    @classmethod
    def boone_azen_1979(cls) -> "RangeOfMotion":
        """Boone & Azen (1979) male means: shoulder −62° … 167°, elbow 0° … 143°."""
        return cls(-62.0, 167.0, 0.0, 143.0, citation=BOONE_AZEN_1979)

    @property
    def limits(self) -> Float[Array, "2 2"]:
        """`[[shoulder_min, shoulder_max], [elbow_min, elbow_max]]`, rad."""
        deg = [[self.shoulder_min, self.shoulder_max], [self.elbow_min, self.elbow_max]]
        return jnp.deg2rad(jnp.asarray(deg))

    def excess(self, q: Float[ArrayLike, "*batch 2"]) -> Float[Array, "*batch 2"]:
        """How far (rad, ≥ 0) each joint angle of `q = [theta_s, theta_e]` lies outside its
        range; 0 inside."""
        q = jnp.asarray(q)
        lim = self.limits
        return jnp.maximum(lim[:, 0] - q, 0.0) + jnp.maximum(q - lim[:, 1], 0.0)

    def contains(self, q: Float[ArrayLike, "*batch 2"]) -> Bool[Array, "*batch"]:
        """Whether both joint angles of `q` (rad) lie within their ranges."""
        return jnp.all(self.excess(q) <= 0.0, axis=-1)


def resolve(range_of_motion) -> RangeOfMotion | None:
    """The `range_of_motion=` option of the public functions: `None` or `True` → the AAOS
    ranges, `False` → `None` (no check), a `RangeOfMotion` → itself."""
    if range_of_motion is None or range_of_motion is True:
        return RangeOfMotion.aaos()
    if range_of_motion is False:
        return None
    if not isinstance(range_of_motion, RangeOfMotion):
        raise TypeError(
            f"range_of_motion must be a RangeOfMotion, None or False, got {range_of_motion!r}"
        )
    return range_of_motion


class RangeOfMotionWarning(UserWarning):
    """A posture of the task lies outside the joints' range of motion."""


def describe_violation(q_deg: np.ndarray, rom: RangeOfMotion, where: str) -> str | None:
    """A sentence naming the joint, its angle and the limit it passes at `where`, or `None`
    when the posture `q_deg = [theta_s, theta_e]` (degrees) is inside the ranges."""
    parts = []
    for j, joint in enumerate(JOINT_NAMES):
        lo = float(getattr(rom, f"{joint}_min"))
        hi = float(getattr(rom, f"{joint}_max"))
        angle = float(q_deg[j])
        if angle > hi:
            parts.append(f"{joint} {MOTIONS[j][1]} {angle:.1f}° > {hi:g}°")
        elif angle < lo:
            parts.append(f"{joint} {MOTIONS[j][0]} {-angle:.1f}° > {-lo:g}°")
    if not parts:
        return None
    return f"{where}: " + ", ".join(parts)


def path_postures(task, operator, samples: int = 33) -> np.ndarray:
    """Joint angles (degrees, `(samples, 2)`) along the straight hand path from `p0` to `pf`
    (NumPy; concrete inputs, reachable path)."""
    p0, pf = np.asarray(task.p0, dtype=float), np.asarray(task.pf, dtype=float)
    lu, lf = float(operator.arm.upper_length), float(operator.arm.fore_length)
    return postures_between(p0, pf, lu, lf, samples)


def postures_between(p0, pf, lu: float, lf: float, samples: int = 33) -> np.ndarray:
    """[`path_postures`][] from the hand positions `p0`, `pf` (m) and the arm's upper and
    fore lengths `lu`, `lf` (m): NumPy only, no Module to build (cheap per sweep case)."""
    p0, pf = np.asarray(p0, dtype=float), np.asarray(pf, dtype=float)
    lam = np.linspace(0.0, 1.0, samples)[:, None]
    p = p0 + lam * (pf - p0)
    c = np.clip((np.sum(p * p, axis=1) - lu**2 - lf**2) / (2 * lu * lf), -1.0, 1.0)
    theta_e = np.arctan2(np.sqrt(1.0 - c * c), c)
    phi = np.arctan2(p[:, 0], -p[:, 1])
    phi = np.where(phi <= -np.pi / 2, phi + 2 * np.pi, phi)
    theta_s = phi - np.arctan2(lf * np.sin(theta_e), lu + lf * np.cos(theta_e))
    return np.rad2deg(np.stack([theta_s, theta_e], axis=1))


def worst_posture(q_deg: np.ndarray, rom: RangeOfMotion) -> int:
    """Index of the posture (rows of `q_deg`, degrees) farthest outside `rom` (NumPy, so
    that it also works while a caller's function is traced)."""
    lo = np.array([float(rom.shoulder_min), float(rom.elbow_min)])
    hi = np.array([float(rom.shoulder_max), float(rom.elbow_max)])
    excess = np.maximum(lo - q_deg, 0.0) + np.maximum(q_deg - hi, 0.0)
    return int(np.argmax(np.sum(excess, axis=1)))


def warn_outside_range(task, operator, rom: RangeOfMotion | None, *, stacklevel: int = 3):
    """Warn (`RangeOfMotionWarning`) when the hand path asks for a posture outside `rom`."""
    if rom is None:
        return
    q = path_postures(task, operator)
    worst = worst_posture(q, rom)
    p = np.asarray(task.p0) + np.linspace(0, 1, len(q))[worst] * (
        np.asarray(task.pf) - np.asarray(task.p0)
    )
    msg = describe_violation(q[worst], rom, f"hand at {np.round(p, 4).tolist()} m")
    if msg is not None:
        warnings.warn(
            f"the task's posture leaves the joints' range of motion ({msg}; limits from "
            f"{rom.citation.split(',')[0]}); the prediction is for a posture a person "
            "cannot take",
            RangeOfMotionWarning,
            stacklevel=stacklevel,
        )
