"""Which muscle groups work and what they carry: the assignment rules every engine shares."""

from typing import Literal

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ._trajectory import PULL, PUSH, REST

Mode = Literal["phase", "phase_signed", "torque_direction"]
MvcMode = Literal["variable", "constant"]
MODES = ("phase", "phase_signed", "torque_direction")
MVC_MODES = ("variable", "constant")
JOINTS = ("shoulder", "elbow")
GROUPS = ("push", "pull")


def group_loads(torque: Float[Array, "2"], *, mode: Mode = "phase") -> Float[Array, "2 2"]:
    """Each group's load Γ_joint (N·m) from the joint torques `[Γ_s, Γ_e]` (flexion positive).

    `phase_signed`: the torque in the group's own direction (push shoulder `+Γ_s`, push elbow
    `−Γ_e`, pull shoulder `−Γ_s`, pull elbow `+Γ_e`), negative where the torque opposes it.
    `phase` and `torque_direction`: its magnitude `|Γ|`. Returns joint × group, shape
    `(2, 2)`.
    """
    ts, te = torque[0], torque[1]
    signed = jnp.array([[ts, -ts], [-te, te]])
    return signed if mode == "phase_signed" else jnp.abs(signed)


def working_groups(torque: Float[Array, "2"], kind, *, mode: Mode = "phase") -> Bool[Array, "2 2"]:
    """Which groups work (joint × group, `(2, 2)`) in a phase of `kind` (0 push, 1 pull,
    2 rest). `phase`, `phase_signed`: the phase's own group. `torque_direction`: whatever the
    phase, the group that produces the joint's torque: shoulder flexors (push group) for
    `Γ_s > 0`, extensors (pull) for `Γ_s < 0`; elbow flexors (pull group) for `Γ_e > 0`,
    extensors (push) for `Γ_e < 0`. Nobody works during a rest."""
    ts, te = torque[0], torque[1]
    working = kind != REST
    if mode == "torque_direction":
        table = jnp.array([[ts > 0, ts < 0], [te < 0, te > 0]])
    else:
        is_push, is_pull = kind == PUSH, kind == PULL
        table = jnp.array([[is_push, is_pull], [is_push, is_pull]])
    return table & working


def end_margin(cem_final, torque_peak):
    """Γcem at the end over the peak load, minus 1, per joint × group (NumPy, any leading
    shape): ≤ 0 at risk by the end; NaN for a group that carries no load."""
    import numpy as np

    load = np.asarray(torque_peak, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.asarray(cem_final, dtype=float) / load - 1.0
    return np.where(load > 0, m, np.nan)


def limiting_group(risk_time, margin=None) -> str | None:
    """The group that limits the job (`"shoulder push"`): the first to reach its risk
    (`risk_time`, `(2, 2)` s), or where none does, the least `margin` (`(2, 2)`, NaN
    ignored); `None` when neither names one. One case of [`limiting_groups`][]."""
    import numpy as np

    risk = np.asarray(risk_time, dtype=float)[None]
    return limiting_groups(risk, None if margin is None else np.asarray(margin)[None])[0]


def limiting_groups(risk_time, margin=None) -> list[str | None]:
    """[`limiting_group`][] for many cases at once (NumPy, vectorised): `risk_time` and
    `margin` `(N, 2, 2)`; one name (or `None`) per case."""
    import numpy as np

    risk = np.asarray(risk_time, dtype=float).reshape(-1, 4)
    if margin is None:
        margin = np.full_like(risk, np.nan)
    margin = np.asarray(margin, dtype=float).reshape(-1, 4)
    reached = np.isfinite(risk).any(axis=1)
    has_margin = np.isfinite(margin).any(axis=1)
    by_risk = np.argmin(np.where(np.isfinite(risk), risk, np.inf), axis=1)
    by_margin = np.argmin(np.where(np.isfinite(margin), margin, np.inf), axis=1)
    pick = np.where(reached, by_risk, by_margin).tolist()
    labels = [f"{j} {g}" for j in JOINTS for g in GROUPS]
    named = (reached | has_margin).tolist()
    return [labels[k] if ok else None for k, ok in zip(pick, named, strict=True)]
