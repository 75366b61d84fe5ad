"""Extended Jones calculus for oblique rays through a stratified stack (Lien 1990; Yeh & Gu).

A ray is described by its air direction cosines ``(kx, ky)`` (the in-plane wave-vector component
in units of k0 = 2π/λ, conserved through every planar interface: Snell's law). Inside a medium of
index n its unit wave vector is ``k̂ = (kx, ky, √(n² − kx² − ky²)) / n`` (refraction into the
stack). Jones vectors are expressed in the ray's (s, p) basis, ``s = ẑ × k̂ / |ẑ × k̂|`` (the
same in every medium) and ``p = k̂ × s`` (medium dependent): the tangential field components
map one to one across interfaces. Fresnel reflection losses at the interfaces are neglected
(they are nearly polarization independent below ~50° and cancel in normalised transmittances;
``docs/physics.md``).

Because the (s, p) basis rotates abruptly with the azimuth near normal incidence, tabulated
results are stored in a *smooth* transverse basis of the exit ray in air, ``e1 = ŷ × k̂ / |…|``,
``e2 = k̂ × e1`` (``e1 = x̂`` at normal incidence), via :func:`smooth_basis_rotation`.

Shapes: directions broadcast as ``(...,)``; Jones matrices are ``(..., 2, 2)`` complex128.

References
----------
Lien, "Extended Jones matrix representation for the twisted nematic liquid-crystal display at
oblique incidence", Appl. Phys. Lett. 57, 2767 (1990). Yeh & Gu, *Optics of Liquid Crystal
Displays*, 2nd ed., Wiley (2010), ch. 4 and 8.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ray_basis",
    "wave_vector",
    "smooth_basis_rotation",
    "project",
    "uniaxial_kz",
    "check_directions",
]


def check_directions(kx, ky, *, max_sin: float = 0.9999):
    """Broadcast air direction cosines and check ``kx² + ky² < 1`` (a ray that exists in air)."""
    kx, ky = np.broadcast_arrays(np.asarray(kx, dtype=np.float64), np.asarray(ky, dtype=np.float64))
    k2 = kx * kx + ky * ky
    if np.any(~np.isfinite(k2)) or np.any(k2 > max_sin ** 2):
        raise ValueError(f"ray direction cosines must satisfy kx² + ky² < {max_sin ** 2:g} (incidence < 89.2°), "
                         f"got max {np.sqrt(np.nanmax(k2)):g}")
    return kx, ky


def wave_vector(kx, ky, n):
    """Unit wave vector inside a medium of index ``n``: ``(..., 3)`` float64."""
    kx, ky = np.broadcast_arrays(np.asarray(kx, dtype=np.float64), np.asarray(ky, dtype=np.float64))
    n = np.asarray(n, dtype=np.float64)
    kz = np.sqrt(np.maximum(n * n - kx * kx - ky * ky, 0.0))
    return np.stack(np.broadcast_arrays(kx / n, ky / n, kz / n), axis=-1)


def ray_basis(kx, ky, n):
    """(s, p) transverse basis of the ray in a medium of index ``n``: two ``(..., 3)`` arrays.

    At normal incidence the plane of incidence is taken at azimuth 0 (``s = ŷ``).
    """
    kx, ky = np.broadcast_arrays(np.asarray(kx, dtype=np.float64), np.asarray(ky, dtype=np.float64))
    psi = np.arctan2(ky, kx)                       # azimuth of the plane of incidence; 0 at normal incidence
    s = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=-1)
    k = wave_vector(kx, ky, n)
    p = np.cross(k, s)
    return s, p


def project(vec, s, p):
    """Components ``(..., 2)`` of transverse vectors ``vec`` (..., 3) on the (s, p) basis."""
    return np.stack([np.sum(vec * s, axis=-1), np.sum(vec * p, axis=-1)], axis=-1)


def smooth_basis_rotation(kx, ky):
    """Matrix ``Q`` (..., 2, 2) with ``v_sp = Q · v_smooth`` for the exit ray in air.

    The smooth basis is ``e1 = normalize(ŷ × k̂)``, ``e2 = k̂ × e1``; it varies continuously with
    the direction (``e1 = x̂`` at normal incidence), so Stokes-like quantities expressed in it can
    be interpolated over a direction grid.
    """
    s, p = ray_basis(kx, ky, 1.0)
    k = wave_vector(kx, ky, 1.0)
    e1 = np.cross(np.array([0.0, 1.0, 0.0]), k)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(k, e1)
    c1, c2 = project(e1, s, p), project(e2, s, p)   # columns of Q
    return np.stack([c1, c2], axis=-1)


def uniaxial_kz(kx, ky, c, no, ne):
    """Normal wave-vector components ``(kz_o, kz_e)`` in a uniaxial slice, units of k0.

    Parameters
    ----------
    kx, ky : (...) float
        Conserved in-plane components (air direction cosines).
    c : (..., 3) float
        Unit optic axis (LC director).
    no, ne : float or (...) float
        Ordinary and extraordinary indices.

    Notes
    -----
    The o-wave obeys ``|k|² = no²``; the e-wave ``kᵀ ε k = no² ne²`` with
    ``ε = no² I + (ne² − no²) c cᵀ`` (Yeh & Gu §4.2), i.e. the forward root of
    ``ε_zz kz² + 2 Δε c_z (c_x kx + c_y ky) kz + no² k_t² + Δε (c_x kx + c_y ky)² − no² ne² = 0``.
    This is the exact slice-wise propagation constant of Lien's extended Jones method; it
    replaces an n_eff(γ) approximation and includes refraction.
    """
    kx = np.asarray(kx, dtype=np.float64)
    ky = np.asarray(ky, dtype=np.float64)
    no = np.asarray(no, dtype=np.float64)
    ne = np.asarray(ne, dtype=np.float64)
    kt2 = kx * kx + ky * ky
    de = ne * ne - no * no
    ct = c[..., 0] * kx + c[..., 1] * ky
    cz = c[..., 2]
    a2 = no * no + de * cz * cz
    a1h = de * cz * ct
    a0 = no * no * kt2 + de * ct * ct - no * no * ne * ne
    kz_e = (-a1h + np.sqrt(np.maximum(a1h * a1h - a2 * a0, 0.0))) / a2
    kz_o = np.sqrt(np.maximum(no * no - kt2, 0.0))
    return kz_o, kz_e
