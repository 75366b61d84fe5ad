"""Shared fixtures. lfsim is imported first so a working libLLVM is chosen before Dr.Jit loads."""

import lfsim  # noqa: F401  (selects libLLVM)
import numpy as np
import pytest


@pytest.fixture
def small_display():
    """A 64×48 native-pitch window at the centre of the prototype panel."""
    return lfsim.Display.prototype().crop(64, 48)


@pytest.fixture
def two_eyes():
    """Two eyes 6.5 cm apart, 75 cm in front of the display centre, (2, 3) metres."""
    return lfsim.eyes_from_head([0.0, 0.0, 0.75])


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
