"""What the two rest searches of [`jaxfatigue.design_rest`][] share (the MaRecovery fast
path's and the three-compartment engine's): their infeasibility errors and the choice among
candidate periods."""

import numpy as np


def no_rest_helps(cands, margin: float) -> ValueError:
    """The error when a rested operator reaches the risk within the work between rests."""
    which = f"{int(cands[0])} cycles" if len(cands) == 1 else "even one cycle"
    return ValueError(
        f"infeasible: a rested operator reaches the risk within {which} of work "
        f"(margin {margin:g}); no rest between them can help: lower the force, change "
        "the layout, or rest more often"
    )


def rest_too_short(rest_s: float, margin: float) -> ValueError:
    """The error when even a rest after every cycle is not enough."""
    return ValueError(
        f"infeasible: even with a rest of {rest_s:g} s after every cycle a group "
        f"reaches its risk (margin {margin:g}); lengthen the rest, lower the force or "
        "change the layout"
    )


def least_total(total: np.ndarray) -> int:
    """The candidate (sorted by cycles between rests) with the least total rest; ties go to
    the most cycles between rests (the fewest rests)."""
    return len(total) - 1 - int(np.argmin(total[::-1]))
