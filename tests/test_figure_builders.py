"""Figure builders on tiny cases: each column holds what its name says (default suite, seconds).

The full figures run for tens of minutes and their quick versions are slow-marked; these run a
builder end to end on a synthetic scene small enough for the default suite and check the rows
against expectations that do not come from the builder: the paper's view-count rule, the head
angle, and which display has more constrained rays and the better score.
"""

import json

import numpy as np
import pytest

from lfsim.evaluation.config import experiment_from_dict
from lfsim.evaluation.figures import RunContext, run_experiment

TINY_FOV = {
    "figure": "fov",
    "title": "tiny Fig. 6(b)",
    "caption": "test",
    "scene": {"source": "synthetic", "depths_cm": [-3.0, 0.0, 2.0], "seed": 1},
    "display": {"crop": [96, 12]},
    "viewer": {"distance_cm": 75.0, "ipd_cm": 6.5},
    "factorize": {"method": "exact", "rank": 2, "iterations": 12, "beta_paper": 0.5, "seed": 0},
    "stack": {"model": "ideal"},
    "sweep": {"fovs_deg": [5.0, 40.0], "views_min": 3, "views_max": 9},
}


@pytest.fixture(scope="module")
def fov_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig6b-tiny")
    exp = experiment_from_dict(TINY_FOV, name="tiny6b")
    run_experiment(exp, RunContext(out=out, progress=False, inline=True))
    return json.loads((out / "tiny6b.json").read_text())["rows"]


def test_fov_builder_columns(fov_rows):
    rows = sorted(fov_rows, key=lambda r: r["fov_deg"])
    assert [r["fov_deg"] for r in rows] == [5.0, 40.0]
    # the paper's rule scaled to 3 → 9 views over 5° → 110°: 40° is a third of the way, 5 views
    assert [r["conventional_views"] for r in rows] == [3, 5]
    assert [r["tracked_head_angle_deg"] for r in rows] == [2.5, 20.0]
    for r in rows:
        # a conventional grid constrains many more rays than two tracked eyes
        assert r["conventional_nz"] > 1.3 * r["tracked_nz"], r
        assert r["rank"] == 2 and r["beta"] == pytest.approx(0.25) and r["beta_paper"] == 0.5
    wide = rows[-1]
    # at 40° five views at rank 2 cannot be reproduced as well as two tracked eyes
    assert wide["tracked_psnr_db"] > wide["conventional_psnr_db"] + 3.0, wide
    assert np.isfinite([r["tracked_psnr_db"] for r in rows]).all()
