"""The factorization core: operator, updates, agreement with the float64 reference, analytic cases."""

import numpy as np
import pytest

import lfsim
from lfsim.factorization import (DEFAULT_OPTIONS, METHODS, CoreOptions, FactorizeResult, factorize,
                                 reconstruct)
from lfsim.factorization._common import INIT_RANGE, prepare, random_init
from lfsim.factorization.exact import ExactCore
from lfsim.factorization.reference import ReferenceOperator, reference_factorize
from lfsim.synthetic import TexturedPlane, raycast_planes, planes_views
from tolerances import tol


@pytest.fixture
def views2(small_display, two_eyes):
    return planes_views(two_eyes, small_display, seed=3)


def _off_centre_eyes():
    # eyes off-axis and at different distances: non-trivial shifts on both axes
    return np.array([[-0.05, 0.02, 0.6], [0.04, -0.03, 0.8], [0.0, 0.05, 0.5]])


# --------------------------------------------------------------------------- operator
@pytest.mark.parametrize("layer", ["F", "G"])
def test_adjoint_identity_core(small_display, rng, layer):
    """<A x, y> = <x, Aᵀ y> for the Dr.Jit gather adjoint (float32 precision)."""
    eyes = _off_centre_eyes()
    H, W = small_display.shape
    prob = prepare(np.ones((3, H, W, 3), np.float32), eyes, small_display, rank=3, beta=1.0, iterations=0)
    core = ExactCore(prob)
    x = rng.uniform(0, 1, (3, H, W, 3)).astype(np.float32)
    other = rng.uniform(0, 1, (3, H, W, 3)).astype(np.float32)
    y = rng.uniform(-1, 1, (3, H, W, 3)).astype(np.float32)
    Ax = core.forward(x, other) if layer == "F" else core.forward(other, x)
    Aty = core.adjoint(layer, y, other)
    lhs = np.sum(Ax.astype(np.float64) * y)
    rhs = np.sum(x.astype(np.float64) * Aty)
    assert abs(lhs - rhs) <= 1e-5 * np.sum(np.abs(Ax) * np.abs(y))


@pytest.mark.parametrize("layer", ["front", "rear"])
def test_adjoint_identity_reference(small_display, rng, layer):
    """The float64 sparse reference satisfies the adjoint identity to rounding."""
    eyes = _off_centre_eyes()
    H, W = small_display.shape
    op = ReferenceOperator(eyes, small_display)
    x = rng.uniform(0, 1, (2, H, W, 3))
    other = rng.uniform(0, 1, (2, H, W, 3))
    y = rng.uniform(-1, 1, (3, H, W, 3))
    lhs = np.sum(op.linear(layer, x, other) * y)
    rhs = np.sum(x * op.adjoint(layer, y, other))
    assert lhs == pytest.approx(rhs, rel=tol.exact64)


def test_core_operator_matches_reference(small_display, rng):
    eyes = _off_centre_eyes()
    H, W = small_display.shape
    prob = prepare(np.ones((3, H, W, 3), np.float32), eyes, small_display, rank=2, beta=1.0, iterations=0)
    core = ExactCore(prob)
    op = ReferenceOperator(eyes, small_display)
    F = rng.uniform(0, 1, (2, H, W, 3)).astype(np.float32)
    G = rng.uniform(0, 1, (2, H, W, 3)).astype(np.float32)
    y = rng.uniform(0, 1, (3, H, W, 3)).astype(np.float32)
    np.testing.assert_allclose(core.forward(F, G), op.forward(F, G), rtol=tol.f32_rel, atol=tol.f32_abs)
    np.testing.assert_allclose(core.adjoint("G", y, F), op.adjoint("rear", y, F), rtol=tol.f32_rel, atol=tol.f32_abs)
    # reconstruct() runs the core's forward operator on its own (no targets, no inverse tables)
    np.testing.assert_allclose(reconstruct((F, G), eyes, small_display), op.forward(F, G), rtol=tol.f32_rel, atol=tol.f32_abs)


def test_reconstruct_in_view_groups_matches_reference(small_display, rng):
    """Many views are reconstructed in groups (bounded memory, option ``reconstruct_rays``);
    groups of 1, 2 and all agree with the reference, including a last group shorter than the
    others, and out-of-window rays are 0."""
    eyes = np.concatenate([_off_centre_eyes(), lfsim.eyes_from_head([0.2, -0.05, 0.6]),
                           [[-0.9, 0.0, 0.3]]])                        # 6 eyes, the last far off-axis
    H, W = small_display.shape
    F = rng.uniform(0, 1, (3, H, W, 3)).astype(np.float32)
    G = rng.uniform(0, 1, (3, H, W, 3)).astype(np.float32)
    ref = ReferenceOperator(eyes, small_display).forward(F, G)
    assert (ref[-1] == 0).any()                                       # some rays miss the window
    for group in (1, 2, 4, 6):
        got = reconstruct((F, G), eyes, small_display, reconstruct_rays=group * H * W)
        assert got.shape == (6, H, W, 3) and got.dtype == np.float32
        np.testing.assert_allclose(got, ref, rtol=tol.f32_rel, atol=tol.f32_abs)


