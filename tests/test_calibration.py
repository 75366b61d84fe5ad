import numpy as np
import pytest

from lfsim.drive_levels import DriveCalibration


@pytest.mark.parametrize("bits", [6, 8, 10])
def test_gamma_round_trip(bits):
    c = DriveCalibration.gamma(2.2, bit_depth=bits)
    levels = np.arange(2 ** bits)
    # level -> transmittance -> level is the identity
    np.testing.assert_array_equal(c.drive_levels(c.transmittance(levels)), levels)
    t = np.linspace(0, 1, 1001)
    err = np.abs(c.transmittance(c.drive_levels(t)) - t)
    # nearest level: the error is at most half the largest step of the response
    assert err.max() <= 0.5 * np.diff(c.response).max() + 1e-7
    assert c.drive_levels(t).dtype == (np.uint8 if bits <= 8 else np.uint16)


def test_black_level_and_clipping():
    c = DriveCalibration.gamma(2.2, black_level=0.002)
    assert c.response[0] == pytest.approx(0.002)
    assert c.drive_levels([-1.0, 0.0, 0.001])[0] == 0
    assert c.drive_levels([2.0])[0] == 255


def test_non_monotone_response_rejected():
    r = np.linspace(0, 1, 256); r[100] = 0.9
    with pytest.raises(ValueError, match="decreases between levels"):
        DriveCalibration(r, 8, "inverted")


def test_bad_sizes_and_levels():
    with pytest.raises(ValueError, match="expected 2\\^8"):
        DriveCalibration(np.linspace(0, 1, 100), 8)
    c = DriveCalibration.linear(8)
    with pytest.raises(ValueError, match="drive levels"):
        c.transmittance([300])


def test_dict_round_trip():
    c = DriveCalibration.gamma(1.8, bit_depth=8)
    d = DriveCalibration.from_dict(c.to_dict())
    np.testing.assert_array_equal(d.response, c.response)
    with pytest.raises(ValueError, match="missing field"):
        DriveCalibration.from_dict({"bit_depth": 8})


def test_min_level_is_never_undercut_by_hand():
    # 3-bit panel whose levels 0..2 are the (flattened) dark end: usable from level 2 on
    r = np.array([0.05, 0.05, 0.05, 0.2, 0.4, 0.6, 0.8, 1.0])
    cal = DriveCalibration(r, 3, "dark end", min_level=2)
    np.testing.assert_array_equal(cal.drive_levels([0.0, 0.05, 0.1, 0.2, 1.0]), [2, 2, 2, 3, 7])
    assert DriveCalibration(r, 3).drive_levels(0.0) == 0          # without it: the black drive
    assert DriveCalibration.from_dict(cal.to_dict()).min_level == 2
    assert DriveCalibration.from_dict({"response": r.tolist(), "bit_depth": 3}).min_level == 0
    with pytest.raises(ValueError, match="min_level must be an integer in \\[0, 7\\], got 8"):
        DriveCalibration(r, 3, min_level=8)
