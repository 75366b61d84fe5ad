"""``model_ray_gain`` is the stack's white transmission along each ray toward the eye.

The gain comes from the full per-ray simulation of an all-white mask pair; the expectation
comes from the direction-table lookup ``stack_white`` at each pixel's hand-computed ray angles
(no ray sampling, tiles or drive calibration involved).

Only green is compared: there the on-axis calibration's white is the full-drive level that
``stack_white`` looks up. In red and blue the calibrated white is another level, whose
off-axis transmission differs (blue at 30° right: 0.81 simulated vs 0.87 at full drive); that
is the calibration question of issue 11, not a ray-gain error.
"""

import math

import numpy as np
import pytest

import lfsim
from lfsim.stack import Backlight, LCDStack, StackParams, model_ray_gain, stack_white
from lfsim.stack.film import WVFilm

pytestmark = pytest.mark.usefixtures("stack_table_cache")


@pytest.mark.parametrize("head_deg", [0.0, 30.0])
def test_ray_gain_is_white_transmission_toward_the_eye(head_deg):
    # bare cells: the WV film steepens the off-axis white (0.861 at 30°), which magnifies the
    # ray-vs-pixel-centre direction offset of this comparison from 0.24 % to 0.7 %
    stack = LCDStack(levels=24, grid=21, max_angle_deg=60.0, rear_film=WVFilm(enabled=False))
    m = 0.0                      # backlight falloff off: the stack alone
    params = StackParams(stack=stack, backlight=Backlight(nonuniformity=0.0, falloff_exponent=m), tile_px=1)
    disp = lfsim.Display.prototype().crop(16, 8)
    a = math.radians(head_deg)
    eye = np.array([[0.7 * math.sin(a), 0.05, 0.7 * math.cos(a)]])
    gain = model_ray_gain(disp, eye, params=params)                      # (1, 8, 16, 3)
    cols, rows = np.meshgrid(np.arange(16) + 0.5, np.arange(8) + 0.5)
    x, y = disp.to_metres(cols, rows)                                      # pixel centres on z = 0
    th = np.degrees(np.arctan2(eye[0, 0] - x, eye[0, 2]))
    ph = np.degrees(np.arctan2(eye[0, 1] - y, eye[0, 2]))
    expect = stack_white(stack, th, ph, channel=1, falloff_exponent=m)
    np.testing.assert_allclose(gain[0, ..., 1], expect, rtol=5e-3)
    if head_deg:
        assert gain[0, ..., 1].mean() < 0.97         # a TN pair loses white light off axis (0.946)