def test_adjoint_gather_tap_counts(small_display):
    """Front texels receive from 2-3 view pixels per axis, rear from 1-2 (a_F < 1 < a_G)."""
    from lfsim.raymap import build_tables

    t = build_tables(lfsim.eyes_from_head([0, 0, 0.75]), small_display)
    assert t.inv["xF"][0].shape[2] == 3 and t.inv["yF"][0].shape[2] == 3
    assert t.inv["xG"][0].shape[2] == 2 and t.inv["yG"][0].shape[2] == 2


# --------------------------------------------------------------------------- updates
@pytest.mark.parametrize("clamp", [True, False])
def test_agrees_with_reference(small_display, two_eyes, views2, clamp):
    """Per-iteration energy and final masks agree with the float64 scipy reference."""
    K = 8
    res = factorize(views2, two_eyes, small_display, rank=3, beta=0.4, iterations=K, clamp=clamp, seed=5)
    prob = prepare(views2, two_eyes, small_display, rank=3, beta=0.4, iterations=K, clamp=clamp, seed=5)
    F, G, hist, e0 = reference_factorize(views2, two_eyes, small_display, front=prob.front0, rear=prob.rear0,
                                         beta=0.4, iterations=K, clamp=clamp)
    assert res.initial_energy == pytest.approx(e0, rel=2e-6)
    for a, b in zip(res.history, hist, strict=True):
        assert a["iteration"] == b["iteration"]
        assert a["energy"] == pytest.approx(b["energy"], rel=tol.iter32_energy_rel)
    front, rear = (res.masks.front, res.masks.rear) if clamp else res.unclamped
    np.testing.assert_allclose(front, F, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)
    np.testing.assert_allclose(rear, G, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)


@pytest.mark.parametrize("rank", [1, 5])
def test_close_eye_and_odd_rank_agree_with_reference(rank):
    """An eye 8 cm from the panel (a_F = 0.79: up to 3 taps/axis, big shifts) and T = 1 / 5
    (packets padded 3 → 4 and 15 → 16 values)."""
    d = lfsim.Display.prototype().crop(36, 28)
    eyes = np.array([[0.003, -0.002, 0.08], [0.0, 0.0, 0.75]])
    views = planes_views(eyes, d, seed=2)
    res = factorize(views, eyes, d, rank=rank, beta=0.4, iterations=3, seed=1)
    prob = prepare(views, eyes, d, rank=rank, beta=0.4, iterations=3, seed=1)
    F, G, hist, _ = reference_factorize(views, eyes, d, front=prob.front0, rear=prob.rear0, beta=0.4,
                                        iterations=3)
    for a, b in zip(res.history, hist, strict=True):
        assert a["energy"] == pytest.approx(b["energy"], rel=tol.iter32_energy_rel)
    np.testing.assert_allclose(res.masks.front, F, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)
    np.testing.assert_allclose(res.masks.rear, G, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)


def test_many_views_recorded_loop_agrees_with_reference():
    """More views than are unrolled (option ``unroll_views``): the symbolic view loop gives the
    same result."""
    d = lfsim.Display.prototype().crop(40, 24)
    eyes = lfsim.conventional_eyes(20.0, DEFAULT_OPTIONS.unroll_views + 2, 0.75)
    views = planes_views(eyes, d, seed=6)
    res = factorize(views, eyes, d, rank=2, beta=0.3, iterations=4, seed=3)
    prob = prepare(views, eyes, d, rank=2, beta=0.3, iterations=4, seed=3)
    F, G, hist, _ = reference_factorize(views, eyes, d, front=prob.front0, rear=prob.rear0, beta=0.3,
                                        iterations=4)
    for a, b in zip(res.history, hist, strict=True):
        assert a["energy"] == pytest.approx(b["energy"], rel=tol.iter32_energy_rel)
    np.testing.assert_allclose(res.masks.rear, G, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)
    sh = factorize(views, eyes, d, rank=2, beta=0.3, iterations=3, seed=3, method="paper-shader")
    assert sh.history[-1]["energy"] < sh.initial_energy


def test_zero_iterations_returns_init(small_display, two_eyes, views2):
    res = factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=0, seed=4)
    f0, r0 = random_init(2, small_display.shape, 4)
    np.testing.assert_array_equal(res.masks.front, f0)
    assert res.history == [] and res.energy == res.initial_energy > 0


