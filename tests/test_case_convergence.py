"""CI convergence checks, one per validation case: rod, plate, joule-rod, notch, torsion, stability.

Each case object is called directly (``CASE.run_point(model, n, seed)``, ``CASE.run_reference(model, h)``)
at small sizes, and each test asserts (1) the DEM error within a band, (2) that the error does not grow
from the smaller to the larger size (seed means where one packing is too noisy) or, where even that is not
monotone at CI sizes, the strongest statement that holds, and (3) the observed convergence of the FEM
reference where the case has one.  One test per case and per module-scoped fixture, so that ``pytest -n 2``
computes each point once (xdist hands consecutive tests to different workers).

What is already checked elsewhere is not repeated here:

- tests/test_cases_thermal.py: joule-rod at N = 1000 / 2000 (bands, energy, the error's factorisation, the
  arithmetic-mean trend), plate at 1000 / 3000 (P1, P2, R bands against FEM h = 1.6 mm; P2 and R trends),
  notch at 1000 / 3000 (R, notch temperature and gradient bands against FEM h = 0.2 mm; R and T trends);
- tests/test_fem_conduction.py: the FEM's own orders on the rod against the exact R (P1 faceted: 2.0,
  asserted in [1.7, 2.3]; curved P2: 4.0); tests/test_fem_heat.py: BE / CN time orders;
- tests/test_torsion.py: calibration, first break at theta_y and R never falling, at N = 500;
- tests/test_stability_case.py: bounded / refused / monotone flags of the stability case at N = 200, seed 1;
  tests/test_thermal.py::test_schemes_converge_to_exact: explicit / BE / CN orders 1 / 1 / 2 at dt =
  0.1-0.4 dt_eigen on the engine directly;
- tests/test_runner.py: the rod through the runner at N = 300 / 400 (contract only, no band).

Where the bands come from: the numbers quoted in each test were measured on the 2-core workstation on
2026-12-13 (Python 3.11.7) by the same calls as the fixtures; ``python tests/test_case_convergence.py``
recomputes and prints them (seeds 1-5 for the rod).  Seeds 1-3 reproduce the committed reports
(reports/<case>/report.md) exactly where the sizes coincide.  Signed relative errors throughout.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cases.geometry import MM
from cases.joule_rod import CASE as JOULE
from cases.notch import CASE as NOTCH
from cases.plate import CASE as PLATE
from cases.rod import CASE as ROD
from cases.stability import CASE as STABILITY
from cases.torsion import TorsionCase
from fem_reference.refinement import fit_order, refinement_study

MODEL = "dem-paper"
SEEDS = (1, 2, 3)


def dem_points(case, sizes, seeds=SEEDS) -> pd.DataFrame:
    """``case.run_point`` at every (size, seed), as one frame with ``n_target`` and ``seed`` columns."""
    frames = []
    for n in sizes:
        for s in seeds:
            df = pd.DataFrame(case.run_point(MODEL, n, s))
            df["n_target"], df["seed"] = n, s
            frames.append(df)
    return pd.concat(frames, ignore_index=True)


def fem_points(case, hs) -> pd.DataFrame:
    """``case.run_reference("fem-p2", h)`` on every mesh size, with an ``h_m`` column (coarse to fine)."""
    frames = []
    for h in hs:
        df = pd.DataFrame(case.run_reference("fem-p2", h))
        df["h_m"] = h
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def per_seed(df, quantity, n, col="rel_error") -> np.ndarray:
    """One value per seed (sorted by seed) of ``quantity`` at size ``n``."""
    d = df[(df.quantity == quantity) & (df.n_target == n)].sort_values("seed")
    return d[col].to_numpy(dtype=float)


def on_meshes(df, quantity) -> np.ndarray:
    """``quantity`` on each mesh, coarse to fine."""
    return df[df.quantity == quantity].sort_values("h_m", ascending=False).value.to_numpy(dtype=float)


def spread(values) -> float:
    """max / min - 1 of positive values."""
    values = np.asarray(values, float)
    return float(values.max() / values.min() - 1.0)


# -- rod (paper 3.1, table III) ----------------------------------------------------------------------------
# R against rho_e (l - 2 rbar) / (pi r^2), the rows' own rel_error.  Measured, seeds 1..5:
#   N = 1000: +5.90 / +8.89 / +10.47 / +5.70 / +8.81 %   (seeds 1-3 mean 8.42 %)
#   N = 2000: +6.12 / +6.26 / +6.80  / +7.91 / +7.25 %   (seeds 1-3 mean 6.40 %)
#   N = 5000: +4.25 / +4.42 / +6.29  / +6.06 / +5.09 %   (seeds 1-3 mean 4.98 %)
# seeds 1-3 are reports/rod/report.md's; paper table III: 6.1 / 10.5 / 9.2 % (1000), 12.3 / 12.6 / 15.6 %
# (2000), 4.1 / 5.8 / 4.0 % (5000): the paper itself is not monotone there; ours falls on through 10000 /
# 20000 (4.33 / 3.55 %, the report).  Single seeds are not monotone (seed 1: 5.90 -> 6.12, seed 4: 5.70 ->
# 7.91 -> 6.06), nor is the seed spread (4.6 / 0.7 / 2.0 points over seeds 1-3), so the trend is asserted on
# the seed mean.  Below 1000 even the seed mean is not monotone: 13.6 / 8.4 / 12.9 % at N = 50 / 100 / 500
# (the stability case's tiny domains, seeds 1-3; the rod at 500, seeds 1-3: +10.9 / +14.2 / +13.7 %).
ROD_SIZES = (1000, 2000, 5000)
ROD_BAND = {1000: (0.03, 0.14), 2000: (0.04, 0.10), 5000: (0.025, 0.09)}  # per seed
ROD_MEAN_BAND = {1000: (0.06, 0.11), 2000: (0.05, 0.08), 5000: (0.035, 0.065)}  # mean of seeds 1-3


@pytest.fixture(scope="module")
def rod():
    return dem_points(ROD, ROD_SIZES)


def test_rod_resistance_band_and_trend(rod):
    """The rod's R error within its band at 1000, 2000 and 5000 elements and falling in the seed mean;
    the electrode planes are not the error (R against the measured planes differs by <= 0.09 %, mean
    electrode gap 0.989-1.018 rbar) and looser contact rules raise it (seed means 8.42 / 9.32 / 10.57 % at
    gap 0 / 0.01 / 0.02 for 1000, 6.40 / 7.58 / 8.48 % for 2000, 4.98 / 6.70 / 7.53 % for 5000).  No FEM
    reference: the rod's is analytic (the FEM's own order on it: tests/test_fem_conduction.py)."""
    e = {n: per_seed(rod, "resistance_ohm", n) for n in ROD_SIZES}
    for n in ROD_SIZES:
        lo, hi = ROD_BAND[n]
        assert np.all((e[n] > lo) & (e[n] < hi)), (n, e[n])
        lo, hi = ROD_MEAN_BAND[n]
        assert lo < e[n].mean() < hi, (n, e[n])
    means = [e[n].mean() for n in ROD_SIZES]
    assert np.all(np.diff(means) < -0.005), means
    for n in ROD_SIZES:
        r = per_seed(rod, "resistance_ohm", n, "value")
        assert np.all(np.abs(per_seed(rod, "resistance_ohm@offset", n, "value") / r - 1) < 0.002)
        gap = per_seed(rod, "electrode_gap_m", n, "value") / per_seed(rod, "rbar_m", n, "value")
        assert np.all(np.abs(gap - 1) < 0.03), gap
        g0, g1, g2 = (per_seed(rod, q, n).mean() for q in
                      ("resistance_ohm", "resistance_ohm@gap=0.01", "resistance_ohm@gap=0.02"))
        assert g0 < g1 < g2, (n, g0, g1, g2)
        assert np.all(per_seed(rod, "kcl_residual", n, "value") < 1e-8)


# -- plate (paper 3.2, fig. 9): the FEM reference's convergence ---------------------------------------------
# DEM bands and trends: tests/test_cases_thermal.py::test_plate_potentials_and_resistance (N = 1000 / 3000).
# Not asserted anywhere because it does not hold: the V(P1) error shrinking with N.  It is a single-point
# value dominated by packing scatter: seed means of |error| 1.39 / 1.08 % at 1000 / 3000, then 0.43 / 0.91 /
# 1.57 % at 5000 / 10000 / 20000 (reports/plate/report.md).
# FEM: curved P2 on the case's three coarsest meshes h = 1.6 / 1.13 / 0.8 mm (PLATE.references[:3]), measured
# R = 7.2455071e-05 / 7.2462411e-05 / 7.2465829e-05 ohm: successive differences 7.34e-9, 3.42e-9, observed
# order 2.20 (refinement_study, the method the case's reference uses); against the case's reference
# 7.246734e-05 (Richardson over 1.13 / 0.8 / 0.57 mm, reports/plate/report.md) the errors are -1.69e-4 /
# -6.8e-5 / -2.1e-5.  The order is pre-asymptotic: the next pair (0.8 -> 0.57 mm) gives 3.4.  P1 elements
# on the plate converge at order 1.0-1.5 only (h = 1.6 ... 0.57 mm), so the "P1 order 2" statement is
# checked on the rod (tests/test_fem_conduction.py), not here.  V(P1) / V(P2) vary by <= 1.9e-4 / 3e-6
# relative over the three meshes, without a clean order (differences 2.7e-5, 5.5e-5 V at P1).
PLATE_R_REFERENCE = 7.246734e-05  # ohm, reports/plate/report.md


@pytest.fixture(scope="module")
def plate_fem():
    hs = [h for _, h in PLATE.references[:3]]
    return hs, fem_points(PLATE, hs)


def test_plate_fem_reference_converges(plate_fem):
    """R of the plate's FEM reference rises under refinement (a conforming discretisation over-estimates
    the conductance), at observed order 2.2 on the three coarsest meshes; the coarsest mesh, which the DEM
    checks of tests/test_cases_thermal.py use, is within 5e-4 of the case's extrapolated reference, and
    the probe potentials agree over the meshes to 5e-4: both far below the DEM errors (mean |error| over
    seeds >= 4e-3 at every N measured)."""
    hs, df = plate_fem
    r = on_meshes(df, "resistance_ohm")
    assert np.all(np.diff(r) > 0), r
    study = refinement_study(hs, r)
    assert 1.7 < study.order < 2.7, study.order
    err = r / PLATE_R_REFERENCE - 1
    assert np.all(err < 0) and np.all(np.diff(np.abs(err)) < 0), err
    assert abs(err[0]) < 5e-4 and abs(err[-1]) < 1e-4, err
    assert abs(study.extrapolated / PLATE_R_REFERENCE - 1) < 1e-4
    for q in ("potential_V@P1", "potential_V@P2"):
        v = on_meshes(df, q)
        assert spread(v) < 5e-4, (q, v)


# -- joule-rod (paper 3.3, fig. 11): the case's own size ---------------------------------------------------
# tests/test_cases_thermal.py checks N = 1000 / 2000 (energy to 1e-10, the factorisation of the error into
# resistance x heat capacity to 1e-12, bands, the arithmetic-mean trend).  Missing there: the case's own
# size, 5000, whose numbers the report and the paper give.  Weighted-mean rise against eq. 13 (138.72 K),
# seeds 1/2/3 (reports/joule-rod/report.md, reproduced): +0.06 / -0.30 / -0.92 % at 2000, -2.95 / -3.40 /
# -4.06 % at 5000 (and +4.06 / +2.45 / -0.11 % at 1000): NOT monotone in N.  It is the product of the
# resistance factor R_th / R_DEM (-1.61 / -1.74 / -2.24 % at 2000, -0.99 / -1.15 / -2.89 % at 5000) and the
# heat-capacity factor rho_c c Vol / sum C_i, which changes sign between the CI sizes and the case's size:
# +1.70 / +1.47 / +1.35 % at 2000, -1.98 / -2.28 / -1.20 % at 5000 (+4.32 / +5.62 / +4.48 % at 1000).
# What does converge monotonically: the arithmetic-mean error (wall elements with half the volume heat
# faster, and their share falls with N): seed means +9.22 / +7.04 / +3.71 % at 1000 / 2000 / 5000.
# Paper: "about 1.4 %" at 5000; the candidate readings that come close are the weighted mean against the
# DEM's own power (-1.98 / -2.28 / -1.20 % at 5000) and the arithmetic mean as an absolute
# temperature (1.35 / 1.19 / 1.04 %).
JOULE_SIZES = (2000, 5000)


@pytest.fixture(scope="module")
def joule():
    return dem_points(JOULE, JOULE_SIZES)


def test_joule_rod_case_size_band_and_trend(joule):
    """Joule heating of the rod at the case's N = 5000 within the report's band, the paper's 1.4 % within
    reach of the readings that match it, and the arithmetic-mean error still falling from 2000 to 5000."""
    w5 = per_seed(joule, "temperature_rise_K@mean_weighted", 5000)
    assert np.all((w5 > -0.06) & (w5 < -0.015)), w5
    w2 = per_seed(joule, "temperature_rise_K@mean_weighted", 2000)
    assert np.all(np.abs(w2) < 0.025), w2  # crosses zero between 1000 and 5000: no trend asserted
    cap5 = 1 / (1 + per_seed(joule, "heat_capacity_J_per_K", 5000)) - 1
    res5 = 1 / (1 + per_seed(joule, "resistance_ohm", 5000)) - 1
    assert np.all((cap5 > -0.035) & (cap5 < -0.005)) and np.all((res5 > -0.045) & (res5 < 0.005)), (cap5, res5)
    power = np.abs(per_seed(joule, "temperature_rise_K@mean_weighted_vs_dem_power", 5000))
    absolute = np.abs(per_seed(joule, "temperature_K@mean_arithmetic_absolute", 5000))
    assert np.all((power > 0.005) & (power < 0.035)) and np.all((absolute > 0.005) & (absolute < 0.02))
    a2 = per_seed(joule, "temperature_rise_K@mean_arithmetic", 2000)
    a5 = per_seed(joule, "temperature_rise_K@mean_arithmetic", 5000)
    assert np.all((a5 > 0.015) & (a5 < 0.06)), a5
    assert a5.mean() < a2.mean() - 0.01, (a2, a5)
    assert np.all(np.abs(joule[joule.quantity == "heat_stored_J"].rel_error) < 1e-10)


# -- notch (paper 3.3, figs. 12-14): the FEM reference's convergence ----------------------------------------
# DEM bands and trends: tests/test_cases_thermal.py::test_notch_* (N = 1000 / 3000, against FEM h = 0.2 mm).
# FEM: the case's recipe (curved P2 graded to h / 4 within 0.25 mm of the re-entrant edges) through
# run_reference, on the case's coarsest mesh h = 0.2 mm and two coarser ones, 0.4 / 0.28 mm (the case's
# 0.14 / 0.1 mm cost 13 / 30 s of CPU; measured 1 + 1 + 3 s for these three).  Measured:
#   R = 5.642231e-3 / 5.647686e-3 / 5.652228e-3 ohm; against the case's reference 5.65661e-3 (Richardson
#   over 0.2 / 0.14 / 0.1 mm, reports/notch/report.md): -2.54e-3 / -1.58e-3 / -7.7e-4, fitted order 1.71.
#   The successive-difference order is NOT stable at any affordable size: 0.51 (0.4 / 0.28 / 0.2),
#   1.65 (0.28 / 0.2 / 0.14), 2.47 (0.2 / 0.14 / 0.1); fem_reference/README.md: not asymptotic, the edge
#   singularity limits R to ~h^(4/3) eventually.  So the order is asserted against the case's reference,
#   in a wide band, and the successive-difference order is not asserted.
#   T at the notch centre point after 0.01 s: 207.187 / 207.709 / 207.982 K, observed order 1.83.
#   The sphere mean the DEM is compared with (203.0 K) is not monotone under refinement (202.68 / 203.48 /
#   203.76 / 203.76 / 203.67 K from 0.4 to 0.1 mm: the sphere cuts cells), as the case documents.
NOTCH_HS = (0.4 * MM, 0.28 * MM, 0.2 * MM)  # the last is NOTCH.references[0][1]: the same float, the same mesh
NOTCH_R_REFERENCE = 5.65661e-3  # ohm, reports/notch/report.md


@pytest.fixture(scope="module")
def notch_fem():
    assert NOTCH_HS[-1] == NOTCH.references[0][1]
    return fem_points(NOTCH, NOTCH_HS)


def test_notch_fem_reference_converges(notch_fem):
    """R of the notch FEM rises monotonically towards the case's reference (error halving over a
    factor 2 in h, fitted order 1.2-2.4) and is within 1.5e-3 of it on the case's coarsest mesh, an
    order of magnitude below the DEM's R errors (3-13 %); the notch-centre temperature rises
    monotonically at order 1.3-2.4; the heat solve conserves energy."""
    r = on_meshes(notch_fem, "resistance_ohm")
    assert np.all(np.diff(r) > 0), r
    err = r / NOTCH_R_REFERENCE - 1
    assert np.all(err < 0) and np.all(np.diff(np.abs(err)) < 0), err
    assert 1.2 < fit_order(NOTCH_HS, err) < 2.4, err
    assert abs(err[-1]) < 1.5e-3, err
    t = on_meshes(notch_fem, "temperature_rise_K@notch_point")
    assert np.all(np.diff(t) > 0), t
    assert 1.3 < refinement_study(NOTCH_HS, t).order < 2.4, t
    assert np.all(np.abs(on_meshes(notch_fem, "energy_imbalance")) < 1e-12)


# -- torsion (paper 4, fig. 16): the calibration's convergence -----------------------------------------------
# The full loading (to 0.08 rad) costs 100 s per seed at the case's N = 5000 and its cut angle scatters by
# packing without a trend (1000: 0.057 rad / not cut / 0.042 rad; 5000: 0.068 / 0.058 / 0.059 rad), so it
# is not a CI quantity; tests/test_torsion.py runs it once at 500.  Here the twist stops at 0.046 rad, just
# past theta_y = 0.0416 rad (calibration + first breaks, 1-4 s per point), at N = 1000 / 2000.  Measured,
# seeds 1/2/3: E_mu 858.9 / 837.0 / 900.8 GPa (1000), 860.9 / 869.8 / 896.6 GPa (2000); the report's 5000:
# 891.9 / 880.2 / 900.6 GPa (mean 890.9), and 931.2 / 895.0 / 858.6 GPa at 500.  The seed spread (max/min - 1)
# falls 8.5 / 7.6 / 4.1 / 2.3 % from 500 to 5000: the calibrated micro-modulus becomes packing-independent.
# Its seed mean is not monotone (895 / 866 / 876 / 891 GPa): only its distance to the 5000 value is bounded.
# R0 is the rod case's resistance on the same packing (same container, N, seed): the rod bands hold.
TORSION_SIZES = (1000, 2000)
TORSION_E_MU_5000 = 890.9e9  # Pa, reports/torsion/report.md (seeds 1-3 mean)


@pytest.fixture(scope="module")
def torsion():
    case = TorsionCase()
    case.theta_step, case.theta_max = 2e-3, 0.046
    return dem_points(case, TORSION_SIZES)


def test_torsion_calibration_converges(torsion):
    """E_mu calibrated to G J / l exactly at every packing, within 800-960 GPa, its seed spread falling
    from 1000 to 2000 and its seed mean within 5 % of the 5000-element mean; the intact resistance within
    the rod's bands and falling (the first break at theta_y: tests/test_torsion.py)."""
    assert np.all(np.abs(torsion[torsion.quantity == "torsional_stiffness_Nm_per_rad"].rel_error) < 1e-9)
    e_mu = {n: per_seed(torsion, "E_mu_Pa", n, "value") for n in TORSION_SIZES}
    for n in TORSION_SIZES:
        assert np.all((e_mu[n] > 800e9) & (e_mu[n] < 960e9)), (n, e_mu[n])
        assert abs(e_mu[n].mean() / TORSION_E_MU_5000 - 1) < 0.05, (n, e_mu[n])
    assert spread(e_mu[1000]) < 0.12 and spread(e_mu[2000]) < spread(e_mu[1000]), e_mu
    r0 = {n: per_seed(torsion, "resistance0_ohm", n) for n in TORSION_SIZES}
    for n in TORSION_SIZES:
        lo, hi = ROD_BAND[n]
        assert np.all((r0[n] > lo) & (r0[n] < hi)), (n, r0[n])
    assert r0[2000].mean() < r0[1000].mean()


