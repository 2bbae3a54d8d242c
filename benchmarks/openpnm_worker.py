"""OpenPNM side of ``benchmarks/openpnm_compare.py``: run with ``.venv-bench/bin/python``, never with ``.venv``.

Standalone (no ``dem`` import, nothing from the project): reads the network that ``openpnm_compare`` exported
(``pairs``, ``conductance_S``, ``coords``, electrode pores and voltages), builds an OpenPNM ``Network``, a
``Phase`` carrying ``throat.electrical_conductance`` and an ``OhmicConduction`` with Dirichlet (value) BCs on
the electrode pores, runs it, and prints one JSON object on stdout (progress goes to stderr):

- ``first_run_s``: the first ``alg.run()`` in this process (imports and object construction excluded,
  everything the run does included: validation, assembly of A and b, BCs, PARDISO analysis + factorization +
  solve, the Newton-style convergence loop of ``ReactiveTransport``);
- ``fresh_s``: ``repeats`` re-solves as a script re-solving a changed network would: a new ``OhmicConduction``
  object, its BCs set, ``run()``; pypardiso's stored factorization is dropped before each so that PARDISO
  factorizes again (otherwise pypardiso recognizes the identical matrix and skips the factorization);
- ``same_object_s``: ``repeats`` further ``run()`` calls on one algorithm object, exactly what a user who calls
  ``alg.run()`` again gets (the factorization pypardiso stored is reused: solve phase only);
- ``split``: where the time of one fresh run goes (assembly + BCs, topology check, PARDISO factorize, PARDISO
  solve), measured by wrapping those functions;
- the equivalent resistance ``R = dV / I`` from ``alg.rate`` through the top and the bottom electrode.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import time
from collections import defaultdict
from dataclasses import dataclass


def log(msg):
    print(f"  [openpnm] {msg}", file=sys.stderr, flush=True)


class _Timers:
    """Accumulated time [s] and call counts of the functions :meth:`wrap` instruments, per label."""

    def __init__(self):
        self.acc = defaultdict(float)
        self.calls = defaultdict(int)

    def wrap(self, cls, name, key):
        fn = getattr(cls, name)
        acc, calls = self.acc, self.calls

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[key] += time.perf_counter() - t
                calls[key] += 1

        setattr(cls, name, timed)

    def snapshot(self):
        return dict(self.acc), dict(self.calls)

    def reset(self):
        self.acc.clear()
        self.calls.clear()


def _instrument(timers: _Timers) -> None:
    """Which solver runs, how often, and where the time goes."""
    from openpnm.algorithms import ReactiveTransport
    from openpnm.solvers import PardisoSpsolve
    from pypardiso.pardiso_wrapper import PyPardisoSolver

    timers.wrap(ReactiveTransport, "_update_A_and_b", "assembly A, b + BCs")
    timers.wrap(ReactiveTransport, "_validate_topology_health", "topology check (clusters)")
    timers.wrap(ReactiveTransport, "_get_residual", "residual A x - b")
    timers.wrap(PardisoSpsolve, "solve", "PardisoSpsolve.solve (all)")
    timers.wrap(PyPardisoSolver, "factorize", "pardiso factorize (phase 12)")
    timers.wrap(PyPardisoSolver, "solve", "pardiso solve (phase 33, or 13 unfactorized)")


@dataclass
class _Exported:
    """The network ``openpnm_compare`` exported: bonds (pore pairs), their conductances [S], pore coordinates
    [m], the electrode pores and their voltages [V]."""

    pairs: object
    g: object
    coords: object
    top: object
    bottom: object
    v_top: float
    v_bottom: float

    @classmethod
    def read(cls, d) -> _Exported:
        return cls(d["pairs"], d["conductance_S"], d["coords"], d["top"], d["bottom"], float(d["v_top"]),
                   float(d["v_bottom"]))


class _Problem:
    """The exported network as OpenPNM objects: its ``Network``, a ``Phase`` with the throat conductances
    [S], and the electrode pores with their voltages [V]."""

    def __init__(self, op, net: _Exported):
        self.op = op
        self.pairs, self.g = net.pairs, net.g
        self.top, self.bottom = net.top, net.bottom
        self.v_top, self.v_bottom = net.v_top, net.v_bottom
        self.pn = op.network.Network(coords=net.coords, conns=self.pairs)
        self.phase = op.phase.Phase(network=self.pn)
        self.phase["throat.electrical_conductance"] = self.g

    def new_alg(self):
        """A fresh ``OhmicConduction`` with the electrodes' value BCs."""
        alg = self.op.algorithms.OhmicConduction(network=self.pn, phase=self.phase)
        alg.set_value_BC(pores=self.top, values=self.v_top)
        alg.set_value_BC(pores=self.bottom, values=self.v_bottom)
        return alg

    def resistance(self, a):
        """``(R [ohm], I top [A], I bottom [A])`` of a run algorithm, from ``alg.rate`` at the electrodes."""
        i_top = float(a.rate(pores=self.top)[0])
        i_bot = float(a.rate(pores=self.bottom)[0])
        return (self.v_top - self.v_bottom) / i_top, i_top, i_bot

    def checks(self, x):
        """KCL at the free pores of the *physical* Laplacian (independent of OpenPNM's BC scaling), relative to
        the largest throat current, and the resistance [ohm] from the dissipated power."""
        import numpy as np

        pairs, g, n = self.pairs, self.g, self.pn.Np
        fixed = np.zeros(n, dtype=bool)
        fixed[self.top] = fixed[self.bottom] = True
        du = x[pairs[:, 0]] - x[pairs[:, 1]]
        w = g * du
        q = np.bincount(pairs[:, 0], w, n) - np.bincount(pairs[:, 1], w, n)
        kcl = float(np.max(np.abs(q[~fixed])) / np.max(np.abs(w)))
        return kcl, (self.v_top - self.v_bottom) ** 2 / float(np.sum(w * du))