def test_agrees_with_reference_per_ray_beta_and_gain(small_display, two_eyes, views2, rng):
    H, W = small_display.shape
    beta = rng.uniform(0.2, 0.5, (2, H, W))
    gain = rng.uniform(0.6, 1.0, (2, H, W, 3))
    res = factorize(views2, two_eyes, small_display, rank=2, beta=beta, ray_gain=gain, iterations=5, seed=2)
    prob = prepare(views2, two_eyes, small_display, rank=2, beta=beta, iterations=5, seed=2)
    F, G, hist, _ = reference_factorize(views2, two_eyes, small_display, front=prob.front0, rear=prob.rear0,
                                        beta=beta.astype(np.float32), ray_gain=gain.astype(np.float32),
                                        iterations=5)
    for a, b in zip(res.history, hist, strict=True):
        assert a["energy"] == pytest.approx(b["energy"], rel=tol.iter32_energy_rel)
    np.testing.assert_allclose(res.masks.front, F, atol=tol.iter32_mask_abs, rtol=tol.iter32_mask_rel)


def test_energy_non_increasing_without_clamp(small_display, views2):
    eyes = _off_centre_eyes()[:2]
    views = planes_views(eyes, small_display, seed=4)
    res = factorize(views, eyes, small_display, rank=3, beta=0.8, iterations=25, clamp=False)
    e = np.array([res.initial_energy] + [h["energy"] for h in res.history])
    assert np.all(np.diff(e) <= 1e-6 * e[:-1])
    assert e[-1] < 0.2 * e[0]


def test_masks_in_unit_range_and_history(small_display, two_eyes, views2):
    res = factorize(views2, two_eyes, small_display, rank=2, beta=0.9, iterations=6)
    assert isinstance(res, FactorizeResult)
    for X in (res.masks.front, res.masks.rear):
        assert X.dtype == np.float32 and X.shape == (2, 48, 64, 3)
        assert X.min() >= 0.0 and X.max() <= 1.0
    assert res.masks.front.max() == 1.0              # β = 0.9 needs bright masks: the clamp is active
    assert [h["iteration"] for h in res.history] == list(range(1, 7))
    assert all(h["seconds"] > 0 and np.isfinite(h["psnr_db"]) for h in res.history)
    assert res.masks.method == "exact" and res.masks.iterations == 6 and res.masks.beta == 0.9
    # the history PSNR is the PSNR of reconstruct() over the constrained rays
    R = reconstruct(res.masks, two_eyes)
    w = lfsim.tracked_weights(two_eyes, small_display)
    assert res.history[-1]["psnr_db"] == pytest.approx(lfsim.psnr(R, views2, beta=0.9, weights=w), abs=tol.db_f32)


def test_deterministic_for_seed(small_display, two_eyes, views2):
    a = factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=3, seed=11)
    b = factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=3, seed=11)
    c = factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=3, seed=12)
    np.testing.assert_array_equal(a.masks.front, b.masks.front)
    np.testing.assert_array_equal(a.masks.rear, b.masks.rear)
    assert not np.array_equal(a.masks.front, c.masks.front)


@pytest.mark.parametrize("flag", ["freeze", "branch_extra", "fused_energy"])
def test_core_variants_identical(small_display, two_eyes, views2, flag):
    """The performance switches (frozen step, branch around rare taps, fused energy) change
    nothing but speed: same masks bit for bit, same energies to float64-sum rounding."""
    prob = prepare(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=4, seed=9)
    out = {}
    for value in (True, False):
        core = ExactCore(prob, **{flag: value})
        assert getattr(core.options, flag) is value
        core.upload_layers(prob.front0, prob.rear0)
        e0, hist = core.iterate(4)
        out[value] = (core.download_layers(), [h["energy"] for h in hist])
    np.testing.assert_array_equal(out[True][0][0], out[False][0][0])
    np.testing.assert_array_equal(out[True][0][1], out[False][0][1])
    np.testing.assert_allclose(out[True][1], out[False][1], rtol=1e-6)


def test_rear_view_loop_bit_identical_to_unrolled():
    """The rear texel pass's recorded view loop (N > ``unroll_views_rear``) and the unrolled one
    give the same masks bit for bit (same views, same order, same operations)."""
    d = lfsim.Display.prototype().crop(36, 24)
    eyes = lfsim.conventional_eyes(15.0, 6, 0.75)
    views = planes_views(eyes, d, seed=4)
    prob = prepare(views, eyes, d, rank=2, beta=0.3, iterations=3, seed=1)
    out = []
    for unroll in (8, 2):
        core = ExactCore(prob, unroll_views_rear=unroll)
        core.upload_layers(prob.front0, prob.rear0)
        _, hist = core.iterate(3)
        out.append((core.download_layers(), [h["energy"] for h in hist]))
    np.testing.assert_array_equal(out[0][0][0], out[1][0][0])
    np.testing.assert_array_equal(out[0][0][1], out[1][0][1])
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=tol.exact64)


