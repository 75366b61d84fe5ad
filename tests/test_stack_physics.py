"""Physics of the stack elements: Gooch–Tarry, Malus, energy, TN artefacts, off-axis leak."""

import math

import numpy as np
import pytest

from lfsim.stack import DirectorProfile, LCDStack, SheetPolarizer, TNCell, gooch_tarry_parallel, stack_tables
from lfsim.stack.jones import smooth_basis_rotation, uniaxial_kz
from lfsim.stack.film import WVFilm
from lfsim.stack.panel import dot4
from tolerances import tol


def _sp(vec):
    """A lab-frame in-plane vector in the (s, p) basis at normal incidence (s = ŷ, p = −x̂)."""
    return np.array([vec[1], -vec[0]])


def _uniform_twist(cell):
    """The zero-drive, zero-pretilt director written down directly (θ = 0, φ linear)."""
    z = np.linspace(0.0, cell.thickness_m, cell.nodes + 1)
    phi = math.radians(cell.entrance_azimuth_deg) + math.radians(cell.twist_deg) * z / cell.thickness_m
    return [DirectorProfile(z, np.zeros_like(z), phi, 0.0)]


# ----------------------------------------------------------------------------- Gooch–Tarry
def test_zero_drive_director_is_uniform_twist():
    cell = TNCell(pretilt_deg=0.0, nodes=30)
    got = cell.director([0.0])[0]
    ref = _uniform_twist(cell)[0]
    np.testing.assert_allclose(got.tilt, 0.0, atol=1e-6)
    np.testing.assert_allclose(got.twist, ref.twist, atol=1e-6)


def test_gooch_tarry_normal_incidence_zero_drive():
    cell = TNCell(pretilt_deg=0.0, nodes=200, rubbing_deg=45.0)
    prof = _uniform_twist(cell)
    lam = np.linspace(420e-9, 1000e-9, 25)
    J = cell.jones(prof, [0.0], [0.0], lam)[0, 0]                        # (Λ, 2, 2)
    a = math.radians(45.0)
    ein = _sp([math.cos(a), math.sin(a), 0.0])                          # along the entrance director
    t_par = np.abs((J @ ein) @ ein) ** 2                                # parallel ideal analyser
    b = a + math.pi / 2
    t_crs = np.abs((J @ ein) @ _sp([math.cos(b), math.sin(b), 0.0])) ** 2
    u = cell.retardation_u(lam)
    np.testing.assert_allclose(t_par, gooch_tarry_parallel(u), atol=2e-4)
    np.testing.assert_allclose(t_crs, 1.0 - gooch_tarry_parallel(u), atol=2e-4)


