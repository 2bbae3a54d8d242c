"""One point of a scene: a DEM model at (N, seed), or the FEM at (order, h); rows, and the arrays the field
comparison reads.

DEM (:func:`solve_dem`, :func:`dem_rows`): the pipeline of every case (``workbench.pipeline.electrical``: pack,
bond, build, each model's own electrodes, one network solve), current-driven electrodes included; with Joule
heating, the sources of that one solution heat the network (``dem.thermal``), the held faces held the model's
own way (``dem-laguerre``: the faces themselves, boundary branches ``lam a_i / h_i``; ``dem-paper``: the
elements touching them, the paper's rule).  A DEM value

- at a point: the least-squares linear fit over the elements within 2.5 rbar (:func:`workbench.fields.point_value`,
  at least the 10 nearest), evaluated at the point;
- over a face: the elements touching the face (``dem.on_face``), weighted by their cell's area on the face where
  the model knows it, by their volume otherwise (a cell-centre value: the face's own where the field's normal
  gradient vanishes, as on an insulated face, an offset of order rbar times that gradient otherwise);
- over a region: the volume-weighted mean over the elements whose centres lie in it;
- along a line: volume-weighted bin means of the elements within ``band_m`` (2 rbar by default) of the segment.

FEM (:func:`solve_fem`, :func:`fem_rows`): the solid meshed by gmsh at h (curved 10-node tetrahedra for P2),
``fem_reference.solve_conduction`` with the same electrodes (current-driven ones as equipotentials with their
total current), ``solve_heat`` for Joule heating (held faces as Dirichlet surfaces); values at points, face
means over the facets, region means over the quadrature points, lines at points along them.  The finest mesh
of the highest order also writes its field (mesh and degrees of freedom) for the field comparison.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import dem
from common.files import atomic_path
from common.thermal import ROOM_TEMPERATURE_K, Boundary, Coupling, Drive, Stepping, ThermalRunaway
from dem import thermal as th
from dem.io import save_arrays
from materials import Bodies

from .. import pipeline, quantities
from ..case import row
from ..fields import binned, point_value
from ..kinds import fem_order
from ..surface_error import geometry_rows
from . import manufactured

FIT_RADIUS = 2.5  # rbar: the elements of a point value
BAND = 2.0  # rbar: the default half-width of a line's band
RECORDS = 10  # samples of the mean rise in time
DOFS_PER_VOLUME = 8.0  # P2 degrees of freedom per h^3 of volume, measured on the plate and the bus bar


# -- the FEM meshes a scene needs --------------------------------------------------------------------------
def fem_meshes(scene) -> dict:
    """``{order: (h [m], ...)}`` coarse to fine (:class:`workbench.scene.FemPlan`)."""
    plan = scene.fem
    if plan.h_m is not None:
        return {o: tuple(sorted(plan.h_m[o], reverse=True)) for o in plan.orders}
    h0 = half_thickness(scene)
    hs = h0 * 2.0 ** (-0.5 * np.arange(plan.levels))
    vol = scene.solid_object().volume
    h_min = (DOFS_PER_VOLUME * vol / plan.max_dofs) ** (1 / 3)
    if hs[-1] < h_min:
        hs = hs * (h_min / hs[-1])
    return {o: tuple(float(f"{h:.4g}") for h in hs) for o in plan.orders}


def inspection(scene) -> dict:
    """What the CAD kernel tells of the scene's solid (``geometry.Solid.inspect``: its surfaces, the faces that
    select none, the faces that touch, the re-entrant edges), once per process."""
    if "inspect" not in scene._cache:
        scene._cache["inspect"] = scene.solid_object().inspect()
    return scene._cache["inspect"]


def half_thickness(scene) -> float:
    """``V / A`` [m]: half the thickness of a plate, half the radius of a rod (the coarsest FEM mesh size)."""
    area = sum(s["area_m2"] for s in inspection(scene)["surfaces"])
    return float(scene.solid_object().volume / area)


def reentrant(scene) -> list:
    """The solid's re-entrant edges found by the CAD kernel (``geometry.Solid.inspect``)."""
    return inspection(scene)["reentrant"]