def test_energy_reduction_modes_agree(small_display, two_eyes, views2):
    """The energy sum fused into the ray pass, per view row (default) or into one slot: same
    masks bit for bit, energies equal to float64 summation-order rounding."""
    prob = prepare(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=3, seed=2)
    out = {}
    for mode in ("rows", "local"):
        core = ExactCore(prob, energy_reduce=mode)
        core.upload_layers(prob.front0, prob.rear0)
        e0, hist = core.iterate(3)
        out[mode] = (core.download_layers(), [e0] + [h["energy"] for h in hist], [h["psnr_db"] for h in hist])
    np.testing.assert_array_equal(out["rows"][0][0], out["local"][0][0])
    np.testing.assert_array_equal(out["rows"][0][1], out["local"][0][1])
    np.testing.assert_allclose(out["rows"][1], out["local"][1], rtol=tol.exact64)
    np.testing.assert_allclose(out["rows"][2], out["local"][2], rtol=tol.exact64)


def test_random_init_distribution():
    f, g = random_init(3, (40, 50), seed=0)
    lo, hi = INIT_RANGE
    for x in (f, g):
        assert x.dtype == np.float32 and lo <= x.min() and x.max() < hi
        assert x.mean() == pytest.approx((lo + hi) / 2, abs=0.01)
    assert not np.array_equal(f, g)


def test_warm_start_continues(small_display, two_eyes, views2):
    first = factorize(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=10)
    warm = factorize(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=5, init=first.masks)
    assert warm.initial_energy == pytest.approx(first.energy, rel=1e-4)
    assert warm.history[-1]["energy"] < first.energy
    # the pair form works too
    pair = factorize(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=5,
                     init=(first.masks.front, first.masks.rear))
    np.testing.assert_array_equal(pair.masks.front, warm.masks.front)


def test_flat_image_on_front_plane_rank1(small_display):
    """An image lying on the front layer's plane is exactly F = image, G = 1: > 45 dB at rank 1."""
    H, W = small_display.shape
    eyes = np.array([[-0.0325, 0.0, 0.75], [0.0325, 0.0, 0.75], [0.1, 0.05, 0.6]])
    img = np.random.default_rng(7).uniform(0.1, 0.9, (H, W, 3))
    plane = TexturedPlane(z_m=small_display.front_z, center_m=small_display.center_m, size_m=(np.inf, np.inf),
                          texture=img, texel_m=small_display.pitch_m)
    views = raycast_planes([plane], eyes, small_display)             # independent bilinear ray cast
    beta = 0.9
    res = factorize(views, eyes, small_display, rank=1, beta=beta, iterations=200)
    R = reconstruct(res.masks, eyes)
    w = lfsim.tracked_weights(eyes, small_display)
    assert lfsim.psnr(R, views, beta=beta, weights=w) > 45.0
    # and the analytic solution itself is exact under lfsim's operator
    exact = reconstruct((beta * img[None].astype(np.float32), np.ones((1, H, W, 3), np.float32)), eyes,
                        small_display)
    assert lfsim.psnr(exact, views, beta=beta, weights=w) > 80.0


def test_flat_image_on_reference_plane_is_not_rank1(small_display):
    """The contrast case of the test above (issue 2): the same image on the reference plane z = 0
    seen by several eyes is not a product F·G, so rank 1 stays well below 45 dB."""
    H, W = small_display.shape
    eyes = np.array([[-0.0325, 0.0, 0.75], [0.0325, 0.0, 0.75], [0.1, 0.05, 0.6]])
    img = np.random.default_rng(7).uniform(0.1, 0.9, (H, W, 3))
    plane = TexturedPlane(z_m=0.0, center_m=small_display.center_m, size_m=(np.inf, np.inf),
                          texture=img, texel_m=small_display.pitch_m)
    views = raycast_planes([plane], eyes, small_display)
    res = factorize(views, eyes, small_display, rank=1, beta=0.9, iterations=200)
    w = lfsim.tracked_weights(eyes, small_display)
    assert lfsim.psnr(reconstruct(res.masks, eyes), views, beta=0.9, weights=w) < 35.0


# --------------------------------------------------------------------------- methods
def test_paper_shader_runs_and_differs(small_display, two_eyes, views2):
    ex = factorize(views2, two_eyes, small_display, rank=3, beta=0.25, iterations=15, seed=1)
    sh = factorize(views2, two_eyes, small_display, rank=3, beta=0.25, iterations=15, seed=1,
                   method="paper-shader")
    assert sh.masks.method == "paper-shader"
    assert sh.masks.front.min() >= 0 and sh.masks.front.max() <= 1
    # it optimises the same objective: energy falls a lot, but not along the exact path
    assert sh.history[-1]["energy"] < 0.1 * sh.initial_energy
    assert sh.initial_energy == pytest.approx(ex.initial_energy, rel=1e-6)
    diff = np.abs(sh.masks.front - ex.masks.front).mean()
    assert diff > 1e-3
    rel = abs(sh.history[-1]["energy"] - ex.history[-1]["energy"]) / ex.history[-1]["energy"]
    assert rel > 1e-3