# -- stability: the time-discretisation errors the case reports ----------------------------------------------
# tests/test_stability_case.py checks the flags at N = 200 seed 1; tests/test_thermal.py the orders at small
# steps on the engine.  Here the case's own rows, N = 200 seed 2 (another packing; 20 s of CPU: every point
# runs the 16 time-step studies to 3e4 dt_eigen).  Measured (N, seed) = (200, 1/2/3), (1000, 1) (the report):
#   explicit error, 0.5 -> 0.9 dt_eigen: order 1.011 / 1.011 / 1.011, 1.000;
#   backward Euler, 1 -> 10 dt_eigen: order 0.998 / 0.996 / 0.997, 0.989;
#   Crank-Nicolson, 1 -> 10 dt_eigen: order 2.18 / 2.11 / 2.12, 2.35; its error at dt_eigen 4.9-5.1e-6, 7e-7;
#   divergence past the limit: an explicit step f dt_eigen amplifies the top mode by |1 - 2 f| per step, so
#   the step it crosses the blow-up threshold, k_f, has k_f ln|1 - 2 f| the same for every f where that mode
#   dominates: 648 x ln 1.02 = 12.8 vs 71 x ln 1.2 = 12.9 (seed 1), 19.0 vs 19.1 (seed 2), 12.3 vs 12.6
#   (seed 3), 14.6 vs 14.6 (1000).  At f = 2 several modes are unstable and the law does not hold (13.2 for
#   seed 2).  Not monotone in dt: the BE and CN errors past 100 dt_eigen (the run reaches the steady state).
#   Tiny domains' R error (same seed for 50 and 100 elements): +11.3 / +21.5 / +7.8 % at 50, +7.8 / +5.4 /
#   +12.1 % at 100, seeds 1/2/3: the seed mean falls (13.6 -> 8.4 %), single seeds do not (seed 3 rises), so
#   only the band is asserted at the one seed run here.
STABILITY_POINT = (200, 2)


