"""Sweeps: per-case storage keyed by a hash, atomic writes, resume without recomputation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lfsim import LfsimWarning
from lfsim._files import json_restore
from lfsim._files import json_safe as json_clean
from lfsim.evaluation.sweep import CaseStore, SweepError, case_key, run_sweep


def _square(case):
    """A case function that leaves a marker file per call, so the test can count calls."""
    x, folder = case["x"], Path(case["calls"])
    marker = folder / f"{x}-{len(list(folder.glob(f'{x}-*')))}"
    marker.write_text("called")
    if case["x"] < 0:
        raise ValueError(f"negative x {case['x']}")
    out = {"y": case["x"] ** 2, "nan": float("nan")}
    if case.get("arrays"):
        out["arrays"] = {"img": np.full((2, 3), case["x"], np.float32)}
    return out


def _calls(folder, x=None):
    pat = "*" if x is None else f"{x}-*"
    return len(list(Path(folder).glob(pat)))


def test_case_key_is_stable_and_order_independent():
    a = {"x": 1, "y": [1, 2], "z": {"p": 0.5, "q": "s"}}
    b = {"z": {"q": "s", "p": 0.5}, "y": [1, 2], "x": 1}
    assert case_key(a) == case_key(b)
    assert case_key(a) != case_key({**a, "x": 2})
    assert len(case_key(a)) == 16 and int(case_key(a), 16) >= 0


def test_json_clean_roundtrip_nonfinite():
    obj = {"a": np.float32(1.5), "b": [float("nan"), float("inf"), -float("inf")], "c": np.arange(3)}
    clean = json_clean(obj)
    json.dumps(clean, allow_nan=False)
    back = json_restore(clean)
    assert back["a"] == 1.5 and back["c"] == [0, 1, 2]
    assert math.isnan(back["b"][0]) and back["b"][1] == math.inf and back["b"][2] == -math.inf


@pytest.mark.parametrize("inline", [True, False])
def test_sweep_resume_recomputes_only_missing_case(tmp_path, inline):
    calls = tmp_path / "calls"
    calls.mkdir()
    store = CaseStore(tmp_path / "store")
    cases = [{"x": x, "calls": str(calls), "arrays": x == 2} for x in range(4)]
    res = run_sweep(cases, _square, store=store, progress=False, inline=inline)
    assert [r["y"] for r in res] == [0, 1, 4, 9]
    assert math.isnan(res[0]["nan"])
    np.testing.assert_array_equal(res[2]["arrays"]["img"], np.full((2, 3), 2, np.float32))
    assert _calls(calls) == 4
    files = {p.name: p.read_bytes() for p in store.folder.iterdir()}
    assert not [n for n in files if ".tmp-" in n], "temporary files left behind"

    # Delete one case file; the rerun recomputes that case only and leaves the others untouched.
    store.json_path(case_key(cases[1])).unlink()
    res2 = run_sweep(cases, _square, store=store, progress=False, inline=inline)
    assert [r["y"] for r in res2] == [0, 1, 4, 9]
    assert _calls(calls) == 5 and _calls(calls, 1) == 2
    for name, data in files.items():
        if name != f"{case_key(cases[1])}.json":
            assert (store.folder / name).read_bytes() == data, f"{name} was rewritten"

    # A corrupted (truncated) file counts as missing and is replaced; an unrelated case is added.
    p3 = store.json_path(case_key(cases[3]))
    p3.write_text(p3.read_text()[:20])
    with pytest.warns(LfsimWarning, match=rf"damaged result {p3}.*not JSON"):
        res3 = run_sweep(cases + [{"x": 5, "calls": str(calls), "arrays": False}], _square, store=store,
                         progress=False, inline=inline)
    assert [r["y"] for r in res3] == [0, 1, 4, 9, 25]
    assert _calls(calls, 3) == 2 and _calls(calls, 0) == 1
    json.loads(p3.read_text())


def test_sweep_failure_keeps_other_results(tmp_path):
    calls = tmp_path / "calls"
    calls.mkdir()
    store = CaseStore(tmp_path / "store")
    cases = [{"x": x, "calls": str(calls)} for x in (-1, 3)]
    with pytest.raises(SweepError, match="negative x -1"):
        run_sweep(cases, _square, store=store, progress=False, inline=True)
    assert store.load(cases[1])["y"] == 9
    assert store.load(cases[0]) is None


def test_store_rejects_record_of_other_case(tmp_path):
    store = CaseStore(tmp_path)
    a, b = {"x": 1}, {"x": 2}
    store.save(a, {"y": 1})
    # A file renamed onto another case's key must not be taken as that case's result.
    store.json_path(case_key(a)).rename(store.json_path(case_key(b)))
    with pytest.warns(LfsimWarning, match="record of another case"):
        assert store.load(b) is None
    assert not store.json_path(case_key(b)).exists()