def test_lfsim_factorize_is_the_function_after_subpackage_import(small_display, two_eyes, views2):
    """`lfsim.factorize` is the function, also after the subpackage was imported."""
    import lfsim.factorization  # noqa: F401

    assert lfsim.factorize is factorize
    a = lfsim.factorize(views2, two_eyes, small_display, rank=1, beta=0.5, iterations=2)
    b = factorize(views2, two_eyes, small_display, rank=1, beta=0.5, iterations=2)
    np.testing.assert_array_equal(a.masks.front, b.masks.front)


def test_methods_registry():
    assert set(METHODS) >= {"exact", "paper-shader"}
    with pytest.raises(ValueError, match=r"valid methods: (.*, )?exact, (.*, )?paper-shader"):
        factorize(np.zeros((1, 4, 4, 3)), [[0, 0, 0.7]], lfsim.Display.prototype().crop(4, 4), rank=1,
                  beta=1, iterations=1, method="nope")


def test_weights_subset(small_display, two_eyes, views2):
    """A user W that drops view 1 leaves view 1 unconstrained (energy counts only view 0)."""
    H, W = small_display.shape
    mask = np.zeros((2, H, W), bool)
    mask[0] = True
    res = factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=4, weights=mask)
    R = reconstruct(res.masks, two_eyes)
    geo = lfsim.tracked_weights(two_eyes, small_display).masks
    e = 0.5 * np.sum(((0.5 * views2 - R) ** 2)[0][geo[0]])
    assert res.energy == pytest.approx(e, rel=1e-4)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("case, match", [
    ("behind", "behind the display"),
    ("count", "2 views but 1 eye"),
    ("nan", "non-finite"),
    ("negative", "non-negative"),
    ("shape", "views are 32x48 but the display window is 64x48"),
    ("channels", r"shape \(N, H, W, 3\)"),
    ("rank", "rank must be an integer >= 1"),
    ("beta", "beta must be positive"),
    ("init", "init front masks must have shape"),
    ("gain", "ray_gain must be"),
])
def test_bad_input(small_display, two_eyes, views2, case, match):
    kw = dict(rank=2, beta=0.5, iterations=1)
    views, eyes = views2.copy(), two_eyes.copy()
    if case == "behind":
        eyes[1, 2] = -0.1
    elif case == "count":
        eyes = eyes[:1]
    elif case == "nan":
        views[0, 3, 4, 1] = np.nan
    elif case == "negative":
        views[1, 0, 0, 0] = -0.5
    elif case == "shape":
        views = views[:, :, :32]
    elif case == "channels":
        views = views[..., :2]
    elif case == "rank":
        kw["rank"] = 0
    elif case == "beta":
        kw["beta"] = -1.0
    elif case == "init":
        kw["init"] = (np.ones((3, 48, 64, 3)), np.ones((2, 48, 64, 3)))
    elif case == "gain":
        kw["ray_gain"] = -np.ones(3)
    with pytest.raises(ValueError, match=match):
        factorize(views, eyes, small_display, **kw)


def test_bad_backend(small_display, two_eyes, views2):
    with pytest.raises(ValueError, match="unknown backend"):
        factorize(views2, two_eyes, small_display, rank=1, beta=0.5, iterations=1, backend="metal")


# --------------------------------------------------------------------------- CUDA
@pytest.mark.gpu
def test_cuda_matches_llvm(small_display, two_eyes, views2):
    import drjit as dr

    if not dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("no CUDA device")
    for method in ("exact", "paper-shader"):
        a = factorize(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=5, method=method)
        b = factorize(views2, two_eyes, small_display, rank=3, beta=0.5, iterations=5, method=method,
                      backend="cuda")
        np.testing.assert_allclose(b.masks.front, a.masks.front, atol=1e-4)
        assert b.energy == pytest.approx(a.energy, rel=1e-4)


