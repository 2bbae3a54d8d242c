"""The steps every DEM point of a case takes: pack the solid, build the model's network, solve it; then rows
and field files.

:func:`electrical` runs a point's electrical problem the way every case does: the solid's container, a
packing of ``n`` elements with ``seed``, the contact bonds, the conductance model's graph, each model's own
electrodes (``dem.electrodes``, rule "auto": the faces themselves for a model that knows its cells' face areas,
the elements touching them otherwise) and one network solve; the wall time of each stage is kept.
:func:`finish` gives every row its element count and its wall time, :func:`write_fields` the point's files for
ParaView (and an ``.npz`` of the arrays the report's pictures are drawn from).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import dem
from common.thermal import ROOM_TEMPERATURE_K
from dem.io import save_arrays
from dem.packing.cache import reused_packing_s

from . import quantities
from .case import row


@dataclass
class ElectricalPoint:
    """One packed, solved point: the solid's container, the domain, the graph, the network solution, the
    electrode specification it was solved with, and the wall time of each stage [s]."""

    container: object
    domain: dem.Domain
    graph: dem.TransportGraph
    solution: dem.NetworkSolution
    spec: dict
    stages_s: dict = field(default_factory=dict)
    started: float = 0.0
    #: the first network solution (at the initial temperature), where a coupled run has replaced ``solution``
    #: by the one at its final temperature
    initial_solution: dem.NetworkSolution | None = None
    #: the material of each element (``materials.PerElement``) of a packing of several bodies, else None
    material: object = None
    #: the conductance model as the sweep names it (a built-in name, an import path, an entry point)
    model: str = ""

    def elapsed_s(self) -> float:
        """Wall time since the point started [s]: everything a user waits for so far."""
        return time.perf_counter() - self.started

    def stage_rows(self) -> list[dict]:
        """One ``stage_s@<stage>`` row per stage."""
        return [row(quantities.stage(k), v) for k, v in self.stages_s.items()]


def electrical(solid, model: str, n: int, seed: int, rho_e: float, spec: dict, *, gap: float = dem.DEFAULT_GAP,
               method: str = "ac-cg", container=None, currents: dict | None = None, bodies=None, regions=None,
               T_K: float = ROOM_TEMPERATURE_K, domain: dem.Domain | None = None) -> ElectricalPoint:
    """Pack ``solid`` with ``n`` elements (``seed``), bond the contacts (``gap``), build ``model`` and solve the
    network at resistivity ``rho_e`` [ohm m] with the electrodes ``spec`` ``{name: (face, volts)}`` and the
    current-driven ones ``currents`` ``{name: (face, amperes)}``.
    ``container``: the solid's container if already made (a CAD solid's triangulated surface at a chosen size);
    default ``solid.container()``.  ``bodies`` (a ``materials.Bodies``) and ``regions`` (``{body: region}``):
    a packing of several bodies (:func:`dem.join`), each element's resistivity its body's at ``T_K`` [K]
    (``rho_e`` is then not read).  ``domain``: a packing given in place of the packer's (a file's,
    :func:`dem.read_packing`; ``n`` and ``seed`` are then not read), bonded here unless it has bonds.

    Stages: ``pack`` (container, packing, contacts) and ``network`` (graph, electrodes, solve).  A packing that
    another point of the sweep made (:mod:`dem.packing.cache`) counts with the time its quench took, as if made
    here: a model is not charged less because another packed first."""
    t0 = time.perf_counter()
    container = solid.container() if container is None else container
    if domain is None:
        domain = dem.pack(container, n=n, seed=seed)
        t0 -= reused_packing_s(domain)  # a packing another point made: its quench counted as if made here
    domain = domain if domain.bonds is not None else domain.with_contacts(gap)
    t1 = time.perf_counter()
    graph = dem.build(domain, model, container)
    material = None
    if bodies is not None:
        graph, material = dem.join(graph, domain, bodies, regions)
        rho_e = material.value("rho_e", T_K)
    driven = dem.electrodes(graph, domain, container, currents) if currents else None
    solution = dem.solve_network(graph, rho_e, dem.electrodes(graph, domain, container, spec) if spec else {},
                                 currents=driven, method=method)
    t2 = time.perf_counter()
    return ElectricalPoint(container, domain, graph, solution, spec, {"pack": t1 - t0, "network": t2 - t1}, t0,
                           material=material, model=model)


def finish(rows: list[dict], n_elements: int, wall_s: float, headline=()) -> list[dict]:
    """Every row gets ``n_elements``; the ``headline`` quantities get ``wall_s`` (the point's cost, for the
    trade plots), the others keep theirs or NaN."""
    for r in rows:
        if r["quantity"] in headline:
            r["wall_s"] = wall_s
        r.setdefault("wall_s", float("nan"))
        r["n_elements"] = n_elements
    return rows


def binned_rows(figure: str, coordinate: str, centres, means, counts) -> list[dict]:
    """``profile:<figure>`` rows of the non-empty bins, the bin centre in column ``coordinate``."""
    return [row(quantities.profile(figure), float(m), **{coordinate: float(c)})
            for c, m, k in zip(centres, means, counts, strict=True) if k > 0]


def write_fields(artifacts, stem: str, domain, point_data: dict, arrays: dict | None = None) -> None:
    """``<stem>.vtp`` (elements with ``point_data``) into the folder ``artifacts``, and, when ``arrays`` is
    given, ``<stem>.npz`` with the centres, radii and those arrays (what the report's pictures read)."""
    folder = Path(artifacts)
    domain.export_vtp(folder / f"{stem}.vtp", point_data=point_data)
    if arrays is not None:
        save_arrays(folder / f"{stem}.npz", {}, x=domain.x, r=domain.r,
                    **{k: np.asarray(v) for k, v in arrays.items()})
