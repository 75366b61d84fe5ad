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
