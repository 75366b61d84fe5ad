"""Dr.Jit backend selection and packed-layer helpers shared by the core and the stack simulator.

Layers live on the device as one flat ``Float`` of ``H·W·P`` values: texel ``(row, col)`` owns
the packet ``[(row·W + col)·P, … + P)`` holding its ``T × 3`` values (sub-frame major, RGB
minor) padded with zeros to ``P`` = the next power of two, so that one bilinear tap of all
sub-frames and channels is a single packet gather (``dr.gather(ArrayXf, …, shape=(P, n))``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["BACKENDS", "jit_backend", "next_pow2", "to_packets", "from_packets"]

#: Dr.Jit backends the core runs on.
BACKENDS = ("llvm", "cuda")


def jit_backend(name: str | None):
    """``(drjit, array module)`` for ``"llvm"`` (CPU, default) or ``"cuda"``.

    Raises ValueError for an unknown name and RuntimeError where CUDA is requested but no CUDA
    device is usable. Importing lfsim first selects a working libLLVM (:mod:`lfsim._llvm`).
    """
    name = "llvm" if name is None else str(name).lower()
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; valid: {', '.join(BACKENDS)}")
    from . import _llvm

    _llvm.ensure_llvm()
    import drjit as dr

    if name == "cuda":
        if not dr.has_backend(dr.JitBackend.CUDA):
            raise RuntimeError("backend='cuda' requested but Dr.Jit finds no usable CUDA device")
        import drjit.cuda as m
    else:
        if not dr.has_backend(dr.JitBackend.LLVM):
            raise RuntimeError("Dr.Jit's LLVM backend is unavailable (no usable libLLVM)")
        import drjit.llvm as m
    return dr, m


def next_pow2(n: int) -> int:
    """Smallest power of two >= n."""
    p = 1
    while p < n:
        p *= 2
    return p


def to_packets(X: np.ndarray, P: int) -> np.ndarray:
    """``(T, H, W, 3)`` → flat float32 ``(H·W·P,)`` packets (sub-frame major, zero padded)."""
    T, H, W, C = X.shape
    out = np.empty((H, W, P), dtype=np.float32)
    out[:, :, T * C:] = 0.0
    # one strided copy: the packet slice viewed as (H, W, T, C) takes X transposed to (H, W, T, C)
    out[:, :, :T * C].reshape(H, W, T, C)[...] = np.asarray(X).transpose(1, 2, 0, 3)
    return out.ravel()


def from_packets(flat: np.ndarray, T: int, H: int, W: int, P: int) -> np.ndarray:
    """Inverse of :func:`to_packets` → ``(T, H, W, 3)`` float32."""
    a = np.asarray(flat, dtype=np.float32).reshape(H, W, P)[:, :, :T * 3]
    return np.ascontiguousarray(np.moveaxis(a.reshape(H, W, T, 3), 2, 0))
