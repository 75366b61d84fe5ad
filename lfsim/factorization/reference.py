"""numpy / scipy.sparse reference of the exact operator and its multiplicative updates (float64).

Precomputed bilinear interpolation matrices, one per view and layer: ``A_F[i]`` and ``A_G[i]``
are ``(H·W, H·W)`` CSR matrices with 4 entries per constrained view pixel (rows of
unconstrained pixels are empty), so the sampled layer is ``A_F[i] @ F_t``. This is the
straightforward CPU baseline of the benchmark and the independent check of the Dr.Jit core.

References
----------
Lee & Seung, "Algorithms for non-negative matrix factorization", NIPS 2000; Blondel et al.,
"Weighted nonnegative matrix factorization and face feature extraction" (weighted form).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..geometry import Display
from ..raymap import Tables, build_tables

__all__ = ["ReferenceOperator", "reference_factorize", "reference_mm_factorize", "reconstruct_reference"]


def _interp_matrix(tx, ty, i: int, mask, H: int, W: int) -> sp.csr_matrix:
    """CSR ``(H·W, H·W)`` bilinear interpolation matrix of view ``i`` and one layer."""
    rr, cc = np.nonzero(mask)                                   # constrained view pixels
    rows = (rr * W + cc)
    jx, fx = tx.j[i, cc], tx.f[i, cc]
    jy, fy = ty.j[i, rr], ty.f[i, rr]
    cols = np.stack([jy * W + jx, jy * W + jx + 1, (jy + 1) * W + jx, (jy + 1) * W + jx + 1], -1)
    vals = np.stack([(1 - fy) * (1 - fx), (1 - fy) * fx, fy * (1 - fx), fy * fx], -1)
    return sp.csr_matrix((vals.ravel(), (np.repeat(rows, 4), cols.ravel())), shape=(H * W, H * W))


class ReferenceOperator:
    """The exact sampling operator as sparse matrices (float64).

    Parameters
    ----------
    eyes : (N, 3) float
        Eye points, metres.
    display : Display
    mask : (N, H, W) bool, optional
        Constrained rays (default: the geometric mask; a given mask is intersected with it).
    """

    def __init__(self, eyes, display: Display, mask=None):
        t: Tables = build_tables(eyes, display, inverse=False)
        self.tables, self.display = t, display
        H, W = display.shape
        self.H, self.W, self.N = H, W, t.N
        geo = t.mask()
        self.mask = geo if mask is None else (geo & np.asarray(mask, dtype=bool))
        self.A_F, self.A_G = [], []
        for i in range(self.N):
            self.A_F.append(_interp_matrix(t.xF, t.yF, i, self.mask[i], H, W))
            self.A_G.append(_interp_matrix(t.xG, t.yG, i, self.mask[i], H, W))
        self.A_Ft = [a.T.tocsr() for a in self.A_F]
        self.A_Gt = [a.T.tocsr() for a in self.A_G]

    # Layers are handled as (H·W, T·3) blocks: one sparse product samples all sub-frames.
    def _block(self, X):
        T = X.shape[0]
        return np.ascontiguousarray(np.moveaxis(X, 0, 2).reshape(self.H * self.W, T * 3), dtype=np.float64)

    def _unblock(self, B, T):
        return np.moveaxis(B.reshape(self.H, self.W, T, 3), 2, 0)

    def sample_view(self, layer: str, B, i: int, T: int) -> np.ndarray:
        """Sample a blocked layer ``B (H·W, T·3)`` along view ``i``'s rays → ``(T, H·W, 3)``."""
        A = self.A_F if layer == "front" else self.A_G
        return (A[i] @ B).reshape(-1, T, 3).transpose(1, 0, 2)

    def forward(self, front, rear) -> np.ndarray:
        """R = (1/T) Σ_t F_t(x_F) G_t(x_G) for every view ``(N, H, W, 3)`` float64 (0 off W)."""
        T = front.shape[0]
        BF, BG = self._block(front), self._block(rear)
        R = np.empty((self.N, self.H * self.W, 3))
        for i in range(self.N):
            R[i] = (self.sample_view("front", BF, i, T) * self.sample_view("rear", BG, i, T)).sum(axis=0) / T
        return R.reshape(self.N, self.H, self.W, 3)

    def adjoint(self, layer: str, Y, other) -> np.ndarray:
        """Adjoint of the map X ↦ R for fixed ``other`` layer, applied to ``Y (N, H, W, 3)``.

        Returns ``(T, H, W, 3)``: ``Σ_i A_X[i]ᵀ ((1/T) · other_t(x_other) ⊙ Y_i)``.
        """
        T = other.shape[0]
        B = self._block(other)
        At = self.A_Ft if layer == "front" else self.A_Gt
        olayer = "rear" if layer == "front" else "front"
        acc = np.zeros((self.H * self.W, T * 3))
        Yr = np.asarray(Y, dtype=np.float64).reshape(self.N, 1, -1, 3)
        for i in range(self.N):
            S = self.sample_view(olayer, B, i, T)                                # (T, HW, 3)
            Z = (S * Yr[i] / T).transpose(1, 0, 2).reshape(-1, T * 3)             # (HW, T·3)
            acc += At[i] @ Z
        return self._unblock(acc, T)

    def adjoint_pair(self, layer: str, Y1, Y2, other):
        """``adjoint(layer, Y1, other)`` and ``adjoint(layer, Y2, other)`` sharing one sampling."""
        T = other.shape[0]
        B = self._block(other)
        At = self.A_Ft if layer == "front" else self.A_Gt
        olayer = "rear" if layer == "front" else "front"
        acc1 = np.zeros((self.H * self.W, T * 3))
        acc2 = np.zeros((self.H * self.W, T * 3))
        Y1 = np.asarray(Y1, dtype=np.float64).reshape(self.N, 1, -1, 3)
        Y2 = np.asarray(Y2, dtype=np.float64).reshape(self.N, 1, -1, 3)
        for i in range(self.N):
            S = self.sample_view(olayer, B, i, T) / T                            # (T, HW, 3)
            acc1 += At[i] @ (S * Y1[i]).transpose(1, 0, 2).reshape(-1, T * 3)
            acc2 += At[i] @ (S * Y2[i]).transpose(1, 0, 2).reshape(-1, T * 3)
        return self._unblock(acc1, T), self._unblock(acc2, T)

    def linear(self, layer: str, X, other) -> np.ndarray:
        """The linear map X ↦ R for fixed ``other`` (for adjoint tests) ``(N, H, W, 3)``."""
        return self.forward(X, other) if layer == "front" else self.forward(other, X)


