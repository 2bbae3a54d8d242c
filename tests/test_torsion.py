"""The pin torsion case (paper section 4) on a small rod: rows, references, fields, report."""

import math

import numpy as np
import pandas as pd
import pytest

from cases.torsion import TorsionCase
from workbench import render


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    case = TorsionCase()
    case.theta_step, case.theta_max = 2e-3, 0.1
    folder = tmp_path_factory.mktemp("torsion")
    (folder / "fields").mkdir()
    rows = case.run_point("dem-paper", 500, 1, artifacts=folder / "fields")
    df = pd.DataFrame(rows)
    df["seed"], df["model"], df["n_target"] = 1, "dem-paper", 500
    return case, df, folder


def _value(df, q, col="value"):
    return float(df[df.quantity == q][col].iloc[0])


def test_calibration_and_first_break(run):
    case, df, _ = run
    assert case.theta_y == pytest.approx(0.0416, abs=5e-5)
    assert abs(_value(df, "torsional_stiffness_Nm_per_rad", "rel_error")) < 0.05
    assert _value(df, "theta_first_break_rad") == pytest.approx(case.theta_y, rel=1e-6)
    assert _value(df, "E_mu_Pa") > 0


def test_resistance_grows_with_damage(run):
    _, df, _ = run
    r = df[df.quantity == "R_over_R0"].sort_values("theta_rad").value.to_numpy()
    assert r[0] == 1.0
    assert np.all(np.diff(r[np.isfinite(r)]) >= -1e-9)  # cracks only grow: R never falls
    final = r[-1]
    assert (_value(df, "cut") == 1.0) == (not math.isfinite(final))
    broken = df[df.quantity == "broken_bonds@theta"].sort_values("theta_rad").value.to_numpy()
    assert np.all(np.diff(broken) >= 0) and broken[-1] == _value(df, "broken_bonds")


def test_fields_and_report(run):
    case, df, folder = run
    files = sorted(p.name for p in (folder / "fields").iterdir())
    assert any(f.endswith("_bonds.vtp") for f in files) and any(f.endswith("_fields.npz") for f in files)
    text = (folder / "fields" / [f for f in files if f.endswith("_bonds.vtp")][0]).read_text()
    assert 'Name="broken"' in text
    md = case.report_sections(df, folder)
    assert "fig16_torsion.png" in md and (folder / "fig16_torsion.png").stat().st_size > 0
    assert any(p.name.endswith("_cracks.png") for p in folder.iterdir()) or render.available() is not None


MECHANICS_ROWS = ("E_mu_Pa", "torsional_stiffness_Nm_per_rad", "failure_stress_Pa", "theta_first_break_rad",
                  "broken_bonds", "cut", "theta_cut_rad", "solves", "tau_max_over_tau_y", "broken_bonds@theta")


def _values(df, quantities=None):
    d = df[~df.quantity.str.contains("_s_per_|run_s")]  # the timings aside
    if quantities is not None:
        d = d[d.quantity.isin(quantities)]
    return d.quantity.tolist(), d.value.fillna(-1.0).to_numpy()


def test_a_sweep_computes_the_mechanics_once_for_both_models(run, tmp_path, monkeypatch):
    """Within a sweep (the kept folder named) the first point keeps its mechanics; the other model's point
    reads it, and gets the mechanics' values, its wall time counting the mechanics; what a point reads is what
    it would have computed (the values of the fixture's point, computed with nothing kept)."""
    from common import kept

    case, alone, _ = run
    monkeypatch.setenv(kept.ENV, str(tmp_path))
    first = pd.DataFrame(case.run_point("dem-paper", 500, 1))
    assert len(list((tmp_path / "torsion").glob("*.npz"))) == 1
    names, values = _values(first)
    assert names == _values(alone)[0]
    np.testing.assert_array_equal(values, _values(alone)[1])
    again = pd.DataFrame(case.run_point("dem-paper", 500, 1))  # read back: the same values
    np.testing.assert_array_equal(_values(again)[1], values)
    other = pd.DataFrame(case.run_point("dem-laguerre", 500, 1))
    np.testing.assert_array_equal(_values(other, MECHANICS_ROWS)[1], _values(first, MECHANICS_ROWS)[1])
    assert len(list((tmp_path / "torsion").glob("*.npz"))) == 1
    solves = _value(first, "solves") * _value(first, "mechanics_solve_s_per_solve")
    assert _value(other, "run_s") >= solves  # the mechanics it read counts in its wall time
    assert _value(other, "mechanics_solve_s_per_solve") == _value(first, "mechanics_solve_s_per_solve")


def test_kept_mechanics_are_told_apart_and_an_unreadable_one_is_computed_again(tmp_path, monkeypatch):
    from common import kept
    from dem import DEFAULT_GAP, on_face, pack
    from geometry import rod

    case = TorsionCase()
    container = rod(case.radius_m, case.length_m).container()
    d = pack(container, n=300, seed=1).with_contacts(DEFAULT_GAP)
    bot, top = on_face(d, container, "bottom"), on_face(d, container, "top")
    key = case._mechanics_key(d, bot, top)
    other = TorsionCase()
    for name, value in (("rtol", 1e-8), ("theta_max", 0.05), ("batch_radius_rbar", None), ("radius_ratio", 0.3)):
        setattr(other, name, value)
        assert other._mechanics_key(d, bot, top) != key, name
        setattr(other, name, getattr(case, name))
    assert other._mechanics_key(d, bot, top) == key
    assert case._mechanics_key(d, top, bot) != key  # the grips swapped
    case.theta_step, case.theta_max = 2e-3, 0.05
    monkeypatch.setenv(kept.ENV, str(tmp_path))
    fresh = case.mechanics(d, bot, top)
    (path,) = (tmp_path / "torsion").glob("*.npz")
    path.write_bytes(b"not an archive")
    again = case.mechanics(d, bot, top)
    assert fresh.reused_s == again.reused_s == 0.0  # computed again, and kept whole
    np.testing.assert_array_equal(again.history.order, fresh.history.order)
    assert case.mechanics(d, bot, top).reused_s == again.wall_s > 0