def _timed_runs(problem: _Problem, timers: _Timers, repeats: int, r_first: float, alg):
    """``repeats`` fresh algorithm objects run with the stored factorization dropped, then ``repeats`` more
    ``run()`` calls on ``alg`` itself (pypardiso reuses its factorization): each one's times [s] and the last
    one's split."""
    import numpy as np
    from pypardiso.scipy_aliases import pypardiso_solver

    fresh = []
    fresh_split = None
    for k in range(repeats):
        pypardiso_solver.remove_stored_factorization()
        timers.reset()
        t = time.perf_counter()
        a = problem.new_alg()
        a.run()
        fresh.append(time.perf_counter() - t)
        fresh_split = timers.snapshot()  # the last one
        r_k = problem.resistance(a)[0]
        if abs(r_k - r_first) > 1e-12 * abs(r_first):
            raise RuntimeError(f"fresh run {k}: R = {r_k!r} differs from the first run's {r_first!r}")
        problem.pn.project.remove(a)  # keep the project from growing
    log(f"fresh object + run(), factorization dropped: median {np.median(fresh):.3f} s of {fresh}")
    same = []
    same_split = None
    for _ in range(repeats):
        timers.reset()
        t = time.perf_counter()
        alg.run()
        same.append(time.perf_counter() - t)
        same_split = timers.snapshot()
    log(f"same object run() again: median {np.median(same):.3f} s")
    return fresh, fresh_split, same, same_split


def _floating_check(op, d, v_top, v_bottom):
    """OpenPNM's own handling of floating pores: the unfiltered network, if exported (None otherwise)."""
    if "pairs_full" not in d.files:
        return None
    pf = op.network.Network(coords=d["coords_full"], conns=d["pairs_full"])
    phf = op.phase.Phase(network=pf)
    phf["throat.electrical_conductance"] = d["conductance_full_S"]
    af = op.algorithms.OhmicConduction(network=pf, phase=phf)
    af.set_value_BC(pores=d["top_full"], values=v_top)
    af.set_value_BC(pores=d["bottom_full"], values=v_bottom)
    try:
        af.run()
        floating_check = {"refused": False, "R_ohm": (v_top - v_bottom) / float(af.rate(pores=d["top_full"])[0])}
    except Exception as e:  # noqa: BLE001 - we report what OpenPNM says
        floating_check = {"refused": True, "message": f"{type(e).__name__}: {e}"}
    log(f"unfiltered network ({pf.Np} pores): {floating_check}")
    return floating_check


