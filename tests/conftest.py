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


@pytest.fixture
def variant():
    """Mitsuba's llvm_ad_rgb variant, set here (tests are entry points); skip where it is missing."""
    mi = pytest.importorskip("mitsuba")
    if "llvm_ad_rgb" not in mi.variants():
        pytest.skip("Mitsuba variant llvm_ad_rgb not available")
    try:
        mi.set_variant("llvm_ad_rgb")
    except (ImportError, RuntimeError) as exc:      # no working LLVM backend
        pytest.skip(f"llvm_ad_rgb cannot be set: {exc}")
    return "llvm_ad_rgb"


@pytest.fixture(scope="module")
def stack_table_cache(tmp_path_factory):
    """Point $LFSIM_CACHE at a folder private to this pytest session for one module.

    The stack test modules share it, so each TN response table is built once per session and
    ~/.cache/lfsim is never read or written.
    """
    mp = pytest.MonkeyPatch()
    path = tmp_path_factory.getbasetemp() / "lfsim-stack-cache"
    path.mkdir(exist_ok=True)
    mp.setenv("LFSIM_CACHE", str(path))
    yield path
    mp.undo()
