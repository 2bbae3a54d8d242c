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
