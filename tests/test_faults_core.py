"""Fault cases of the core entry points (issue 14): eyes at the front panel are refused at once.

Before, only z > 0 was checked: an eye at the front panel's plane (z = d/2 = 1.65 cm) ran one
factorize iteration for over 900 s while memory grew. Each call below must fail with one line
naming the eye, in well under a second of work.
"""

import subprocess
import sys

import numpy as np
import pytest

import lfsim

AT_FRONT = [[0.0, 0.0, 0.0165]]
MSG = r"eyes\[0\] = \[0\.0, 0\.0, 0\.0165\] m is 0\.00 cm from the front layer; eyes need z >= 3\.30 cm"


@pytest.fixture
def disp():
    return lfsim.Display.prototype().crop(32, 24)


def test_factorize_refuses_an_eye_at_the_front_panel(disp):
    views = np.full((1, 24, 32, 3), 0.5, np.float32)
    with pytest.raises(ValueError, match=MSG):
        lfsim.factorize(views, AT_FRONT, disp, rank=2, beta=0.25, iterations=1)


def test_reconstruct_weights_and_simulate_refuse_it(disp):
    m = np.full((1, 24, 32, 3), 0.5, np.float32)
    with pytest.raises(ValueError, match=MSG):
        lfsim.reconstruct((m, m), AT_FRONT, disp)
    with pytest.raises(ValueError, match=MSG):
        lfsim.tracked_weights(AT_FRONT, disp)
    with pytest.raises(ValueError, match=MSG):
        lfsim.simulate((m, m), AT_FRONT, disp, model="ideal")


def test_cli_render_refuses_it_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "lfsim", "render", "plane", "--eye-cm", "0,0,1.65", "--crop", "32,24",
                        "--out", str(tmp_path / "v.exr")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "from the front layer; eyes need z >= 3.30 cm" in r.stderr
    assert not (tmp_path / "v.exr").exists()


def test_cli_render_out_checked_before_rendering(tmp_path):
    (tmp_path / "folder.exr").mkdir()
    r = subprocess.run([sys.executable, "-m", "lfsim", "render", "plane", "--eye-cm", "0,0,75", "--crop", "32,24",
                        "--out", str(tmp_path / "folder.exr")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "--out" in r.stderr and "is a folder" in r.stderr
    from lfsim.render import resolve_scene

    scene = resolve_scene("plane")
    before = scene.read_bytes()
    r = subprocess.run([sys.executable, "-m", "lfsim", "render", "plane", "--eye-cm", "0,0,75", "--crop", "32,24",
                        "--out", str(scene)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "refusing to overwrite an input" in r.stderr, r.stderr
    assert scene.read_bytes() == before
