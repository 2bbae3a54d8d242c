"""Packings kept for the other points of a sweep (dem.packing.cache): the same packing to the bit, made once,
its quench's time still counted; told apart by everything it depends on; nothing kept outside a sweep."""

import numpy as np
import pytest

import common.kept
import dem
from dem.packing import cache

ROD = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


@pytest.fixture
def kept(tmp_path, monkeypatch):
    monkeypatch.setenv(common.kept.ENV, str(tmp_path / "kept"))
    return tmp_path / "kept" / "packings"


def test_a_kept_packing_is_the_packing_and_counts_its_quench(kept):
    fresh = dem.pack(ROD, n=300, seed=4)
    assert len(list(kept.glob("*.npz"))) == 1 and cache.reused_packing_s(fresh) == 0.0
    again = dem.pack(ROD, n=300, seed=4)
    np.testing.assert_array_equal(again.x, fresh.x)
    np.testing.assert_array_equal(again.r, fresh.r)
    assert again.meta["packing"] == fresh.meta["packing"] and again.meta["seed"] == 4
    assert cache.reused_packing_s(again) == fresh.meta["packing"]["wall_s"] > 0
    assert len(list(kept.glob("*.npz"))) == 1
    np.testing.assert_array_equal(again.with_contacts().bonds, fresh.with_contacts().bonds)


def test_packings_are_told_apart_by_what_they_depend_on(kept):
    """Another seed, count, dispersion, quench option or solid (even one that differs only inside: a hole) is
    another packing."""
    a = dem.pack(ROD, n=300, seed=1)
    holed = dem.Difference(ROD, [dem.Cylinder((0, 0, 2e-3), (0, 0, 1), 0.3e-3, 1e-3)])
    for other in (dict(n=300, seed=2), dict(n=301, seed=1), dict(n=300, seed=1, dispersion=0.2),
                  dict(n=300, seed=1, skin=0.3)):
        b = dem.pack(ROD, **other)
        assert cache.reused_packing_s(b) == 0.0, other
    b = dem.pack(holed, n=300, seed=1)
    assert cache.reused_packing_s(b) == 0.0 and not np.array_equal(a.x, b.x)
    assert len(list(kept.glob("*.npz"))) == 6


def test_nothing_is_kept_outside_a_sweep(tmp_path, monkeypatch):
    monkeypatch.delenv(common.kept.ENV, raising=False)
    a, b = dem.pack(ROD, n=200, seed=1), dem.pack(ROD, n=200, seed=1)
    assert cache.reused_packing_s(a) == cache.reused_packing_s(b) == 0.0
    assert not list(tmp_path.rglob("*.npz"))


def test_an_unreadable_kept_packing_is_made_again(kept):
    fresh = dem.pack(ROD, n=200, seed=3)
    (path,) = kept.glob("*.npz")
    path.write_bytes(b"not an archive")
    again = dem.pack(ROD, n=200, seed=3)
    assert cache.reused_packing_s(again) == 0.0
    np.testing.assert_array_equal(again.x, fresh.x)
    assert cache.reused_packing_s(dem.pack(ROD, n=200, seed=3)) > 0  # written again, whole


def test_a_packing_that_did_not_settle_warns_when_reused_too(kept):
    for _ in range(2):
        with pytest.warns(RuntimeWarning, match="stopped at max_iter = 5"):
            dem.pack(ROD, n=200, seed=1, max_iter=5)


def test_a_sweep_packs_each_size_and_seed_once_for_all_its_models(tmp_path):
    """Two models in one sweep share the packings; the second model's values are those it gets alone (its own
    packings), every one but the stage timings, and its pack stage still counts a quench."""
    from workbench import runner

    both = runner.run_sweep("rod", sizes=[300], seeds=[1, 2], models=["dem-paper", "dem-laguerre"],
                            out=tmp_path / "both", progress=False)
    alone = runner.run_sweep("rod", sizes=[300], seeds=[1, 2], models=["dem-laguerre"], out=tmp_path / "alone",
                             progress=False)
    kept = {p.name for p in (tmp_path / "both" / "cache" / "kept" / "packings").glob("*.npz")}
    own = {p.name for p in (tmp_path / "alone" / "cache" / "kept" / "packings").glob("*.npz")}
    # the two points' packings, the same for both models (and the warm-up's, once per process: workbench.point)
    assert len(own) == 2 and own <= kept and len(kept) <= 3

    def values(df):
        d = df[(df.model == "dem-laguerre") & ~df.quantity.str.startswith("stage_s")]
        return d.sort_values(["seed", "quantity"]).value.to_numpy()

    np.testing.assert_array_equal(values(both), values(alone))
    pack_s = both[(both.model == "dem-laguerre") & (both.quantity == "stage_s@pack")].value
    assert len(pack_s) == 2 and np.all(pack_s > 0.01)