def test_gooch_tarry_first_minimum_at_sqrt3():
    # sweep the cell gap at fixed wavelength; the parallel-polarizer leak vanishes first at u = √3
    lam = 550e-9
    base = TNCell(pretilt_deg=0.0, nodes=120)
    dn = np.subtract(*base.indices(lam)[::-1])
    us = np.linspace(1.2, 2.3, 45)
    t = []
    for u in us:
        cell = TNCell(thickness_m=float(u * lam / (2 * dn)), pretilt_deg=0.0, nodes=120)
        J = cell.jones(_uniform_twist(cell), [0.0], [0.0], [lam])[0, 0, 0]
        e = _sp([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
        t.append(abs((J @ e) @ e) ** 2)
    t = np.asarray(t)
    i = int(np.argmin(t))
    assert abs(us[i] - math.sqrt(3.0)) <= 0.5 * (us[1] - us[0]) + 1e-9
    assert t[i] < 1e-3


def test_ideal_crossed_panel_is_half_of_gooch_tarry():
    """Unpolarized backlight through ideal crossed polarizers and an untwisted-tilt-free cell."""
    cell = TNCell(pretilt_deg=0.0, nodes=80, v_white=0.0)
    st = LCDStack.ideal(rear_cell=cell, front_cell=cell)
    t = st.single_panel([1.0], [0.0], [0.0])[:, 0, 0]                   # code 1 = 0 V
    u = cell.retardation_u(np.asarray(st.wavelengths_m))
    np.testing.assert_allclose(t, 0.5 * (1.0 - gooch_tarry_parallel(u)), atol=2e-4)


# ----------------------------------------------------------------------------- polarizers
@pytest.mark.parametrize("delta_deg", [0.0, 20.0, 45.0, 70.0, 90.0])
def test_malus_law_ideal_polarizers(delta_deg):
    off = TNCell(enabled=False)
    st = LCDStack(rear_polarizer=SheetPolarizer.ideal(10.0), middle_polarizer=SheetPolarizer.ideal(10.0 + delta_deg),
                  rear_cell=off, front_cell=off)
    t = st.single_panel([0.5], [0.0], [0.0])
    np.testing.assert_allclose(t, 0.5 * math.cos(math.radians(delta_deg)) ** 2, atol=tol.exact64)


def test_real_polarizer_principal_transmittances():
    p = SheetPolarizer(0.0, k1=0.87, efficiency=0.999)
    J = p.jones(0.0, 0.0)
    # transmission axis along x → p-component at normal incidence (p = −x̂)
    assert abs(J[1, 1]) ** 2 == pytest.approx(0.87, rel=tol.exact64)
    assert abs(J[0, 0]) ** 2 == pytest.approx(p.k2, rel=tol.float64)
    assert p.k2 == pytest.approx(0.87 * 0.001 / 1.999)


@pytest.mark.parametrize("theta_deg,phi_deg", [(30.0, 45.0), (60.0, 45.0), (60.0, 20.0), (75.0, 60.0)])
def test_crossed_polarizer_off_axis_leak_matches_projected_axis_formula(theta_deg, phi_deg):
    """Leak of ideal crossed O-type polarizers: ½ (k̂×a1 · k̂×a2)² / (|k̂×a1|²|k̂×a2|²)."""
    off = TNCell(enabled=False)
    st = LCDStack(rear_polarizer=SheetPolarizer.ideal(0.0), middle_polarizer=SheetPolarizer.ideal(90.0),
                  rear_cell=off, front_cell=off)
    th, ph = math.radians(theta_deg), math.radians(phi_deg)
    kx, ky = math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph)
    t = st.single_panel([0.5], [kx], [ky])[1, 0, 0]
    s2 = (math.sin(th) / 1.5) ** 2                                     # inside the sheet, n = 1.5
    # absorption axes a1 = ŷ (transmission x̂) and a2 = x̂ (transmission ŷ)
    ka1, ka2 = math.sqrt(s2) * math.sin(ph), math.sqrt(s2) * math.cos(ph)
    ref = 0.5 * (ka1 * ka2) ** 2 / ((1 - ka1 ** 2) * (1 - ka2 ** 2))
    assert t == pytest.approx(ref, rel=tol.float64, abs=1e-15)
    assert t > 0
    # no leak along the axes
    assert st.single_panel([0.5], [math.sin(th)], [0.0])[1, 0, 0] < 1e-20


# ----------------------------------------------------------------------------- energy
def test_no_element_gains_energy(rng):
    kx, ky = rng.uniform(-0.6, 0.6, (2, 40))
    pol = SheetPolarizer(30.0, k1=0.9, efficiency=0.99)
    sv = np.linalg.svd(pol.jones(kx, ky), compute_uv=False)
    assert sv.max() <= 1.0 + 1e-12
    cell = TNCell(nodes=20)
    prof = cell.director([0.0, 2.0, 5.0])
    J = cell.jones(prof, kx, ky, [465e-9, 610e-9])
    sv = np.linalg.svd(J, compute_uv=False)
    np.testing.assert_allclose(sv, 1.0, atol=1e-10)                   # lossless retarder: unitary
    st = LCDStack(levels=4, grid=3, rear_cell=cell, front_cell=cell)
    rear, front = st.evaluate(np.linspace(0, 1, 4), kx, ky)
    t_rear = rear[..., 0] + rear[..., 1]
    assert t_rear.min() >= 0 and t_rear.max() <= 1.0
    full = dot4(front[:, :, None], rear[:, None])                      # every front × rear code pair
    assert full.min() >= -1e-12
    assert np.all(full <= t_rear[:, None] + 1e-12)                     # the front part only loses


def test_uniaxial_kz_limits():
    c_in = np.array([1.0, 0.0, 0.0])
    kz_o, kz_e = uniaxial_kz(0.0, 0.0, c_in, 1.5, 1.6)
    assert (kz_o, kz_e) == pytest.approx((1.5, 1.6))
    kz_o, kz_e = uniaxial_kz(0.0, 0.0, np.array([0.0, 0.0, 1.0]), 1.5, 1.6)
    assert kz_e == pytest.approx(1.5)
    # e-wave in the plane ⟂ to the axis travels at ne: kx along y, axis along x
    kz_o, kz_e = uniaxial_kz(0.0, 0.5, c_in, 1.5, 1.6)
    assert kz_e == pytest.approx(math.sqrt(1.6 ** 2 - 0.25))


def test_smooth_basis_is_continuous_through_normal_incidence():
    eps = 1e-6
    q = smooth_basis_rotation(np.array([eps, -eps, 0.0, 0.0]), np.array([0.0, 0.0, eps, -eps]))
    # the same lab vectors at all four azimuths: the smooth basis does not depend on ψ at k → 0
    s, p = [], []
    for i, psi in enumerate([0.0, math.pi, math.pi / 2, -math.pi / 2]):
        S = np.array([-math.sin(psi), math.cos(psi), 0.0])
        P = np.cross([0, 0, 1.0], S)
        e1 = q[i][0, 0] * S + q[i][1, 0] * P
        s.append(e1)
    np.testing.assert_allclose(np.array(s), np.tile([1.0, 0.0, 0.0], (4, 1)), atol=1e-5)


# ----------------------------------------------------------------------------- director
def test_freedericksz_threshold():
    cell = TNCell(pretilt_deg=0.2, nodes=40)
    vth = cell.threshold_voltage
    k_eff = cell.k11_N + (cell.k33_N - 2 * cell.k22_N) / 4
    assert vth == pytest.approx(math.pi * math.sqrt(k_eff / (8.8541878128e-12 * (cell.eps_par - cell.eps_perp))))
    below, above = cell.director([0.9 * vth, 1.2 * vth])
    assert math.degrees(below.mid_tilt) < 2.0
    assert math.degrees(above.mid_tilt) > 20.0
    hi = cell.director([5.0])[0]
    assert math.degrees(hi.mid_tilt) > 80.0
    # the twist stays anchored and monotone; default inversion="below": the cell rotated by 180°
    assert hi.twist[0] == pytest.approx(math.radians(45.0 + 180.0))
    assert hi.twist[-1] == pytest.approx(math.radians(135.0 + 180.0))
    up = TNCell(pretilt_deg=0.2, nodes=40, inversion="above").director([5.0])[0]
    assert up.twist[0] == pytest.approx(math.radians(45.0))
    np.testing.assert_allclose(up.tilt, hi.tilt, atol=1e-9)          # the same profile, rotated


def test_chiral_dopant_raises_threshold():
    a = TNCell(d_over_p=0.0).threshold_voltage
    b = TNCell(d_over_p=0.25).threshold_voltage
    k = TNCell()
    assert b == pytest.approx(math.sqrt(a ** 2 + 2 * k.k22_N * (math.pi / 2) * (math.pi / 2)
                                        / (8.8541878128e-12 * (k.eps_par - k.eps_perp))))


# ----------------------------------------------------------------------------- TN artefacts
@pytest.fixture(scope="module")
def p999_stack():
    return LCDStack(rear_polarizer=SheetPolarizer(45.0, efficiency=0.999),
                    middle_polarizer=SheetPolarizer(135.0, efficiency=0.999),
                    front_polarizer=SheetPolarizer(45.0, efficiency=0.999), levels=9, grid=3,
                    rear_film=WVFilm(enabled=False))       # the bare cell's artefacts (film: test_stack_film)


def test_tn_contrast_on_axis_with_p999(p999_stack):
    t = p999_stack.single_panel([0.0, 1.0], [0.0], [0.0])[:, :, 0]      # (3, 2)
    assert np.all(t[:, 1] / t[:, 0] >= 500.0)


def test_tn_vertical_asymmetry_inversion_and_lr_symmetry(p999_stack):
    """Grey levels 1..8 of a gamma-2.2 grey scale calibrated on-axis, seen 30° up/down/left/right."""
    codes = np.linspace(0.0, 1.0, 33)
    s30 = math.sin(math.radians(30.0))
    t = p999_stack.single_panel(codes, [0.0, 0.0, 0.0, -s30, s30], [0.0, s30, -s30, 0.0, 0.0])[1]   # (33, 5)
    on = np.maximum.accumulate(t[:, 0] / t[-1, 0])
    g = np.linspace(0.0, 1.0, 9)
    c = np.interp(g ** 2.2, on, codes)                                  # on-axis calibrated drive codes
    seen = np.stack([np.interp(c, codes, t[:, d]) for d in range(5)])   # (5, 9)
    seen /= seen[:, -1:]
    on_axis, up, down, left, right = seen
    np.testing.assert_allclose(on_axis[1:], g[1:] ** 2.2, atol=0.01)
    np.testing.assert_allclose(left, right, rtol=1e-6)                  # left–right symmetric
    assert np.abs(up - down).max() > 0.2                                # vertically asymmetric

    def inversion(L):
        """Largest drop (fraction of white) from a lower grey level to a higher one, levels 1..8."""
        L = L[1:]
        return max(float(np.max(L[:j] - L[j])) for j in range(1, L.size))

    assert (inversion(up) > 0.02) != (inversion(down) > 0.02)           # inversion on one vertical side only
    assert inversion(right) <= 0.0                                      # none horizontally
    # contrast falls off-axis far below the on-axis value
    cr = t[-1] / t[0]
    assert np.all(cr[1:] < 0.2 * cr[0])


def test_tables_match_direct_evaluation():
    st = LCDStack(levels=9, grid=7, max_angle_deg=50.0)
    tab = stack_tables(st, use_disk_cache=False)
    j, i = 2, 5
    rear, front = st.evaluate(tab.codes, [tab.k[i]], [tab.k[j]])
    np.testing.assert_allclose(tab.rear[:, :, j, i], rear[:, :, 0], rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(tab.front[:, :, j, i], front[:, :, 0], rtol=1e-5, atol=1e-8)


# ----------------------------------------------------------------------------- bad parameters
@pytest.mark.parametrize("kw", [{"thickness_m": -4e-6}, {"thickness_m": 0.0}, {"k11_N": -1.0},
                                {"eps_par": 3.0, "eps_perp": 4.0}, {"v_white": 5.0, "v_black": 1.0},
                                {"pretilt_deg": 60.0}, {"thickness_m": 5.0}])
def test_unphysical_cell_parameters(kw):
    with pytest.raises(ValueError, match="TNCell") as err:
        TNCell(**kw)
    for v in kw.values():                                   # the message names the offending value
        assert repr(v) in str(err.value), str(err.value)


@pytest.mark.parametrize("kw", [{"k1": 1.2}, {"efficiency": 1.5}, {"efficiency": 0.0}, {"k1": -0.1},
                                {"index": 0.5}])
def test_unphysical_polarizer_parameters(kw):
    with pytest.raises(ValueError, match="SheetPolarizer") as err:
        SheetPolarizer(**kw)
    name, v = next(iter(kw.items()))
    assert name in str(err.value) and repr(v) in str(err.value), str(err.value)
