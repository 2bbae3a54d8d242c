"""The thermal validation cases at small sizes (CI convergence checks): joule-rod, plate, notch.

Each case's ``run_point`` is called directly, at element counts far below the default sweeps, and the FEM
reference on the coarsest mesh of the case's sequence (its error there, < 1.1e-3, is far below the DEM
errors checked).  Bands are the measured values with a margin; the measured numbers are in each docstring
(2-core workstation, commit dcedb19 + working tree of 2026-12-13).  Seeds are averaged where one packing
is too noisy to show a trend.
"""

import numpy as np
import pandas as pd
import pytest

from cases.joule_rod import CASE as JOULE
from cases.notch import CASE as NOTCH
from cases.plate import CASE as PLATE

SEEDS = (1, 2, 3)


def points(case, sizes, seeds=SEEDS) -> pd.DataFrame:
    frames = []
    for n in sizes:
        for s in seeds:
            df = pd.DataFrame(case.run_point("dem-paper", n, s))
            df["n_target"], df["seed"] = n, s
            frames.append(df)
    return pd.concat(frames, ignore_index=True)


def error(df, quantity, reference, n=None) -> np.ndarray:
    """Signed relative errors of ``quantity`` (one per seed) against ``reference``."""
    d = df[df.quantity == quantity]
    if n is not None:
        d = d[d.n_target == n]
    return d.sort_values("seed").value.to_numpy() / reference - 1.0


# -- joule-rod --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def joule():
    return points(JOULE, (1000, 2000))


def test_joule_rod_energy_conservation(joule):
    """Adiabatic, no conduction: the heat stored equals V I t and the engine's balance closes, to 1e-10
    (measured 1e-16 ... 5e-15); the weighted mean rise is V I t / sum C_i exactly, so its error is the
    product of the resistance and heat-capacity factors (to 1e-12); the history is linear in t."""
    stored = joule[joule.quantity == "heat_stored_J"]
    assert np.all(np.abs(stored.rel_error) < 1e-10)
    assert np.all(joule[joule.quantity == "energy_error"].value < 1e-10)
    for (_, _), g in joule.groupby(["n_target", "seed"]):
        e = g.set_index("quantity").rel_error
        product = 1.0 / (1 + e["resistance_ohm"]) / (1 + e["heat_capacity_J_per_K"]) - 1
        assert abs(e["temperature_rise_K@mean_weighted"] - product) < 1e-12
        h = g[(g.quantity == "history:temperature_rise_K@mean_weighted") & (g.t_s > 0)]
        rate = h.value / h.t_s
        assert np.ptp(rate) < 1e-12 * rate.mean()


def test_joule_rod_error_band(joule):
    """Rise after 0.01 s at 1 V against eq. 13 with f_v = 1 (138.72 K).  Measured, seeds 1/2/3:
    weighted mean +4.06 / +2.45 / -0.11 % at N = 1000, +0.06 / -0.30 / -0.92 % at 2000 (the sum of a
    resistance error, falling with N, and a heat-capacity error of opposite sign: not monotone in N, so no
    trend is asserted on it); arithmetic mean +10.35 / +9.01 / +8.30 % at 1000, +7.06 / +7.01 / +7.06 % at
    2000: its excess comes from wall elements (half the volume, faster heating), whose share falls with N."""
    th = float(JOULE.theory_rise(JOULE.t_end_s))
    assert th == pytest.approx(138.7207, rel=1e-5)
    assert np.all(np.abs(error(joule, "temperature_rise_K@mean_weighted", th, 1000)) < 0.06)
    assert np.all(np.abs(error(joule, "temperature_rise_K@mean_weighted", th, 2000)) < 0.02)
    a1 = error(joule, "temperature_rise_K@mean_arithmetic", th, 1000)
    a2 = error(joule, "temperature_rise_K@mean_arithmetic", th, 2000)
    assert np.all((a1 > 0.05) & (a1 < 0.13)) and np.all((a2 > 0.04) & (a2 < 0.10))
    assert a2.mean() < a1.mean()


# -- plate ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plate_runs():
    ref = pd.DataFrame(PLATE.run_reference("fem-p2", PLATE.references[0][1])).set_index("quantity").value
    return points(PLATE, (1000, 3000)), ref