# -- DEM ------------------------------------------------------------------------------------------------------
@dataclass
class DemPoint:
    """A solved DEM point: the electrical point (``pipeline.ElectricalPoint``), the thermal result (or None)
    and the rise field [K]."""

    p: pipeline.ElectricalPoint
    thermal: th.ThermalResult | None = None
    rise_K: np.ndarray | None = None

    @property
    def fields(self) -> dict:
        out = {"potential_V": self.p.solution.potential_V}
        if self.rise_K is not None:
            out["temperature_rise_K"] = self.rise_K
        return out


def solve_dem(scene, model: str, n: int, seed: int) -> DemPoint:
    """Pack, build, solve the network once; heat it when the scene declares Joule heating."""
    pot = {k: (e.face, e.potential_V) for k, e in scene.electrodes.items() if not e.driven}
    cur = {k: (e.face, e.current_A) for k, e in scene.electrodes.items() if e.driven}
    bodies = scene.bodies
    p = pipeline.electrical(scene.solid_object(), model, n, seed, rho_start(scene), pot, gap=scene.gap,
                            method=scene.solver, container=scene.container(), currents=cur, bodies=bodies,
                            regions=scene.body_regions() if bodies is not None else None, T_K=_T0(scene),
                            domain=packing_of(scene, n, seed))
    out = DemPoint(p)
    j = scene.joule
    if j is None:
        return out
    t0 = time.perf_counter()
    graph, domain = p.graph, p.domain
    fixed = {}
    for face, T in j.fixed_K.items():
        fixed[face] = (dem.face_electrode(graph, face) if _on_cells(graph, face)
                       else dem.on_face(domain, p.container, face), T)
    convection = {face: (dem.face_electrode(graph, face) if _on_cells(graph, face)
                         else dem.face_patch(domain, p.container, face, face_area(scene, face)), c.h_W_m2K, c.T_inf_K)
                  for face, c in j.convection.items()}
    if scene.coupled:
        out.thermal = _coupled(scene, p, fixed, convection)
        out.rise_K = _rise(out.thermal.temperature_K - j.T0_K, p.solution)
        p.stages_s["thermal"] = time.perf_counter() - t0
        return out
    mat = point_material(scene, p)
    lam = mat.constant("lam", "heat conduction") if (j.conduction and graph.layout is not None) else None
    system = th.thermal_system(graph, mat, th.joule_sources(graph, p.solution, j.eta, lam), fixed=fixed,
                               conduction=j.conduction)
    l_min = float(domain.bond_length().min()) if len(domain.bonds) else None
    bounds = th.step_bounds(system, l_min=l_min, material=mat)
    if not j.conduction:
        dt, every = j.t_end_s / RECORDS, 1  # exact in time: the step only samples
    else:
        dt = j.dt_s if j.dt_s is not None else (None if j.scheme == "explicit" else j.t_end_s / 20)
        steps = math.ceil(j.t_end_s / (dt if dt is not None else bounds.dt_monotone_s) - 1e-9)
        every = max(1, steps // RECORDS)
    out.thermal = th.integrate(system, t_end_s=j.t_end_s, dt_s=dt, scheme=j.scheme, T0_K=j.T0_K, bounds=bounds,
                               record_every=every)
    out.rise_K = _rise(out.thermal.temperature_K - j.T0_K, p.solution)
    p.stages_s["thermal"] = time.perf_counter() - t0
    return out


def packing_of(scene, n: int, seed: int):
    """The packing the scene gives at ``(n, seed)`` (``sweep.packings``: a file's, read and checked against the
    solid), or None (the packer's)."""
    pk = scene.sweep.packings
    if pk is None:
        return None
    return dem.read_packing(pk.path(n, seed, scene.folder), pk.unit_m, pk.kind)


def _rise(rise_K: np.ndarray, solution) -> np.ndarray:
    """The rise field [K] with the floating elements' NaN, as their potential: a cluster joined to no electrode
    carries no current and no heat (its rise is exactly 0 by construction, not a value of the field)."""
    floating = np.asarray(solution.floating, bool)
    return np.where(floating, np.nan, rise_K) if floating.any() else rise_K


def _T0(scene) -> float:
    """The initial temperature [K] (293.15 K without Joule heating)."""
    return scene.joule.T0_K if scene.joule is not None else ROOM_TEMPERATURE_K


def rho_start(scene) -> float:
    """The resistivity of the first network solve [ohm m]: the law's at the initial temperature (NaN for a
    scene of several bodies, whose elements take their own body's)."""
    if scene.bodies is not None:
        return math.nan
    return float(scene.material.value("rho_e", _T0(scene)))


def point_material(scene, p):
    """The material of a DEM point's elements: one per element for several bodies, else the scene's."""
    return p.material if p.material is not None else scene.material


def _on_cells(graph, face: str) -> bool:
    """Whether the model knows its cells' areas on ``face`` (``dem-laguerre``)."""
    return bool(graph.faces) and face in graph.faces


def face_area(scene, face: str) -> float:
    """The area of a named face of the scene's solid [m^2] (the CAD kernel's)."""
    return float(sum(s["area_m2"] for s in inspection(scene)["surfaces"] if s["name"] == face))


def _coupled(scene, p, fixed, convection) -> th.ThermalResult:
    """The coupled run of a DEM point (``dem.thermal.simulate_coupled``): the network re-solved as the body
    heats, cooled faces, the steady state; the point's network solution becomes the final one."""
    j = scene.joule
    graph, domain = p.graph, p.domain
    spec = {k: (e.face, e.value) for k, e in scene.electrodes.items() if not e.driven}
    cur = {k: (e.face, e.value) for k, e in scene.electrodes.items() if e.driven}
    pot = dem.electrodes(graph, domain, p.container, spec) if spec else {}
    drv = dem.electrodes(graph, domain, p.container, cur) if cur else None
    if j.steady:
        stepping, recording = Stepping(t_end_s=None, scheme=j.scheme), None
    else:  # the step as the uncoupled path takes it: dt_monotone for the explicit scheme, t_end / 20 otherwise
        dt = j.dt_s if j.dt_s is not None else (None if j.scheme == "explicit" and j.conduction else j.t_end_s / 20)
        stepping, recording = Stepping(t_end_s=j.t_end_s, dt_s=dt, scheme=j.scheme), th.Recording(records=RECORDS)
    res = th.simulate_coupled(graph, point_material(scene, p), Drive(pot, drv), stepping=stepping,
                              boundary=Boundary(fixed=fixed, convection=convection),
                              coupling=Coupling(coupling_rtol=j.coupling_rtol, max_K=j.max_K, on_runaway="stop"),
                              solvers=th.CoupledSolvers(network_method=scene.solver), eta=j.eta,
                              conduction=j.conduction, T0_K=j.T0_K, recording=recording)
    p.initial_solution, p.solution = p.solution, res.network
    return res


def face_weights(point: DemPoint, face: str) -> tuple[np.ndarray, np.ndarray]:
    """The elements of a face mean and their weights: cell areas on the face, or volumes."""
    graph, domain = point.p.graph, point.p.domain
    faces = graph.faces
    if faces and face in faces and len(faces[face][0]):
        idx, area, _ = faces[face]
        return np.asarray(idx), np.asarray(area, float)
    idx = dem.on_face(domain, point.p.container, face)
    return idx, np.asarray(graph.volume_m3, float)[idx]


def face_mean(scene, point: DemPoint, f: str, face: str, u: np.ndarray) -> float:
    """The mean of the field ``f`` (values ``u`` at the elements) on ``face``: the value the boundary condition
    gives the face where it gives one (an electrode's potential, imposed or found; a held temperature; on a
    cooled face, the face temperature of each boundary branch, ``(lam/d T_i + h T_inf) / (lam/d + h)``,
    area-weighted; dem-paper's elements, taken at the face, their own), the cell values elsewhere (an insulated
    face: zero normal gradient, so the centre value is the face's to second order)."""
    j = scene.joule
    if f == "potential_V":
        for k, e in scene.electrodes.items():
            if e.face == face:
                v = point.p.solution.electrode_potential_V.get(k) if e.driven else e.potential_V
                if v is not None and np.isfinite(v):
                    return float(v)
    elif j is not None and face in j.fixed_K:
        return float(j.fixed_K[face] - j.T0_K)
    elif j is not None and face in j.convection and point.thermal is not None and point.p.graph.pairs.size:
        c = j.convection[face]
        branch = (dem.face_electrode(point.p.graph, face) if _on_cells(point.p.graph, face)
                  else dem.face_patch(point.p.domain, point.p.container, face, face_area(scene, face)))
        T_all = np.where(np.isfinite(u), u, 0.0) + j.T0_K
        lam = np.broadcast_to(np.asarray(point_material(scene, point.p).value("lam", T_all), float), T_all.shape)
        T = u[branch.indices] + j.T0_K
        ok = np.isfinite(T)
        d = np.asarray(branch.distance_m, float)[ok]
        at_face = d <= 0  # dem-paper's patch: each element taken at the face itself (dem.face_patch)
        g = lam[branch.indices][ok] / np.where(at_face, 1.0, d)
        T_face = np.where(at_face, T[ok], (g * T[ok] + c.h_W_m2K * c.T_inf_K) / (g + c.h_W_m2K))
        a = branch.area_m2[ok]
        return float(np.sum(a * T_face) / np.sum(a) - j.T0_K)
    idx, wf = face_weights(point, face)
    ok = np.isfinite(u[idx])
    return float(np.sum(wf[ok] * u[idx][ok]) / np.sum(wf[ok]))


def line_bins(x: np.ndarray, line, band: float):
    """``(s [m] of each element in the band, its mask, bin edges [m])`` of a :class:`workbench.scene.Line`."""
    a, b = np.asarray(line.start_m), np.asarray(line.end_m)
    length = float(np.linalg.norm(b - a))
    t = (x - a) @ (b - a) / length
    perp = np.linalg.norm(x - a - np.outer(t / length, b - a), axis=1)
    mask = (perp <= band) & (t >= 0) & (t <= length)
    return t[mask], mask, np.linspace(0.0, length, line.bins + 1)


def dem_rows(scene, point: DemPoint) -> list[dict]:
    """The scene's rows of one DEM point (references left to the runner: the FEM's)."""
    p = point.p
    domain, sol = p.domain, p.solution
    rows = []
    if scene.measures_resistance:
        rows.append(row("resistance_ohm", sol.resistance_ohm))
    for k, e in scene.electrodes.items():
        if e.driven:
            rows.append(row(quantities.name("potential_V", at=k), sol.electrode_potential_V[k]))
        else:
            rows.append(row(quantities.name("current_A", at=k), sol.electrode_current_A[k]))
    rows += measured_rows(scene, point)
    rows += thermal_rows(scene, point)
    rows += _contact_rows(scene, point)
    rows += [row("floating_elements", sol.n_floating), row("kcl_residual", sol.kcl_residual),
             row("rbar_m", domain.rbar), *geometry_rows(p.container), *p.stage_rows()]
    return rows


def measured_rows(scene, point: DemPoint) -> list[dict]:
    """The values of the point's fields where the scene measures them: at points, face means, region means,
    along lines."""
    domain, graph = point.p.domain, point.p.graph
    w = np.asarray(graph.volume_m3, float)
    rbar = domain.rbar
    m = scene.measure
    rows = []
    for f, u in point.fields.items():
        if f not in scene.fields:
            continue
        for k, x in m.points.items():
            v = np.where(_same_body(scene, graph, domain, x), u, np.nan)  # a fit does not cross an interface
            rows.append(row(quantities.name(f, at=k), point_value(domain.x, v, x, FIT_RADIUS * rbar)["fit"]))
        for k, face in m.faces.items():
            rows.append(row(quantities.name(f, at=k), face_mean(scene, point, f, face, u)))
        for k, reg in m.regions.items():
            inside = reg.inside(domain.x) & np.isfinite(u)
            if not inside.any():
                raise ValueError(f"measure.regions.{k}: no element centre lies in the region at N = {domain.n}; "
                                 "make it larger than an element (rbar = {:.3g} mm)".format(1e3 * rbar))
            rows.append(row(quantities.name(f, at=k), float(np.sum(w[inside] * u[inside]) / np.sum(w[inside]))))
        for k, ln in m.lines.items():
            s, mask, edges = line_bins(domain.x, ln, ln.band_m if ln.band_m is not None else BAND * rbar)
            centres, means, counts = binned(s, u[mask], edges, w[mask])
            rows += [row(quantities.name(f, at=k, family="profile"), float(v), s_m=float(c))
                     for c, v, cnt in zip(centres, means, counts, strict=True) if cnt > 0]
    return rows


def thermal_rows(scene, point: DemPoint) -> list[dict]:
    """The rows of a DEM point's thermal run: the mean and largest rise, its history, energy, coupling."""
    rows = []
    if point.thermal is not None:
        res, T0 = point.thermal, scene.joule.T0_K
        rows.append(row("temperature_rise_K@mean_weighted", float(res.mean_weighted_K[-1] - T0)))
        rows.append(row("temperature_rise_K@max", float(res.max_K[-1] - T0)))
        if not res.steady:
            rows += [row(quantities.history("temperature_rise_K", at="mean_weighted"), float(v - T0), t_s=float(t))
                     for t, v in zip(res.times_s, res.mean_weighted_K, strict=True)]
            rows += [row("dt_s", res.dt_s), row("steps", res.n_steps)]
        energy = ("heat_power_W", "heat_out_W") if res.steady else ("heat_stored_J", "heat_out_J")
        rows += [row(energy[0], float(res.joule_J[-1] if res.steady else res.stored_J[-1])),
                 row(energy[1], float(res.boundary_J[-1])), row("energy_error", res.energy_error),
                 row("dt_eigen_s", res.bounds.dt_eigen_s)]
        rows += _coupling_rows(res)
    return rows


def _same_body(scene, graph, domain, x) -> np.ndarray | bool:
    """(n,) whether each element lies in the body of the point ``x`` (True for a body of one piece): the field is
    smooth within a body only, so a point value is fitted over its own body's elements (the point on an
    interface: the body whose region claims it, the deeper one)."""
    layout = graph.layout
    if layout is None:
        return True
    label = dem.bodies.body_of([x], scene.body_regions(), layout.names, domain.rbar)[0]
    return layout.body == label


def _contact_rows(scene, point: DemPoint) -> list[dict]:
    """Per interface between two bodies: its area as the network sees it, and where it is an imperfect joint,
    the potential and temperature jumps across it and the contact's Joule power (:mod:`dem.bodies`)."""
    graph, sol = point.p.graph, point.p.solution
    layout = graph.layout
    if layout is None:
        return []
    rows = [row(quantities.name("interface_area_m2", at=f"{a}|{b}"), v)
            for (a, b), v in layout.interface_m2(graph.pairs).items()
            if np.isfinite(v)]  # (an interface between bodies given by predicates has no normal, no area)
    w = np.asarray(sol.branch_current_A, float)
    power = w * w * layout.joint_ohm
    for (a, b), v in layout.jump(graph.pairs, w, "electrical").items():
        sel = layout.interfaces(graph.pairs)[(a, b)]
        rows += [row(quantities.name("potential_jump_V", at=f"{a}|{b}"), v),
                 row(quantities.name("contact_power_W", at=f"{a}|{b}"), float(power[sel].sum()))]
    if point.thermal is not None and point.thermal.conduction:
        T = point.thermal.temperature_K
        flow = dem.bodies.heat_across(graph, T, point_material(scene, point.p).value("lam", T), sol,
                                      scene.joule.eta)
        rows += [row(quantities.name("temperature_jump_K", at=f"{a}|{b}"), v)
                 for (a, b), v in layout.jump(graph.pairs, flow, "thermal").items()]
    return rows


def _coupling_rows(res) -> list[dict]:
    """A coupled run's cost and fate: network solves, fixed-point iterations per step, the runaway."""
    rows = []
    if res.coupling:
        steps = max(res.n_steps, 1)
        rows += [row("network_solves", res.coupling["network_solves"]),
                 row("iterations_per_step", res.coupling["iterations"] / steps)]
    if res.runaway is not None:
        rows += [row("runaway_t_s", res.runaway["t_s"]), row("runaway_T_K", res.runaway["T_K"])]
    return rows


def dem_point(scene, model: str, n: int, seed: int, artifacts=None) -> list[dict]:
    """``run_point`` of a scene: solve, rows, and (with ``artifacts``) the arrays of the field comparison
    (``<scene>_<model>_n<N>_s<seed>.npz``) and, at the scene's field points, the ``.vtp`` for ParaView.
    (A model of ``sweep.results``, another code's values, is read and scored by :mod:`workbench.scene.outside`:
    ``Scene.run_point`` sends it there.)"""
    if scene.manufactured is not None:  # exact fields held on every face (workbench.scene.manufactured)
        return manufactured.dem_point(scene, model, n, seed, artifacts, dem_stem(scene, model, n, seed),
                                      inspection(scene))
    point = solve_dem(scene, model, n, seed)
    wall = point.p.elapsed_s()
    rows = scene.diagnostics(point, dem_rows(scene, point))
    if artifacts is not None:
        write_dem_arrays(scene, point, artifacts, model, n, seed)
    return pipeline.finish(rows, point.p.domain.n, wall, headline=scene.headline)


def dem_stem(scene, model: str, n: int, seed: int) -> str:
    return f"{scene.name}_{model}_n{n}_s{seed}"


def write_dem_arrays(scene, point: DemPoint, artifacts, model, n, seed, currents: bool = True) -> None:
    """The point's ``.npz`` (the field comparison's arrays) and, at the scene's field points, its ``.vtp`` for
    ParaView (with ``currents``: the current through each element, from the branch currents)."""
    d, g = point.p.domain, point.p.graph
    stem = dem_stem(scene, model, n, seed)
    save_arrays(Path(artifacts) / f"{stem}.npz", {"model": model, "n": int(n), "seed": int(seed)}, x=d.x, r=d.r,
                volume_m3=np.asarray(g.volume_m3, float), **point.fields)
    if (model, n, seed) in scene.field_points():  # for ParaView: the fields, the current through each element
        extra = {}
        if currents:
            i = np.abs(np.asarray(point.p.solution.branch_current_A, float))
            extra["current_A"] = 0.5 * (np.bincount(g.pairs[:, 0], i, d.n) + np.bincount(g.pairs[:, 1], i, d.n))
        folder = Path(artifacts)
        d.export_vtp(folder / f"{stem}.vtp", point_data={**point.fields, **extra},
                     bonds_path=None if d.bonds is None else folder / f"{stem}_bonds.vtp",
                     bond_data=None if d.bonds is None else {"broken": np.zeros(len(d.bonds), bool)})


# -- FEM ------------------------------------------------------------------------------------------------------
@dataclass
class FemPoint:
    cond: object
    heat: object | None
    wall_s: float
    path: Path
    #: a steady state the FEM found none of (the temperature ran away): ``{"t_s": inf, "T_K", "reason"}``
    runaway: dict | None = None


def solve_fem(scene, order: int, h: float) -> FemPoint:
    from fem_reference import solve_conduction, solve_heat

    t0 = time.perf_counter()
    solid = scene.solid_object()
    grading = None
    if scene.fem.grading and (solid.reentrant_edges or reentrant(scene)):
        dist = scene.fem.grading_m if scene.fem.grading_m is not None else 2 * half_thickness(scene)
        grading = {"h_min": h / 4, "dist_max": dist}
    path = solid.mesh(h, order=order, grading=grading)
    pot = {k: (e.face, e.potential_V) for k, e in scene.electrodes.items() if not e.driven}
    cur = {k: (e.face, e.current_A) for k, e in scene.electrodes.items() if e.driven}
    mesh = path
    if scene.regions:  # bodies by position: the mesh's elements by their centroids
        from fem_reference import assign_regions, load_mesh

        mesh = assign_regions(load_mesh(path), scene.body_regions())
    bodies = scene.bodies
    if bodies is not None:  # the first solve at the initial temperature, as rho_start for one material
        bodies = Bodies({k: m.at(_T0(scene)) for k, m in bodies.materials.items()}, bodies.contacts)

    def conduction():
        return solve_conduction(mesh, bodies if bodies is not None else rho_start(scene), pot, order=order,
                                currents=cur or None)

    heat = None
    j = scene.joule
    coupled = j is not None and scene.material.temperature_dependent
    cond = None if coupled else conduction()  # a coupled solve makes its own (at the final temperature)
    if j is not None:
        fixed = {k: (k, T) for k, T in j.fixed_K.items()} or None
        convection = {k: (k, c.h_W_m2K, c.T_inf_K) for k, c in j.convection.items()} or None
        t_end, dt = (None, None) if j.steady else (j.t_end_s, j.t_end_s / j.fem_steps)
        if coupled:
            from fem_reference import solve_coupled

            try:
                heat = solve_coupled(mesh, scene.material, Drive(pot, cur or None),
                                     stepping=Stepping(t_end_s=t_end, dt_s=dt, scheme=j.fem_scheme),
                                     boundary=Boundary(fixed=fixed, convection=convection),
                                     coupling=Coupling(max_K=j.max_K, on_runaway="stop"), order=order, eta=j.eta,
                                     T0_K=j.T0_K)
                cond = heat.cond
            except ThermalRunaway as exc:  # a steady state that does not exist: reported, as the DEM reports it
                return FemPoint(conduction(), None, time.perf_counter() - t0, Path(path),
                                {"t_s": math.inf, "T_K": exc.T_K, "reason": exc.reason})
        else:
            heat = solve_heat(cond, scene.material, t_end_s=t_end, dt_s=dt, eta=j.eta, scheme=j.fem_scheme,
                              T0_K=j.T0_K, conduction=j.conduction, fixed=fixed, convection=convection)
    return FemPoint(cond, heat, time.perf_counter() - t0, Path(path))


def _probe(basis, u, points) -> np.ndarray:
    from fem_reference import point_values

    return point_values(basis, u, points, outside="nan")


def fem_rows(scene, fp: FemPoint, profiles: bool) -> list[dict]:
    """The scene's rows of one FEM point; ``profiles``: also the lines (the field reference mesh only)."""
    from fem_reference import face_mean, region_mean

    cond, heat, m = fp.cond, fp.heat, scene.measure
    rows = []
    if scene.measures_resistance:
        rows.append(row("resistance_ohm", cond.resistance_ohm))
    for k, e in scene.electrodes.items():
        rows.append(row(quantities.name("potential_V", at=k), cond.potentials[k]) if e.driven
                    else row(quantities.name("current_A", at=k), cond.electrode_current_A[k]))
    fields = {"potential_V": cond.potential_V}
    if heat is not None:
        fields["temperature_rise_K"] = heat.rise_K
    names = list(m.points)
    for f, u in fields.items():
        if f not in scene.fields:
            continue
        if names:
            v = _probe(cond.basis, u, np.array([m.points[k] for k in names]))
            rows += [row(quantities.name(f, at=k), float(x)) for k, x in zip(names, v, strict=True)]
        for k, face in m.faces.items():
            rows.append(row(quantities.name(f, at=k), face_mean(cond.fem, cond.basis, u, face)))
        for k, reg in m.regions.items():
            rows.append(row(quantities.name(f, at=k), region_mean(cond.basis, u, reg.inside)[0]))
        if profiles:
            for k, ln in m.lines.items():
                a, b = np.asarray(ln.start_m), np.asarray(ln.end_m)
                s = np.linspace(0.0, float(np.linalg.norm(b - a)), 4 * ln.bins + 1)
                v = _probe(cond.basis, u, a + np.outer(s / s[-1], b - a))
                rows += [row(quantities.name(f, at=k, family="profile"), float(x), s_m=float(t))
                         for t, x in zip(s, v, strict=True) if np.isfinite(x)]
    if heat is not None:
        steady = bool(getattr(heat, "steady", False))
        rows.append(row("temperature_rise_K@mean_weighted", float(heat.mean_rise_K[-1])))
        rows.append(row("temperature_rise_K@max", float(np.max(heat.rise_K))))
        if not steady:
            rows += [row(quantities.history("temperature_rise_K", at="mean_weighted"), float(v), t_s=float(t))
                     for t, v in zip(heat.times_s, heat.mean_rise_K, strict=True)]
        energy = ("heat_power_W", "heat_out_W") if steady else ("heat_stored_J", "heat_out_J")
        rows += [row(energy[0], heat.joule_J if steady else heat.stored_J), row(energy[1], heat.boundary_J),
                 row("energy_error", abs(heat.energy_imbalance))]
    rows += _fem_contact_rows(scene, cond, heat)
    runaway = fp.runaway or getattr(heat, "runaway", None)
    if runaway is not None:
        rows += [row("runaway_t_s", runaway["t_s"]), row("runaway_T_K", runaway["T_K"])]
    for r in rows:
        r.update(n_elements=cond.ndofs, wall_s=fp.wall_s)
    return rows


def _fem_contact_rows(scene, cond, heat) -> list[dict]:
    """The FEM's rows of :func:`_contact_rows`: the interfaces' areas, and the jumps across the imperfect ones."""
    b = scene.bodies
    if b is None:
        return []
    rows = []
    for (a, c), area in getattr(cond, "interface_area_m2", {}).items():
        rows.append(row(quantities.name("interface_area_m2", at=f"{a}|{c}"), area))
        contact = b.contact(a, c)
        if contact.r_c_ohm_m2 > 0:
            rows += [row(quantities.name("potential_jump_V", at=f"{a}|{c}"), cond.jump_V(a, c)),
                     row(quantities.name("contact_power_W", at=f"{a}|{c}"), cond.contact_power_W[(a, c)])]
        if heat is not None and math.isfinite(contact.h_c_W_m2K):
            rows.append(row(quantities.name("temperature_jump_K", at=f"{a}|{c}"), heat.jump_K(a, c)))
    return rows


def field_reference(scene) -> tuple[str, float] | None:
    """The FEM point whose field the DEM fields are compared with: the finest mesh of the highest order."""
    refs = scene.references
    if not refs or not scene.measure.field:
        return None
    model = refs[-1][0]
    return model, min(h for m, h in refs if m == model)


def fem_stem(scene, model: str, h: float) -> str:
    return f"{scene.name}_{model}_h{1e9 * h:.0f}nm"


def fem_point(scene, model: str, h: float, artifacts=None) -> list[dict]:
    """``run_reference`` of a scene: rows, and, for the field reference and the mesh before it, the field
    (``<stem>.msh`` and ``<stem>_fem.npz``: degrees of freedom; ``<stem>.vtu`` for ParaView)."""
    try:
        order = fem_order(model)
    except ValueError:
        raise ValueError(f"scene {scene.name!r}: unknown reference model {model!r} (fem-p1, fem-p2)") from None
    if scene.manufactured is not None:  # exact fields held on every face (workbench.scene.manufactured)
        return manufactured.fem_point(scene, model, h, artifacts, inspection(scene))
    fp = solve_fem(scene, order, h)
    ref = field_reference(scene)
    rows = scene.fem_diagnostics(fp, model, h, fem_rows(scene, fp, profiles=ref is not None and (model, h) == ref))
    same = sorted((hh for m, hh in scene.references if m == model))
    keep = ref is not None and model == ref[0] and h in same[:2]  # the finest two: the field and its check
    if artifacts is not None and keep:
        write_fem_field(scene, fp, Path(artifacts), fem_stem(scene, model, h))
    return rows


def write_fem_field(scene, fp: FemPoint, folder: Path, stem: str) -> None:
    from fem_reference import write_vtu

    cond, heat = fp.cond, fp.heat
    with atomic_path(folder / f"{stem}.msh") as tmp:
        shutil.copyfile(fp.path, tmp)
    arrays = {"potential_V": cond.potential_V}
    if heat is not None:
        arrays["temperature_rise_K"] = heat.rise_K
    order = 2 if cond.basis.elem.maxdeg == 2 else 1
    save_arrays(folder / f"{stem}_fem.npz", {"order": order}, **arrays)
    write_vtu(cond.basis, folder / f"{stem}.vtu", arrays)
