"""The stability case end to end on a small rod: what it reports is what the engine does."""

import numpy as np

from cases.stability import CASE


def test_stability_case_small():
    rows = {r["quantity"]: r for r in CASE.run_point("dem-paper", 200, 1)}
    for f in ("0.5", "0.9", "0.99"):
        assert rows[f"stability:bounded:explicit@{f}"]["value"] == 1
        assert rows[f"stability:guard_accepts:explicit@{f}"]["value"] == 1
    for f in ("1.01", "1.1", "2"):  # past the limit: diverges when forced, and the guard refuses it
        assert rows[f"stability:bounded:explicit@{f}"]["value"] == 0
        assert rows[f"stability:guard_accepts:explicit@{f}"]["value"] == 0
    for f in ("1", "10", "100", "1000", "10000"):
        assert rows[f"stability:bounded:backward-euler@{f}"]["value"] == 1
        assert rows[f"stability:monotone:backward-euler@{f}"]["value"] == 1
    # time error of backward Euler grows with the step at small steps (first order)
    be = {f: rows[f"stability:time_error:backward-euler@{f}"]["value"] for f in ("1", "10")}
    assert be["10"] > be["1"]
    for rho in ("1e-08", "100"):
        assert abs(rows[f"resistance_ohm@rho={rho}"]["rel_error"]) < 1e-12
    for n in (50, 100):
        assert rows[f"temperature_finite@n={n}"]["value"] == 1
        assert rows[f"energy_error@n={n}"]["value"] < 1e-10
        assert np.isfinite(rows[f"resistance_ohm@n={n}"]["value"])
