"""Each subject fitted alone, one parameter at a time: the no-pooling comparison of a
hierarchical fit (its shrinkage)."""

from collections.abc import Sequence

import numpy as np
from jaxtyping import Array, Float

from .._fatigue._ma import AbstractFatigueModel
from .._fit._data import EnduranceData
from .._fit._fit import JOINT_SUFFIX, fit


def independent_fits(
    model: AbstractFatigueModel, data: EnduranceData, *, params: Sequence[str]
) -> Float[Array, "S p"]:
    """Each subject's parameters fitted independently by [`jaxfatigue.fit`][] (least
    squares in log endurance time), one joint's parameter at a time from that joint's holds,
    the other parameters fixed at `model`'s values.

    **Arguments:** `model`: the starting point; `data`: endurance data; `params`: names that
    end in `_shoulder` or `_elbow` (a parameter of another kind cannot be split by joint).

    **Returns:** `(S, p)` values in the model's units, in the data's subject order; `NaN`
    where a subject has fewer than 2 holds of the parameter's joint (the fit's standard error
    needs more points than parameters).

    **Raises:** `ValueError` for a parameter that names no joint; `TypeError` for capacity data.
    """
    if not isinstance(data, EnduranceData):
        raise TypeError(f"independent_fits takes EnduranceData, got {type(data).__name__}")
    out = np.full((len(data.subjects), len(params)), np.nan)
    joint, sidx = np.asarray(data.joint), np.asarray(data.subject_index)
    f, et = np.asarray(data.relative_load), np.asarray(data.endurance_time)
    for k, name in enumerate(params):
        suffix = [j for j, s in enumerate(JOINT_SUFFIX) if name.endswith(s)]
        if not suffix:
            raise ValueError(f"independent_fits: {name!r} names no joint (_shoulder/_elbow)")
        j = suffix[0]
        counts = np.bincount(sidx[joint == j], minlength=len(data.subjects))
        keep = (joint == j) & (counts[sidx] >= 2)
        if not keep.any():
            continue
        ids = [data.subjects[i] for i in sidx[keep]]
        sub = EnduranceData(joint[keep], f[keep], et[keep], subject=ids)
        res = fit(model, sub, params=[name])
        for s, value in zip(sub.subjects, np.asarray(res.value)[:, 0], strict=True):
            out[data.subjects.index(s), k] = value
    return out
