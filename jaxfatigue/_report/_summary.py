"""What the report's parts share: names, the published spread of k, a task's summary."""

import numpy as np

from jaxfatigue import GROUPS as GROUPS
from jaxfatigue import JOINTS as JOINTS
from jaxfatigue._task._groups import limiting_group

#: The horizon (s) over which risk times are given when none is reached within the work.
HORIZON = 8 * 3600.0
#: Published spread of Ma's k between people (mean, SD, 1/min): Ma et al., arXiv:1402.1713
#: (40 men, shoulder) and Yi et al. (elbow; see jaxfatigue.Population.male's sources).
K_SPREAD = {"k_shoulder": (1.02, 0.49), "k_elbow": (0.96, 0.29)}


def earliest(risk: np.ndarray) -> tuple[float, str | None]:
    """The earliest risk time (s) over joint × group and the group's name."""
    return float(np.min(risk)), limiting_group(risk)


def summary(jf, task, operator, model, kw):
    """The summary of a whole task: the exact periodic path where the model has one."""
    if type(model).exact_periodic:
        s = jf.periodic_summary(task, operator, model, jf.ChaffinStrength(operator.sex), **kw)
    else:
        s = jf.simulate(task, operator, model, **kw).summary
    return {k: np.asarray(getattr(s, k)) for k in ("mvc_initial", "cem_final", "risk_time")}