def _weighted_problem(op: ReferenceOperator, views, beta, ray_gain):
    """``(W, g, W g βL, energy)`` of the weighted least-squares problem, float64, with
    ``energy(R) = ½ Σ W (βL − g R)²`` (``W``, ``g`` broadcast to ``(N, H, W, 1|3)``)."""
    N, H, W = op.N, op.H, op.W
    L = np.asarray(views, dtype=np.float64)
    b = np.broadcast_to(np.asarray(beta, dtype=np.float64), (N, H, W))[..., None]
    Wm = op.mask[..., None].astype(np.float64)
    g = 1.0 if ray_gain is None else np.broadcast_to(np.asarray(ray_gain, np.float64), (N, H, W, 3))

    def energy(R):
        return 0.5 * float(np.sum(Wm * (b * L - g * R) ** 2))

    return Wm, g, Wm * g * b * L, energy


def reference_factorize(views, eyes, display: Display, *, front, rear, beta, iterations: int,
                        mask=None, ray_gain=None, eps: float = 1e-9, clamp: bool = True,
                        op: ReferenceOperator | None = None):
    """Weighted Lee–Seung updates with the exact adjoint, in float64 (the reference).

    Parameters
    ----------
    views : (N, H, W, 3) float
    eyes : (N, 3) float, metres
    display : Display
    front, rear : (T, H, W, 3) float
        Initial masks.
    beta : float or array broadcastable to (N, H, W)
    iterations : int
    mask : (N, H, W) bool, optional
    ray_gain : array broadcastable to (N, H, W, 3), optional
    eps : float
    clamp : bool
    op : ReferenceOperator, optional
        Reuse precomputed matrices.

    Returns
    -------
    front, rear : (T, H, W, 3) float64
    history : list of dict
        ``iteration``, ``energy`` (after the iteration) and ``seconds`` per iteration.
    initial_energy : float
    """
    op = op or ReferenceOperator(eyes, display, mask)
    Wm, g, BL, energy = _weighted_problem(op, views, beta, ray_gain)
    F = np.array(front, dtype=np.float64)
    G = np.array(rear, dtype=np.float64)

    R = op.forward(F, G)
    e0 = energy(R)
    hist = []
    for k in range(iterations):
        t0 = time.perf_counter()
        num, den = op.adjoint_pair("front", BL, Wm * g * g * R, G)
        F = F * num / (den + eps)
        if clamp:
            F = np.minimum(F, 1.0)
        R = op.forward(F, G)
        num, den = op.adjoint_pair("rear", BL, Wm * g * g * R, F)
        G = G * num / (den + eps)
        if clamp:
            G = np.minimum(G, 1.0)
        R = op.forward(F, G)
        hist.append({"iteration": k + 1, "energy": energy(R), "seconds": time.perf_counter() - t0})
    return F, G, hist, e0


