"""The test suite's numerical tolerances, named once (trimesh's ``tol`` style).

Each name is a *precision class*: how closely two numbers can agree given the arithmetic that
produced them, not how good a physics result is. Tests import ``tol`` and write
``pytest.approx(x, abs=tol.exact64)`` or ``assert_allclose(a, b, rtol=tol.f32_rel, atol=tol.f32_abs)``;
a bound that belongs to a test's physics (a "> 3 dB better" margin, a measured blur width, a
Monte Carlo spread derived for that test's sample count) stays a literal next to its reasoning.

Precision classes (machine ε: float64 2.2e-16, float32 1.2e-7):

- ``exact64``   float64 values of order 1 computed by closed forms or a handful of operations
                (geometry in metres/pixels, unit conversions, hand-derived expectations, the same
                float64 computation by two routes): a few thousand ε.
- ``float64``   float64 through transcendental functions, inverse trigonometry, iterative fits or
                round trips (FOV in degrees from atan, CIELAB, SSIM closed forms, rotations back
                and forth), or a float64 number after a text/JSON round trip: ~1e-9.
- ``f32_rel`` / ``f32_abs``  one float32 evaluation (a forward/adjoint pass of the float32 core,
                a reconstruction) against a float64 reference on values in [0, 1]: ~100 ε₃₂
                relative, 1e-6 absolute for values near 0.
- ``iter32_energy_rel``  an energy (a sum over all rays) after iterations of the float32 core
                against the float64 reference factorization: rounding accumulates per iteration.
- ``iter32_mask_abs`` / ``iter32_mask_rel``  masks after iterations of the float32 core against
                the float64 reference (multiplicative updates amplify float32 rounding).
- ``backend_abs`` / ``backend_rel``  the Dr.Jit (LLVM, float32) stack sampler against the numpy (float32) one on the
                same rays: different evaluation order and fused multiply-adds, values in [0, 1].
- ``db_same``   a PSNR in dB reported by one code path and the same float64 number read back
                (CSV/JSON round trip, a metrics file, the same views scored again).
- ``db_f32``    a PSNR in dB from float32 views against one from a float64 reference of the same
                views (10·log10(1 + δ) for a relative MSE difference δ ~ 1e-4).
- ``db_history``  the PSNR a factorization logs inside its iteration (before the last mask update
                is clipped/stored) against the PSNR recomputed from the stored masks.
- ``mc_ratio``  a transmission ratio from a Mitsuba Monte Carlo render (the tests' sample counts)
                against a closed form: ~1/√(spp·pixels) relative noise on a ratio of ~0.1–0.5.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Named tolerances (see the module docstring for what each precision class covers)."""

    exact64: float = 1e-12
    float64: float = 1e-9
    f32_rel: float = 1e-5
    f32_abs: float = 1e-6
    iter32_energy_rel: float = 2e-5
    iter32_mask_abs: float = 2e-5
    iter32_mask_rel: float = 1e-4
    backend_abs: float = 2e-6
    backend_rel: float = 1e-4
    db_same: float = 1e-9
    db_f32: float = 1e-3
    db_history: float = 1e-2
    mc_ratio: float = 2e-3


#: The one instance the tests use.
tol = Tolerances()
