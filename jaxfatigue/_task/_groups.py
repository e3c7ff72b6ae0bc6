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