def reference_mm_factorize(views, eyes, display: Display, *, front, rear, beta, iterations: int,
                           mask=None, ray_gain=None, clamp: bool = True, relax: float = 1.0,
                           op: ReferenceOperator | None = None):
    """The ``"mm-jacobi"`` block-coordinate MM updates in float64 (the reference).

    Per half-step, for the block X with the other layer O fixed::

        num = A_Xᵀ(W g βL),  den = A_Xᵀ(W g² R),  D = A_Xᵀ(W g² R₁)  (R₁: R with X ≡ 1)
        X ← clip(X + ω (num − den) / D, 0, 1)    (clamp=False: [0, ∞); D = 0: X ← 1)

    ``D = H·1`` with ``H = A_Xᵀ W g² A_X`` the block's Hessian (non-negative entries), a
    separable majoriser of the quadratic (``docs/factorization.md``, *mm-jacobi*); ``relax`` is
    ω. Parameters and returns as :func:`reference_factorize` (no ``eps``).
    """
    op = op or ReferenceOperator(eyes, display, mask)
    Wm, g, BL, energy = _weighted_problem(op, views, beta, ray_gain)
    F = np.array(front, dtype=np.float64)
    G = np.array(rear, dtype=np.float64)
    ones = np.ones_like(F)

    def update(X, num, den, D):
        step = np.divide(num - den, D, out=np.zeros_like(X), where=D > 0)
        X = np.maximum(X + relax * step, 0.0)
        X = np.minimum(X, 1.0) if clamp else X
        return np.where(D > 0, X, 1.0)

    R = op.forward(F, G)
    e0 = energy(R)
    hist = []
    for k in range(iterations):
        t0 = time.perf_counter()
        num, den = op.adjoint_pair("front", BL, Wm * g * g * R, G)
        D = op.adjoint("front", Wm * g * g * op.forward(ones, G), G)
        F = update(F, num, den, D)
        R = op.forward(F, G)
        num, den = op.adjoint_pair("rear", BL, Wm * g * g * R, F)
        D = op.adjoint("rear", Wm * g * g * op.forward(F, ones), F)
        G = update(G, num, den, D)
        R = op.forward(F, G)
        hist.append({"iteration": k + 1, "energy": energy(R), "seconds": time.perf_counter() - t0})
    return F, G, hist, e0


def reconstruct_reference(front, rear, eyes, display: Display) -> np.ndarray:
    """Ideal multiplicative stack, time average, via the sparse operator ``(N, H, W, 3)`` float64."""
    return ReferenceOperator(eyes, display).forward(np.asarray(front, np.float64), np.asarray(rear, np.float64))