def test_plate_potentials_and_resistance(plate_runs):
    """Potential at P1 / P2 and R against FEM P2 (h = 1.6 mm).  Measured, seeds 1/2/3:
    P1 +1.33 / -0.40 / +2.45 % (1000), +0.18 / +2.91 / +0.16 % (3000); P2 +4.03 / +3.54 / +3.19 % (1000),
    +2.42 / +2.92 / +3.36 % (3000); R -9.6 / -14.0 / -13.0 % (1000), -6.0 / -5.1 / -5.1 % (3000).
    The paper: <= 4.2 % at 5000-20000.  The P2 and R errors fall with N (electrodes imposed ~rbar inside
    their faces); P1 scatters by packing."""
    df, ref = plate_runs
    p1 = [error(df, "potential_V@P1", ref["potential_V@P1"], n) for n in (1000, 3000)]
    p2 = [error(df, "potential_V@P2", ref["potential_V@P2"], n) for n in (1000, 3000)]
    r = [error(df, "resistance_ohm", ref["resistance_ohm"], n) for n in (1000, 3000)]
    assert np.all(np.abs(p1[0]) < 0.06) and np.all(np.abs(p1[1]) < 0.04)
    assert np.all((p2[0] > 0) & (p2[0] < 0.06)) and np.all((p2[1] > 0) & (p2[1] < 0.045))
    assert np.all((r[0] < -0.06) & (r[0] > -0.18)) and np.all((r[1] < -0.02) & (r[1] > -0.08))
    assert np.mean(p2[1]) < np.mean(p2[0])
    assert np.mean(np.abs(r[1])) < np.mean(np.abs(r[0]))


# -- notch ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def notch_runs():
    ref = pd.DataFrame(NOTCH.run_reference("fem-p2", NOTCH.references[0][1])).set_index("quantity").value
    return points(NOTCH, (1000, 3000)), ref


def test_notch_resistance_converges(notch_runs):
    """R against FEM P2 (h = 0.2 mm graded).  Measured, seeds 1/2/3: +7.3 / +12.8 / +12.8 % at N = 1000
    (mean 11.0 %), +6.7 / +7.3 / +7.3 % at 3000 (mean 7.1 %); the default sweep continues 7.1 -> 3.7 %
    from 5000 to 40000 (paper 9.2 -> 6.7 %)."""
    df, ref = notch_runs
    r1 = error(df, "resistance_ohm", ref["resistance_ohm"], 1000)
    r3 = error(df, "resistance_ohm", ref["resistance_ohm"], 3000)
    assert np.all((r1 > 0.03) & (r1 < 0.18)) and np.all((r3 > 0.03) & (r3 < 0.10))
    assert r3.mean() < r1.mean()


def test_notch_temperature_and_gradient(notch_runs):
    """Notch temperature rise (weighted mean over the 0.2 mm sphere) and dV/dx over |x - 3.5 mm| <= 0.1 mm
    against FEM.  Measured, seeds 1/2/3: T +9.8 / +33.2 / +22.7 % at 1000 (few elements across the notch
    section: 2.5 diameters), +5.8 / +9.9 / -2.0 % at 3000; gradient -7.0 / +3.4 / +38.4 % at 1000 and
    -0.4 / +11.3 / -2.2 % at 3000 (mean +2.9 %): a slope fitted to the ~40 elements of a 0.2 mm slab scatters
    by packing, so only its seed mean is held to a band.  The explicit time error at the notch (against the
    exact-in-time solution) stays below 1 %; energy to 1e-10."""
    df, ref = notch_runs
    t1 = error(df, "temperature_rise_K@notch", ref["temperature_rise_K@notch"], 1000)
    t3 = error(df, "temperature_rise_K@notch", ref["temperature_rise_K@notch"], 3000)
    g3 = error(df, "potential_gradient_V_per_m@notch+-0.1mm", ref["potential_gradient_V_per_m@notch+-0.1mm"],
               3000)
    assert np.all(np.abs(t3) < 0.12) and np.mean(np.abs(t3)) < np.mean(np.abs(t1))
    assert abs(np.mean(g3)) < 0.06
    te = df[df.quantity == "time_error@notch"].value
    assert np.all((te > 0) & (te < 0.01))
    assert np.all(np.abs(df[df.quantity == "heat_stored_J"].rel_error) < 1e-10)
    assert np.all(df[df.quantity == "energy_error"].value < 1e-10)
    # the 4 rbar slab holds more elements as N grows (paper: 100 -> 362 from 5000 to 40000)
    slab = df[df.quantity == "notch_slab_elements"].groupby("n_target").value.mean()
    assert slab[3000] > slab[1000]