def _profile(problem: _Problem, path) -> None:
    """A cProfile listing (cumulative, 35 lines) of one fresh run into ``path``."""
    import cProfile
    import io
    import pstats

    from pypardiso.scipy_aliases import pypardiso_solver

    pypardiso_solver.remove_stored_factorization()
    a = problem.new_alg()
    prof = cProfile.Profile()
    prof.enable()
    a.run()
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(35)
    with open(path, "w") as fh:
        fh.write(s.getvalue())


def _mkl() -> tuple:
    """MKL's largest thread count and its version string (None each where MKL does not say)."""
    from pypardiso.scipy_aliases import pypardiso_solver

    try:
        threads = int(pypardiso_solver.libmkl.MKL_Get_Max_Threads())
    except Exception:  # noqa: BLE001
        threads = None
    try:
        buf = ctypes.create_string_buffer(256)
        pypardiso_solver.libmkl.MKL_Get_Version_String(buf, 256)
        mkl_version = buf.value.decode()
    except Exception:  # noqa: BLE001
        mkl_version = None
    return threads, mkl_version


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("npz", help="network exported by openpnm_compare")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--profile", help="write a cProfile listing (cumulative) of one fresh run to this file")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import importlib.metadata as md

    import numpy as np
    import openpnm as op
    import pypardiso
    from openpnm.algorithms import ReactiveTransport  # noqa: F401  (imported before the clock stops)
    from openpnm.solvers import PardisoSpsolve  # noqa: F401
    from pypardiso.pardiso_wrapper import PyPardisoSolver  # noqa: F401
    from pypardiso.scipy_aliases import pypardiso_solver

    ws = op.Workspace()
    ws.settings.loglevel = 40
    import_s = time.perf_counter() - t0

    d = np.load(args.npz)
    net = _Exported.read(d)
    timers = _Timers()
    _instrument(timers)

    t = time.perf_counter()
    problem = _Problem(op, net)
    alg = problem.new_alg()
    build_s = time.perf_counter() - t
    pn = problem.pn
    log(f"network: {pn.Np} pores, {pn.Nt} throats (built in {build_s:.3f} s)")

    timers.reset()
    t = time.perf_counter()
    alg.run()
    first_s = time.perf_counter() - t
    first_split, first_calls = timers.snapshot()
    r_first, i_top, i_bot = problem.resistance(alg)
    log(f"first run() {first_s:.3f} s, R = {r_first:.12e} ohm (converged {alg.soln.is_converged})")
    kcl, r_power = problem.checks(np.asarray(alg.x))

    fresh, fresh_split, same, same_split = _timed_runs(problem, timers, args.repeats, r_first, alg)
    floating_check = _floating_check(op, d, problem.v_top, problem.v_bottom)
    if args.profile:
        _profile(problem, args.profile)
    threads, mkl_version = _mkl()

    out = {
        "pores": int(pn.Np), "throats": int(pn.Nt),
        "import_s": import_s, "build_s": build_s, "first_run_s": first_s,
        "first_split": first_split, "first_calls": first_calls,
        "fresh_s": fresh, "fresh_split": fresh_split[0], "fresh_calls": fresh_split[1],
        "same_object_s": same, "same_split": same_split[0], "same_calls": same_split[1],
        "R_ohm": r_first, "R_power_ohm": r_power, "I_top_A": i_top, "I_bottom_A": i_bot, "kcl_residual": kcl,
        "converged": bool(alg.soln.is_converged),
        "floating_check": floating_check,
        "default_solver": ws.settings.default_solver,
        "solver_class": type(getattr(op.solvers, ws.settings.default_solver)()).__name__,
        "pardiso_mtype": int(pypardiso_solver.mtype),
        "mkl_max_threads": threads, "mkl_version": mkl_version,
        "versions": {p: md.version(p) for p in ("openpnm", "pypardiso", "mkl", "numpy", "scipy")},
        "pypardiso_file": pypardiso.__file__,
        "python": sys.version.split()[0],
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