# --------------------------------------------------------------------------- paper shader vs numpy
def _shader_glsl_numpy(views, eyes, display, F, G, beta, iterations):
    """Literal numpy transcription of the appendix GLSL shader, in the shader's own units.

    The shader's pixel grid has gl_FragCoord's lower-left origin, so its y index runs up (lfsim
    row r is index H − 1 − r); positions are in cm, the eye relative to the window centre
    (``NMFSize/2``), ``hbarrierSep`` is read as ``halfLayerSpacing``; ``texture(T, (m + 0.5) /
    NMFSize)`` with linear filtering is bilinear interpolation at texel index position m
    (scipy.ndimage ``map_coordinates(order=1)``). Rays with a tap outside the window are dropped
    as lfsim documents; everything else is the shader's arithmetic, gain/ungain included.
    """
    from scipy.ndimage import map_coordinates

    T = F.shape[0]
    H, W = display.shape
    flip = lambda a: np.ascontiguousarray(a[:, ::-1])          # noqa: E731  rows ↔ shader y index
    F, G, src_img = flip(F.astype(np.float64)), flip(G.astype(np.float64)), flip(np.asarray(views, np.float64))
    gainMul = T * beta
    gain = lambda c: c * gainMul                                # noqa: E731
    ungain = lambda c: c / gainMul                              # noqa: E731
    halfLayerSpacing = display.spacing_m * 100 / 2               # cm
    hbarrierSep = halfLayerSpacing
    pixelPitch = display.pitch_m * 100
    NMF = np.array([W, H], dtype=np.float64)
    Py, Px = np.mgrid[0:H, 0:W].astype(np.float64)              # integer fragment index (y up)
    epos = [np.array([(e[0] - display.center_m[0]) * 100, (e[1] - display.center_m[1]) * 100, e[2] * 100])
            for e in eyes]

    def off(p, e):                                               # p − NMFSize/2 − epos.xy/pixelPitch
        return p[0] - NMF[0] / 2 - e[0] / pixelPitch, p[1] - NMF[1] / 2 - e[1] / pixelPitch

    def mapView2LayerF(p, e):
        ox, oy = off(p, e)
        return p[0] - halfLayerSpacing * ox / e[2], p[1] - halfLayerSpacing * oy / e[2]

    def mapView2LayerG(p, e):
        ox, oy = off(p, e)
        return p[0] + halfLayerSpacing * ox / e[2], p[1] + halfLayerSpacing * oy / e[2]

    def mapLayerF2View(p, e):
        ox, oy = off(p, e)
        return p[0] + halfLayerSpacing * ox / (e[2] - hbarrierSep), p[1] + halfLayerSpacing * oy / (e[2] - hbarrierSep)

    def mapLayerG2LayerF(p, e):                                  # called with a front position: → rear
        ox, oy = off(p, e)
        d = e[2] - hbarrierSep
        return p[0] + 2 * halfLayerSpacing * ox / d, p[1] + 2 * halfLayerSpacing * oy / d

    def mapLayerG2View(p, e):
        ox, oy = off(p, e)
        return p[0] - halfLayerSpacing * ox / (e[2] + hbarrierSep), p[1] - halfLayerSpacing * oy / (e[2] + hbarrierSep)

    def mapLayerF2LayerG(p, e):                                  # called with a rear position: → front
        ox, oy = off(p, e)
        d = e[2] + hbarrierSep
        return p[0] - 2 * halfLayerSpacing * ox / d, p[1] - 2 * halfLayerSpacing * oy / d

    def texture(img, m):                                         # img (H, W) at index position m = (x, y)
        return map_coordinates(img, [m[1], m[0]], order=1, mode="nearest", prefilter=False)

    def inside(m):
        return (m[0] >= 0) & (m[0] <= W - 1) & (m[1] >= 0) & (m[1] <= H - 1)

    pos = (Px, Py)
    masks = [inside(mapView2LayerF(pos, e)) & inside(mapView2LayerG(pos, e)) for e in epos]

    def update_F_Times_G():
        rec = []
        for i, e in enumerate(epos):
            fpos, gpos = mapView2LayerF(pos, e), mapView2LayerG(pos, e)
            col = np.zeros((H, W, 3))
            for j in range(T):
                for c in range(3):
                    col[..., c] += texture(F[j, ..., c], fpos) * texture(G[j, ..., c], gpos)
            rec.append(ungain(col) * masks[i][..., None])
        return rec

    def update_layer(prev, other, to_view, to_other):
        rec = update_F_Times_G()
        out = np.empty_like(prev)
        for r in range(T):
            s = np.zeros((H, W, 3))
            t = np.zeros((H, W, 3))
            for i, e in enumerate(epos):
                ppos1, ppos2 = to_other(pos, e), to_view(pos, e)
                valid = inside(ppos1) & inside(ppos2)
                for c in range(3):
                    col = texture(other[r, ..., c], ppos1) * valid
                    s[..., c] += col * gain(texture(src_img[i, ..., c] * masks[i], ppos2))
                    t[..., c] += col * gain(texture(rec[i][..., c], ppos2))
            with np.errstate(invalid="ignore", divide="ignore"):
                out[r] = np.minimum(1.0, np.where(t > 0, prev[r] * s / t, prev[r]))
        return out

    for _ in range(iterations):
        F = update_layer(F, G, mapLayerF2View, mapLayerG2LayerF)       # update_Layer_F
        G = update_layer(G, F, mapLayerG2View, mapLayerF2LayerG)       # update_Layer_G
    return flip(F), flip(G)