@pytest.fixture(scope="module")
def stability():
    n, seed = STABILITY_POINT
    return {r["quantity"]: r for r in STABILITY.run_point(MODEL, n, seed)}


def test_stability_time_orders_and_divergence(stability):
    """The stability case's time errors converge at the schemes' orders (explicit 1, backward Euler 1,
    Crank-Nicolson 2) over the steps it reports, its explicit runs past the limit diverge at the rate of
    the network's top mode, and its tiny domains' R errors (against rho_e (l - 2 rbar) / (pi r^2)) stay
    in band."""
    def err(scheme, f):
        return stability[f"stability:time_error:{scheme}@{f}"]["value"]

    def order(scheme, f1, f2):
        return np.log(err(scheme, f2) / err(scheme, f1)) / np.log(float(f2) / float(f1))

    assert 0.9 < order("explicit", "0.5", "0.9") < 1.1
    assert 0.85 < order("backward-euler", "1", "10") < 1.15
    assert 1.8 < order("crank-nicolson", "1", "10") < 2.6
    assert err("crank-nicolson", "1") < 2e-5 and err("backward-euler", "1") < 5e-3
    assert err("explicit", "0.5") < err("explicit", "0.9") < err("explicit", "0.99") < 5e-3
    k = {f: stability[f"stability:diverged_at_step:explicit@{f}"]["value"] for f in ("1.01", "1.1", "2")}
    assert k["1.01"] > k["1.1"] > k["2"] >= 1
    rate = [k[f] * np.log(abs(1 - 2 * float(f))) for f in ("1.01", "1.1")]
    assert abs(rate[0] / rate[1] - 1) < 0.1, (k, rate)
    for tiny, hi in ((50, 0.30), (100, 0.20)):
        e = stability[f"resistance_ohm@n={tiny}"]["rel_error"]
        assert 0 < e < hi, (tiny, e)


