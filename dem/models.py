"""The conductance models by name: ``build(domain, model, container) -> TransportGraph``.

``dem-paper``     the paper's transmission surfaces on the contact graph (:mod:`dem.surfaces`, eqs. 2-5).
``dem-laguerre``  two-point flux on the radical tessellation of the packing, clipped exactly by the solid
                  (:mod:`dem.laguerre`; needs ``container``); passes the patch test.

Register another model in :data:`MODELS` to run it beside these through every case.
"""

from __future__ import annotations

from .graph import TransportGraph
from .laguerre import laguerre_model
from .surfaces import paper_model

#: registry of conductance models, by name: ``model(domain, container) -> TransportGraph``
MODELS = {"dem-paper": paper_model, "dem-laguerre": laguerre_model}


def build(domain, model: str = "dem-paper", container=None) -> TransportGraph:
    """The transport graph of ``domain`` under ``model`` (a :data:`MODELS` name); ``container`` (the packed
    solid) for models that clip by the solid's surface."""
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; valid: {', '.join(MODELS)}")
    return MODELS[model](domain, container)