def test_paper_shader_matches_literal_glsl_transcription(rng):
    """An off-centre crop and off-axis eyes at different distances, so that every offset of
    the shader (pixel index vs centre, y index up, window centre) matters."""
    d = lfsim.Display.prototype().crop(40, 30, offset=(300, 200))
    eyes = np.array([[-0.04, 0.01, 0.6], [0.05, -0.02, 0.7]])
    views = planes_views(eyes, d, seed=8)
    F0 = rng.uniform(0.2, 1, (2, 30, 40, 3)).astype(np.float32)
    G0 = rng.uniform(0.2, 1, (2, 30, 40, 3)).astype(np.float32)
    res = factorize(views, eyes, d, rank=2, beta=0.3, iterations=2, method="paper-shader", init=(F0, G0))
    F, G = _shader_glsl_numpy(views, eyes, d, F0, G0, 0.3, 2)
    np.testing.assert_allclose(res.masks.front, F, atol=1e-4, rtol=1e-4)
    np.testing.assert_allclose(res.masks.rear, G, atol=1e-4, rtol=1e-4)


def test_shader_inverse_maps_are_exact_inverses():
    """With hbarrierSep = halfLayerSpacing the shader's mapLayer*2View undo mapView2Layer*
    (the reading lfsim implements), and mapLayerG2LayerF / mapLayerF2LayerG connect the layers
    along the same ray; a different hbarrierSep would not."""
    hs, ez, c = 1.65, 75.0, 12.3                     # cm, cm, eye offset (pixel units incl. centre)
    p = np.linspace(-500, 500, 11)
    fwd_F = p - hs * (p - c) / ez
    fwd_G = p + hs * (p - c) / ez
    for hb, exact in ((hs, True), (0.0, False)):
        back_F = fwd_F + hs * (fwd_F - c) / (ez - hb)
        back_G = fwd_G - hs * (fwd_G - c) / (ez + hb)
        F2G = fwd_F + 2 * hs * (fwd_F - c) / (ez - hb)
        G2F = fwd_G - 2 * hs * (fwd_G - c) / (ez + hb)
        ok = [np.allclose(back_F, p, atol=tol.float64), np.allclose(back_G, p, atol=tol.float64),
              np.allclose(F2G, fwd_G, atol=tol.float64), np.allclose(G2F, fwd_F, atol=tol.float64)]
        assert all(ok) if exact else not any(ok)


def test_compare_methods_measures_the_shader_difference(small_display, two_eyes, views2):
    """`compare_methods` runs both methods from the same init and reports each one's energy and
    the PSNR of its masks seen through the scipy reference operator (not through reconstruct(),
    the call compare_methods makes: reconstruct() × 1.01 passed that); a method compared with
    itself differs by exactly nothing."""
    from lfsim.factorization import compare_methods
    from lfsim.factorization.reference import reconstruct_reference

    out = compare_methods(views2, two_eyes, small_display, rank=3, beta=0.25, iterations=12, seed=1)
    assert out["baseline"] == "exact" and set(out["methods"]) == {"exact", "paper-shader"}
    for m in ("exact", "paper-shader"):
        res = factorize(views2, two_eyes, small_display, rank=3, beta=0.25, iterations=12, seed=1, method=m)
        R = reconstruct_reference(res.masks.front, res.masks.rear, two_eyes, small_display)
        p = lfsim.psnr(R, views2, beta=0.25, weights=lfsim.tracked_weights(two_eyes, small_display))
        assert out["methods"][m]["psnr_db"] == pytest.approx(p, abs=tol.db_f32)
        assert out["methods"][m]["energy"] == pytest.approx(res.energy, rel=tol.float64)
        assert len(out["methods"][m]["psnr_per_view_db"]) == 2
    assert out["methods"]["exact"]["initial_energy"] == pytest.approx(out["methods"]["paper-shader"]["initial_energy"])
    vs = out["vs_baseline"]["paper-shader"]
    assert vs["psnr_db_delta"] == pytest.approx(out["methods"]["paper-shader"]["psnr_db"] - out["methods"]["exact"]["psnr_db"])
    assert vs["mean_abs_mask_difference"] > 1e-3 and abs(vs["energy_ratio"] - 1) > 1e-3
    same = compare_methods(views2, two_eyes, small_display, rank=2, beta=0.25, iterations=3, methods=("exact", "exact"))
    assert same["vs_baseline"]["exact"] == {"psnr_db_delta": 0.0, "energy_ratio": 1.0, "mean_abs_mask_difference": 0.0}
    with pytest.raises(ValueError, match="unknown factorization method 'nope'"):
        compare_methods(views2, two_eyes, small_display, rank=1, beta=0.5, iterations=1, methods=("exact", "nope"))