# -- the measured numbers behind the bands -------------------------------------------------------------------
def _main() -> None:  # pragma: no cover - a measurement script, not a test
    pd.set_option("display.width", 200)

    def table(df, quantities, col="rel_error", scale=100.0):
        d = df[df.quantity.isin(quantities)]
        print((scale * d.pivot_table(index=["quantity", "n_target"], columns="seed", values=col)).round(2))

    print("rod, R error (%), seeds 1-5")
    table(dem_points(ROD, ROD_SIZES, (1, 2, 3, 4, 5)), ["resistance_ohm", "resistance_ohm@offset",
                                                        "resistance_ohm@gap=0.01", "resistance_ohm@gap=0.02"])
    hs = [h for _, h in PLATE.references[:3]]
    plate = fem_points(PLATE, hs)
    r = on_meshes(plate, "resistance_ohm")
    print("plate FEM R", r, "order", refinement_study(hs, r).order, "vs reference", r / PLATE_R_REFERENCE - 1)
    print("joule-rod (%); heat_capacity / resistance rows are sum C_i / (rho_c c Vol) - 1 and R / R_th - 1, "
          "the factors quoted above are 1 / (1 + x) - 1")
    table(dem_points(JOULE, JOULE_SIZES), ["temperature_rise_K@mean_weighted", "temperature_rise_K@mean_arithmetic",
                                           "heat_capacity_J_per_K", "resistance_ohm"])
    notch = fem_points(NOTCH, NOTCH_HS)
    r, t = on_meshes(notch, "resistance_ohm"), on_meshes(notch, "temperature_rise_K@notch_point")
    print("notch FEM R", r, "vs reference", r / NOTCH_R_REFERENCE - 1, "order",
          fit_order(NOTCH_HS, r / NOTCH_R_REFERENCE - 1), "T centre", t, "order", refinement_study(NOTCH_HS, t).order)
    case = TorsionCase()
    case.theta_step, case.theta_max = 2e-3, 0.046
    print("torsion E_mu (GPa), R0 error (%)")
    tors = dem_points(case, TORSION_SIZES)
    table(tors, ["E_mu_Pa"], col="value", scale=1e-9)
    table(tors, ["resistance0_ohm"])
    n, seed = STABILITY_POINT
    for r in STABILITY.run_point(MODEL, n, seed):
        if any(k in r["quantity"] for k in ("time_error", "diverged", "resistance_ohm@n=")):
            print("stability", r["quantity"], r["value"], r["rel_error"])


if __name__ == "__main__":
    _main()
