"""Pin torsion test: brittle cracking raises the resistance (paper section 4, fig. 16).

Rod r = 1 mm, l = 5 mm (the rod of section 3.1: see the "d = 1 mm vs r = 1 mm" note of the design; with
r = 1 mm the theoretical yield twist ``theta_y = tau_y l / (G r) = 0.0416 rad`` matches the paper's
~0.043 rad), ASTM 40 grey cast iron (G = 48.062 GPa, tau_y = 400 MPa, rho_e = 0.11e-6 ohm m).  The elements
touching the bottom face are clamped; those touching the top face turn rigidly about the rod axis by theta.

Mechanics (``dem.beams``, ``dem.mechanics``): cohesive Euler-Bernoulli beams (Andre et al. 2012) between
bonded centres, beam radius ``0.5 (r_i + r_j) / 2``, micro Poisson ratio 0.3; ``E_mu`` calibrated on each
packing so that ``T / theta = G J / l`` (J = pi r^4 / 2); the failure stress of the beams is the largest beam
stress (max principal stress at the outer fibre) of the linear solution at ``theta_y``, so the first beam
breaks at ``theta_y`` on the packing it was calibrated on.  Quasi-static loading by increments of
0.001 rad to 0.08 rad; beams break one event at a time (the most stressed beam, with the other overstressed
beams more than 4 rbar away from it), equilibrium re-found after each event at constant twist; loading stops
when the specimen is cut.

Electrical coupling: after each increment in which beams broke, the resistance between the end faces
(1 V across, the electrodes are the gripped elements) over the surviving bonds, two ways:

- ``kept``: transmission surfaces as built on the intact domain, cut by the broken bonds
  (``graph.after_breakage``: dem-paper removes the broken pairs; dem-laguerre cuts the facets a crack
  crosses, by the rule in :mod:`dem.laguerre`); the primary choice: a crack takes conducting area away and
  gives none to the bonds that survive;
- ``rebuilt`` (dem-paper only): surfaces recomputed from the surviving neighbours (``build`` on the cracked
  domain); crack faces then count as free surfaces, where eq. 3 gives fewer neighbours a *larger* surface
  each.  A tessellation's geometry ignores bonds, so dem-laguerre has nothing to rebuild (NaN).

The mechanics (calibrations and loading) does not depend on the conductance model: within a sweep the first
point of a packing keeps it (:class:`Mechanics`, :mod:`common.kept`) and the other model's point replays the
electrical solves on its breaks, its ``run_s`` counting the mechanics' wall time as if computed there.

References: theory ``G J / l`` and ``theta_y``; the paper: R up by more than 100 % at ~0.07 rad, infinite once
the specimen is broken.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from common import kept
from dem import DEFAULT_GAP, Domain, build, on_face, pack, solve_network
from dem.beams import BeamParameters
from dem.mechanics import Calibration, FractureHistory, Increment, calibrate_torsion, load_to_failure, torque
from dem.packing.cache import reused_packing_s
from geometry import rod
from materials import CAST_IRON_40
from workbench import pipeline, quantities
from workbench.case import Case, row

RATIOS = (0.3, 0.5, 0.8)  #: radius ratios of the calibration curve


@dataclass
class Mechanics:
    """The mechanics of one packing's test: the calibrations and the loading to failure.  It does not depend on
    the conductance model, so a sweep computes it once for both (kept, :mod:`common.kept`)."""

    curve: dict  # radius ratio -> Calibration (the case's radius ratio with its failure threshold)
    history: FractureHistory
    timings: list  # wall time of every equilibrium solve of the loading [s]
    wall_s: float  # wall time of the whole mechanics [s]
    reused_s: float = 0.0  # wall_s when read back from the kept results (what a point's wall time adds), else 0

    def arrays_and_meta(self) -> tuple[dict, dict]:
        h = self.history
        meta = {"curve": [[ratio, asdict(c)] for ratio, c in self.curve.items()],
                "increments": [asdict(i) for i in h.increments], "cut_at": h.cut_at, "first_break": h.first_break,
                "timings": [float(t) for t in self.timings], "wall_s": self.wall_s}
        return {"broken_at": np.asarray(h.broken_at, float), "order": np.asarray(h.order, np.int64)}, meta

    @classmethod
    def from_kept(cls, arrays: dict, meta: dict) -> Mechanics:
        curve = {}
        for ratio, c in meta["curve"]:
            c = dict(c)
            curve[float(ratio)] = Calibration(BeamParameters(**c.pop("params")), **c)
        history = FractureHistory([Increment(**i) for i in meta["increments"]], arrays["broken_at"],
                                  [int(k) for k in arrays["order"]], meta["cut_at"], meta["first_break"])
        return cls(curve, history, list(meta["timings"]), float(meta["wall_s"]), reused_s=float(meta["wall_s"]))


class TorsionCase(Case):
    name = "torsion"
    title = "Pin torsion: cracks raise the resistance (paper section 4, fig. 16)"
    description = __doc__
    physics = frozenset({"mechanics", "electrical"})
    material = CAST_IRON_40
    sizes = (5000,)
    seeds = (1, 2, 3)
    models = ("dem-paper", "dem-laguerre")
    paper = {}
    field_point = ("dem-paper", 5000, 1)
    radius_m, length_m, voltage_V = 1e-3, 5e-3, 1.0
    radius_ratio, nu_mu = 0.5, 0.3
    theta_step, theta_max = 1e-3, 0.08
    measure = "principal"
    #: beams broken in one event: the most stressed, and others above the threshold farther than this many
    #: rbar from those chosen (None: strictly one per event; 2000-element comparison in the report notes)
    batch_radius_rbar: float | None = 4.0
    rtol = 1e-7  #: relative residual of the equilibrium solves (1e-6..1e-9 gave the same break sequence)

    @property
    def theta_y(self) -> float:
        return self.material.tau_y * self.length_m / (self.material.G * self.radius_m)

    def mechanics(self, domain, bot, top) -> Mechanics:
        """The calibrations (at :data:`RATIOS`) and the loading to failure of ``domain`` (bonded), clamped at
        ``bot`` and twisted at ``top``; read back where a point of the sweep kept them."""
        where = kept.folder("torsion")
        name = None if where is None else self._mechanics_key(domain, bot, top)
        got = None if name is None else kept.read(where, name)
        if got is not None:
            try:
                return Mechanics.from_kept(*got)
            except (KeyError, TypeError, ValueError):
                pass  # unreadable: computed again
        t0 = time.perf_counter()
        mat = self.material
        polar = np.pi * self.radius_m**4 / 2
        target = mat.G * polar / self.length_m  # G J / l
        curve = {}
        for ratio in RATIOS:
            if ratio != self.radius_ratio:
                c, _ = calibrate_torsion(domain, bot, top, target, radius_ratio=ratio, nu_mu=self.nu_mu,
                                         rtol=self.rtol)
                curve[ratio] = c
        cal, eq = calibrate_torsion(domain, bot, top, target, radius_ratio=self.radius_ratio, nu_mu=self.nu_mu,
                                    theta_y=self.theta_y, measure=self.measure, rtol=self.rtol)
        curve[self.radius_ratio] = cal
        thetas = self.theta_step * np.arange(1, int(round(self.theta_max / self.theta_step)) + 1)
        batch = None if self.batch_radius_rbar is None else self.batch_radius_rbar * domain.rbar
        hist = load_to_failure(eq, cal.threshold_Pa, thetas, lambda e: torque(e, top), measure=self.measure,
                               batch_radius=batch)
        mech = Mechanics(dict(sorted(curve.items())), hist, list(eq.timings), time.perf_counter() - t0)
        if name is not None:
            kept.write(where, name, *mech.arrays_and_meta())
        return mech

    def _mechanics_key(self, domain, bot, top) -> str:
        """Everything the mechanics depends on, hashed: the bonded packing, the grips, the case's parameters
        and the code."""
        h = hashlib.sha256(kept.code_hash("dem", "common", "solvers", "materials", "cases/torsion.py").encode())
        for a in (domain.x, domain.r, domain.bonds, bot, top):
            h.update(np.ascontiguousarray(a).tobytes())
        params = {k: getattr(self, k) for k in ("radius_m", "length_m", "radius_ratio", "nu_mu", "theta_step",
                                                 "theta_max", "measure", "batch_radius_rbar", "rtol")}
        params.update(G=self.material.G, tau_y=self.material.tau_y, ratios=RATIOS, type=type(self).__qualname__)
        h.update(json.dumps(params, sort_keys=True).encode())
        return h.hexdigest()[:32]

    def run_point(self, model, n, seed, artifacts=None):
        t_start = time.perf_counter()
        mat = self.material
        container = rod(self.radius_m, self.length_m).container()
        domain = pack(container, n=n, seed=seed)
        t_start -= reused_packing_s(domain)  # a packing another point made counts as if made here
        domain = domain.with_contacts(DEFAULT_GAP)
        bot, top = on_face(domain, container, "bottom"), on_face(domain, container, "top")
        mech = self.mechanics(domain, bot, top)
        t_start -= mech.reused_s  # and so does the mechanics (the same for every model)
        curve, hist = mech.curve, mech.history
        cal = curve[self.radius_ratio]

        # electrical reference state
        electrodes = {"top": (top, self.voltage_V), "bottom": (bot, 0.0)}
        graph0 = build(domain, model, container)
        sol0 = solve_network(graph0, mat.rho_e, electrodes)
        r0 = sol0.resistance_ohm
        history, fields = [], {"potential_before": sol0.potential_V}
        last = {"kept": sol0}  # the previous solution: its preconditioner and potentials are reused

        def on_increment(inc, alive):
            tau = 2.0 * inc.response / (np.pi * self.radius_m**3)
            rec = {"theta": inc.load, "tau_ratio": tau / mat.tau_y, "stress_ratio": inc.max_stress_ratio,
                   "broken": inc.n_broken, "mech_s": inc.solve_s, "solves": inc.n_solves,
                   "R_kept": np.nan, "R_rebuilt": np.nan, "elec_s": np.nan}
            if inc.new_breaks or (history and not np.isfinite(history[-1]["R_kept"])):
                t0 = time.perf_counter()
                sk = solve_network(graph0.after_breakage(alive), mat.rho_e, electrodes, reuse=last["kept"])
                last["kept"] = sk
                rec["elec_s"] = time.perf_counter() - t0
                rec["R_kept"] = sk.resistance_ohm / r0
                if model == "dem-paper":  # a tessellation model's geometry ignores bonds: nothing to rebuild
                    cracked = Domain(domain.x, domain.r, domain.bonds[alive])
                    sr = solve_network(build(cracked, model, container), mat.rho_e, electrodes)
                    rec["R_rebuilt"] = sr.resistance_ohm / r0
                if np.isfinite(sk.resistance_ohm):
                    fields["potential_after"], fields["theta_after"] = sk.potential_V, inc.load
            elif history:
                rec["R_kept"], rec["R_rebuilt"] = history[-1]["R_kept"], history[-1]["R_rebuilt"]
            else:
                rec["R_kept"] = 1.0
                rec["R_rebuilt"] = 1.0 if model == "dem-paper" else np.nan
            history.append(rec)

        alive, done = np.ones(len(domain.bonds), dtype=bool), 0
        for inc in hist.increments:  # the electrical state after each increment of the loading
            alive[hist.order[done:inc.n_broken]] = False
            done = inc.n_broken
            on_increment(inc, alive)
        wall = time.perf_counter() - t_start

        def at(theta, key):
            recs = [h for h in history if h["theta"] <= theta + 1e-12]
            if hist.cut and hist.cut_at <= theta + 1e-12:
                return float("inf")
            return recs[-1][key] if recs else 1.0

        broke = [h for h in history if h["solves"] > 1 or not np.isnan(h["elec_s"])]
        rows = [row("E_mu_Pa", cal.params.E_mu),
                row("torsional_stiffness_Nm_per_rad", cal.stiffness, cal.target),
                row("failure_stress_Pa", cal.threshold_Pa),
                row("theta_first_break_rad", hist.first_break, self.theta_y),
                row("R_over_R0@theta=0.07", at(0.07, "R_kept"), 2.0),
                row("R_over_R0_rebuilt@theta=0.07", at(0.07, "R_rebuilt"), 2.0),
                row("broken_bonds", len(hist.order)),
                row("broken_fraction", len(hist.order) / len(domain.bonds)),
                row("cut", float(hist.cut)),
                row("theta_cut_rad", hist.cut_at if hist.cut else float("nan")),
                row("resistance0_ohm", r0, mat.rho_e * (self.length_m - 2 * domain.rbar) / (np.pi * self.radius_m**2)),
                row("bonds", len(domain.bonds)),
                row("rbar_m", domain.rbar),
                row("solves", len(mech.timings)),
                row("mechanics_solve_s_per_solve", float(np.mean(mech.timings))),
                row("mechanics_solve_s_per_increment", float(np.mean([h["mech_s"] for h in broke] or [0.0]))),
                row("electrical_solve_s_per_increment", float(np.nanmean([h["elec_s"] for h in history]))),
                row("run_s", wall)]
        for ratio, c in sorted(curve.items()):
            rows.append(row(quantities.name("stiffness_per_E_m3", at=f"ratio={ratio:g}"), c.stiffness_per_E,
                            ratio=ratio))
            rows.append(row(quantities.name("E_mu_Pa", at=f"ratio={ratio:g}"), c.params.E_mu, ratio=ratio))
        for h in history:
            for q, key in (("R_over_R0", "R_kept"), ("R_over_R0_rebuilt", "R_rebuilt"),
                           ("tau_max_over_tau_y", "tau_ratio"), ("max_stress_over_threshold", "stress_ratio"),
                           ("broken_bonds@theta", "broken")):
                rows.append(row(q, h[key], theta_rad=h["theta"]))
        if artifacts is not None:
            self._write_fields(Path(artifacts), domain, alive, hist, fields, n, seed, model)
        return pipeline.finish(rows, domain.n, wall, headline=("run_s",))

    def _write_fields(self, folder, domain, alive, hist, fields, n, seed, model):
        stem = f"torsion_{model}_n{n}_s{seed}"
        after = fields.get("potential_after", fields["potential_before"])
        broken = ~alive
        domain.export_vtp(folder / f"{stem}.vtp",
                          point_data={"potential_before_V": fields["potential_before"], "potential_after_V": after},
                          bonds_path=folder / f"{stem}_bonds.vtp",
                          bond_data={"broken": broken, "theta_break_rad": np.nan_to_num(hist.broken_at, nan=-1.0)})
        from dem.io import save_arrays

        save_arrays(folder / f"{stem}_fields.npz", {"theta_after": fields.get("theta_after", float("nan"))},
                    x=domain.x, r=domain.r, bonds=domain.bonds, broken=broken,
                    theta_break=np.asarray(hist.broken_at, float), potential_before=fields["potential_before"],
                    potential_after=after)

    def report_sections(self, df, outdir) -> str:
        outdir = Path(outdir)
        out = ["## Calibration and first break", "",
               "| seed | E_mu (GPa) | T/theta vs G J / l | failure stress (GPa) | theta first break (rad) | "
               "theta_y (rad) | broken bonds | cut at (rad) | R/R0 at 0.07 rad (kept / rebuilt) |",
               "|---|---|---|---|---|---|---|---|---|"]
        for seed, g in df.groupby("seed"):
            def v(q, col="value", g=g):
                s = g[g.quantity == q][col]
                return float(s.iloc[0]) if len(s) else float("nan")
            stiff = 100 * v("torsional_stiffness_Nm_per_rad", "rel_error")
            out.append(f"| {seed} | {v('E_mu_Pa') / 1e9:.1f} | {stiff:+.2e} % | "
                       f"{v('failure_stress_Pa') / 1e9:.2f} | {v('theta_first_break_rad'):.4f} | {self.theta_y:.4f} | "
                       f"{v('broken_bonds'):.0f} | {v('theta_cut_rad'):.4f} | "
                       f"{v('R_over_R0@theta=0.07'):.3g} / {v('R_over_R0_rebuilt@theta=0.07'):.3g} |")
        e = df[df.quantity == "E_mu_Pa"].value
        out += ["", f"E_mu over seeds: mean {e.mean() / 1e9:.1f} GPa, spread (max/min - 1) "
                f"{100 * (e.max() / e.min() - 1):.1f} %: calibrating on one packing and using another gives a "
                "stiffness error of that order.", ""]
        from workbench.plots import fig16
        from workbench.render import torsion_fields

        png = fig16(df, outdir / "fig16_torsion.png", self.theta_y)
        out += ["## Resistance and stress against twist (fig. 16)", "", f"![fig16]({png})", ""]
        for p in torsion_fields(outdir / "fields", outdir):
            out += [f"![fields]({p})", ""]
        return "\n".join(out) + "\n"


CASE = TorsionCase()