# --------------------------------------------------------------------------- options
def test_option_defaults_are_the_documented_ones():
    """The defaults (one place: ``CoreOptions``) are those of docs/factorization.md's table."""
    assert CoreOptions() == DEFAULT_OPTIONS
    assert (DEFAULT_OPTIONS.freeze, DEFAULT_OPTIONS.branch_extra, DEFAULT_OPTIONS.fused_energy) == (True, True, True)
    assert DEFAULT_OPTIONS.energy_reduce == "rows"
    assert (DEFAULT_OPTIONS.unroll_views, DEFAULT_OPTIONS.unroll_views_rear) == (8, 4)
    assert DEFAULT_OPTIONS.reconstruct_rays == 2 ** 23
    with pytest.raises(Exception):
        DEFAULT_OPTIONS.freeze = False                     # frozen: nobody changes the defaults
    # the docs' options table lists every option with this default
    import dataclasses
    import pathlib
    import re

    doc = (pathlib.Path(__file__).parents[1] / "docs" / "factorization.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| `([^`]+)` \|", doc, flags=re.M))
    for f in dataclasses.fields(CoreOptions):
        v = getattr(DEFAULT_OPTIONS, f.name)
        want = f'"{v}"' if isinstance(v, str) else "2²³" if v is not True and v == 2 ** 23 else str(v)
        assert rows.get(f.name) == want, (f.name, rows.get(f.name), want)
    assert len(rows) == len(dataclasses.fields(CoreOptions))


@pytest.mark.parametrize("kw, words", [
    ({"energy_reduce": "fast"}, ["energy_reduce", "'rows', 'local'", "'fast'"]),
    ({"unroll_views": -1}, ["unroll_views", ">= 0", "-1"]),
    ({"unroll_views_rear": 2.5}, ["unroll_views_rear", ">= 0", "2.5"]),
    ({"reconstruct_rays": 0}, ["reconstruct_rays", ">= 1", "0"]),
    ({"freeze": 1}, ["freeze", "True or False", "1"]),
])
def test_bad_option_values_are_one_line_errors(kw, words):
    with pytest.raises(ValueError) as e:
        CoreOptions(**kw)
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_unknown_option_name_is_refused(small_display, two_eyes, views2):
    prob = prepare(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=1, seed=0)
    with pytest.raises(TypeError, match="use_freeze.*valid options: .*freeze"):
        ExactCore(prob, use_freeze=False)
    with pytest.raises(TypeError, match="options must be a CoreOptions"):
        factorize(views2, two_eyes, small_display, rank=2, beta=0.5, iterations=1, options={"freeze": False})


@pytest.mark.parametrize("method", ["exact", "paper-shader"])
def test_options_pass_through_factorize_and_change_nothing(method):
    """``factorize(..., options=...)`` reaches the core (the view loop instead of the unrolled
    kernel, no frozen step): the masks are the default's bit for bit."""
    from lfsim.factorization.exact import FROZEN_STEPS

    d = lfsim.Display.prototype().crop(30, 22)
    eyes = lfsim.conventional_eyes(10.0, 3, 0.75)
    views = planes_views(eyes, d, seed=8)
    kw = dict(rank=2, beta=0.3, iterations=3, seed=5, method=method)
    ref = factorize(views, eyes, d, **kw)
    opts = CoreOptions(freeze=False, unroll_views=1, unroll_views_rear=1)
    FROZEN_STEPS.clear()
    got = factorize(views, eyes, d, **kw, options=opts)
    assert len(FROZEN_STEPS) == 0                           # freeze=False reached the core
    np.testing.assert_array_equal(got.masks.front, ref.masks.front)
    np.testing.assert_array_equal(got.masks.rear, ref.masks.rear)
    np.testing.assert_allclose([h["energy"] for h in got.history], [h["energy"] for h in ref.history], rtol=1e-6)
    # the unroll option selects another frozen step (part of its key)
    factorize(views, eyes, d, **kw, options=CoreOptions(unroll_views=1))
    if method == "exact":
        keys = [dict(k[1])["unroll"] for k in FROZEN_STEPS.keys()]
        assert keys == [(1, 4)]


def test_compare_methods_passes_options():
    """``compare_methods(..., options=...)`` reaches both methods' cores and the
    reconstructions: no frozen step is made with ``freeze=False``, a bad value is refused, and
    the numbers are those of the defaults."""
    from lfsim.factorization import compare_methods
    from lfsim.factorization.exact import FROZEN_STEPS

    d = lfsim.Display.prototype().crop(28, 20)
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    views = planes_views(eyes, d, seed=12)
    kw = dict(rank=2, beta=0.3, iterations=2, seed=4)
    ref = compare_methods(views, eyes, d, **kw)
    FROZEN_STEPS.clear()
    got = compare_methods(views, eyes, d, **kw, options=CoreOptions(freeze=False, reconstruct_rays=28 * 20))
    assert len(FROZEN_STEPS) == 0
    for m in ("exact", "paper-shader"):
        assert got["methods"][m]["psnr_db"] == ref["methods"][m]["psnr_db"]
        assert got["methods"][m]["psnr_per_view_db"] == ref["methods"][m]["psnr_per_view_db"]
    with pytest.raises(TypeError, match="options must be a CoreOptions"):
        compare_methods(views, eyes, d, **kw, options=0)
