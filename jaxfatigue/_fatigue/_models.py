"""The named fatigue models (for the CLI and for comparisons): presets, units, citations."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ma import AbstractFatigueModel, Ma2009, MaRecovery
from ._three_compartment import FREY_LAW_2012, LOOFT_2018, XIA_2008, ThreeCompartment

MA_2009 = (
    "L. Ma, D. Chablat, F. Bennis, W. Zhang, A new simple dynamic muscle fatigue model and its "
    "validation, Int. J. Ind. Ergon. 39(1):211-220, 2009, doi:10.1016/j.ergon.2008.04.004; "
    "k = 0.17 / 0.24 min⁻¹ from Sakka et al. 2015, doi:10.1504/IJHFMS.2015.068117"
)
MA_2010 = (
    "L. Ma, D. Chablat, F. Bennis, W. Zhang, F. Guillaume, Virtual and Physical Prototyping "
    "5(3):123-137, 2010, doi:10.1080/17452759.2010.504056 (form not confirmed against the "
    "primary text; default R a placeholder)"
)


class ModelInfo(eqx.Module):
    """A named model: how to build its preset, what its parameters mean, where it is from."""

    name: str = eqx.field(static=True)
    description: str = eqx.field(static=True)
    factory: object = eqx.field(static=True)
    units: dict = eqx.field(static=True)
    citation: str = eqx.field(static=True)

    @property
    def exact_periodic(self) -> bool:
        """Whether the model has the exact periodic fast path
        ([`jaxfatigue.periodic_summary`][])."""
        return type(self.factory()).exact_periodic

    def preset(self, **overrides) -> AbstractFatigueModel:
        """The preset model, with the given fields replaced (e.g. `k_shoulder=1.0`)."""
        model = self.factory()
        if overrides:
            model = eqx.tree_at(
                lambda m: [getattr(m, k) for k in overrides],
                model,
                [jnp.asarray(float(v)) for v in overrides.values()],
            )
            type(model).__check_init__(model)
        return model


_MA_UNITS = {"k_shoulder": "1/min", "k_elbow": "1/min"}
_3CC_UNITS = {
    "F_shoulder": "1/s",
    "F_elbow": "1/s",
    "R_shoulder": "1/s",
    "R_elbow": "1/s",
    "r_shoulder": "-",
    "r_elbow": "-",
    "LD": "1/s",
    "LR": "1/s",
}

MODELS: dict[str, ModelInfo] = {
    "ma2009": ModelInfo(
        "ma2009",
        "Ma et al. 2009, no recovery (the paper's model and rates)",
        Ma2009,
        _MA_UNITS,
        MA_2009,
    ),
    "ma-recovery": ModelInfo(
        "ma-recovery",
        "Ma-type model with recovery R (Γ_MVC − Γcem) while resting",
        MaRecovery,
        {**_MA_UNITS, "R_shoulder": "1/min", "R_elbow": "1/min"},
        MA_2010,
    ),
    "3cc": ModelInfo(
        "3cc",
        "three-compartment model (Xia & Frey-Law 2008), Frey-Law 2012 F and R",
        ThreeCompartment.frey_law_2012,
        _3CC_UNITS,
        XIA_2008 + "; " + FREY_LAW_2012,
    ),
    "3cc-r": ModelInfo(
        "3cc-r",
        "3CC with rest-recovery multiplier r = 15 while resting (Looft et al. 2018)",
        ThreeCompartment.looft_2018,
        _3CC_UNITS,
        LOOFT_2018,
    ),
}


def registered_name(model: "AbstractFatigueModel | str", function: str = "model") -> str:
    """The registry name of a model given by name or as an object: the entry whose preset
    has the object's type and static options, and whose other fields (not rates of
    `ModelInfo.units`) the object leaves as they are. **Raises:** `TypeError` for something
    that is not a model; `ValueError` naming `function` and the registered models
    otherwise."""
    if isinstance(model, str):
        return get_model(model).name
    if not isinstance(model, AbstractFatigueModel):
        raise TypeError(
            f"{function}: model must be a fatigue model (e.g. jf.Ma2009()) or one of "
            f"{', '.join(MODELS)}, got {type(model).__name__}"
        )
    for name, info in MODELS.items():
        preset = info.preset()
        if jax.tree.structure(preset) != jax.tree.structure(model):
            continue
        same = all(
            f.name in info.units
            or np.allclose(np.asarray(getattr(model, f.name)), np.asarray(getattr(preset, f.name)))
            for f in dataclasses.fields(model)
            if eqx.is_array(getattr(model, f.name))
        )
        if same:
            return name
    raise ValueError(
        f"{function}: a {type(model).__name__} with the options of no registered model "
        f"({', '.join(MODELS)}: static options, and fields other than the rates, as the "
        "preset's)"
    )


def registry_entry(
    model: "AbstractFatigueModel | str", function: str = "registry_entry"
) -> tuple[str, dict]:
    """A model given by name or as an object, as the registry knows it: what
    [`jaxfatigue.sweep`][] and [`jaxfatigue.reporting.build_report`][] build their cases
    and operator from.

    **Arguments:** `model`, a fatigue model (e.g. `jf.MaRecovery(k_shoulder=2.0)`) or a name
    of [`jaxfatigue.fatigue.MODELS`][]; `function`, the caller named in errors.

    **Returns:** `(name, rates)`: the registry name (the entry whose preset has the
    object's type and static options) and the object's rates in the registry's units
    (`ModelInfo.units`; `{}` for a name, whose preset's rates apply).

    **Raises:** `TypeError` for something that is not a model or a name; `ValueError` for a
    model with the options of no registered one, or whose rates are not scalars."""
    name = registered_name(model, function)
    if isinstance(model, str):
        return name, {}
    rates = {k: getattr(model, k) for k in MODELS[name].units}
    batched = [k for k, v in rates.items() if jnp.ndim(v) != 0]
    if batched:
        raise ValueError(
            f"{function}: the model's {', '.join(batched)} must be scalars (one model for "
            "every case); sweep a rate with an axis instead"
        )
    return name, {k: float(v) for k, v in rates.items()}


def get_model(name: str) -> ModelInfo:
    """The [`jaxfatigue.fatigue.ModelInfo`][] of a named model (`ma2009`, `ma-recovery`, `3cc`,
    `3cc-r`). **Raises:** `ValueError` for an unknown name."""
    if name not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {name!r}")
    return MODELS[name]
