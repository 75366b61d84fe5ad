"""``"exact"``: weighted Lee–Seung multiplicative updates with the exact adjoint (Dr.Jit).

One iteration is two half-steps (``docs/factorization.md``)::

    F ← min(1, F ⊙ A_Fᵀ(W g βL) / (A_Fᵀ(W g² R) + ε)),   R = (1/T) Σ_t F_t(x_F) G_t(x_G)
    G ← min(1, G ⊙ A_Gᵀ(W g βL) / (A_Gᵀ(W g² R) + ε))     (R recomputed with the new F)

Each half-step is two kernels:

* a **ray pass** over the ``N·H·W`` view pixels: samples one layer bilinearly (4 packet
  gathers), reads the other layer's samples that the previous ray pass left in a per-ray packet,
  forms R, the energy terms and ``W g² R / T``, and stores ``[samples, W g² R / T]`` per ray;
* a **texel pass** over the ``H·W`` texels of the layer being updated: the exact adjoint as a
  *gather* over the 2–3 (front) or 1–2 (rear) view pixels per axis and view whose bilinear taps
  include the texel (tables from :mod:`._tables`), then the multiplicative update.

No atomics, no scatter-add. The eye geometry enters only through device arrays (tables), so new
eye positions with the same shapes reuse the compiled kernels.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
import weakref

import numpy as np

from ..masks import Masks
from ._common import FactorizeResult, Problem
from ._jit import backend as _backend
from ._jit import from_packets, next_pow2, to_packets
from ._tables import build_tables

__all__ = ["ExactCore", "run"]

#: Views up to this count are unrolled in the texel pass; more use a recorded (symbolic) loop.
UNROLL_VIEWS = 8


class ExactCore:
    """Device state and kernels of the exact method for one problem.

    ``branch_extra`` (class attribute, default True): put the front layer's rare third
    contributing view pixel per axis behind a symbolic ``if`` (False: always gather it; the
    benchmark compares both).

    Parameters
    ----------
    prob : Problem
        Validated inputs (:func:`._common.prepare`).
    backend : {"llvm", "cuda"}, optional
    history_psnr : bool
        Also accumulate the PSNR term in the ray pass.
    """

    branch_extra = True
    fused_energy = True
    use_freeze = True
    _frozen = None

    def __init__(self, prob: Problem, backend: str | None = None, *, history_psnr: bool = True):
        dr, m = _backend(backend)
        self.dr, self.m = dr, m
        self.backend = "llvm" if backend is None else backend
        self.prob = prob
        T, N = prob.rank, prob.N
        H, W = prob.display.shape
        self.T, self.N, self.H, self.W = T, N, H, W
        self.HW = H * W
        self.C = 3 * T                           # values per texel
        self.PL = next_pow2(self.C)              # layer packet
        self.PR = next_pow2(self.C + 3)          # ray packet: samples + W g² R / T
        if N * self.HW * self.PR >= 2 ** 31:
            raise ValueError(f"{N} views of {W}x{H} at rank {T} need {N * self.HW * self.PR * 4 / 2**30:.1f} GiB "
                             "of per-ray buffers, beyond the core's 32-bit indexing; use a crop or fewer views")
        self.psnr = history_psnr
        self.eps = float(prob.eps)
        self.clamp = bool(prob.clamp)
        self.set_geometry(prob.eyes, prob.mask)
        self.set_targets(prob.views, prob.beta, prob.gain)

    # ------------------------------------------------------------------ uploads
    def _u32(self, a):
        return self.m.UInt32(np.ascontiguousarray(a, dtype=np.uint32).ravel())

    def _f32(self, a):
        return self.m.Float(np.ascontiguousarray(a, dtype=np.float32).ravel())

    def set_geometry(self, eyes, mask) -> None:
        """(Re)build the sampling tables for new eyes (same count N) and constrained mask.

        Parameters
        ----------
        eyes : (N, 3) float, metres
        mask : (N, H, W) bool
            Constrained rays (geometric mask of ``eyes``, optionally & a user W).

        The targets' weighting depends on the mask: call :meth:`set_targets` afterwards.
        Kernels are reused from Dr.Jit's cache; the frozen step is re-recorded.
        """
        t = build_tables(eyes, self.prob.display)
        self.tables = t
        tab = {}
        for key in ("xF", "yF", "xG", "yG"):
            taps = getattr(t, key)
            tab["j" + key] = self._u32(taps.j)
            tab["f" + key] = self._f32(taps.f)
            idx, w = t.inv[key]
            tab["i" + key] = self._u32(idx)
            tab["w" + key] = self._f32(w)
            tab["K" + key] = int(idx.shape[2])
        for L in ("F", "G"):
            # lanes → columns: columns where some view needs a third tap along x go last, so the
            # symbolic `if` around that tap is coherent across SIMD lanes
            _, w = t.inv["x" + L]
            extra = (w[:, :, 2:] != 0).any(axis=(0, 2)) if w.shape[2] > 2 else np.zeros(self.W, bool)
            tab["px" + L] = self._u32(np.argsort(extra, kind="stable"))
        self.tab = tab
        self.mask = np.asarray(mask, dtype=bool)
        self.w = self._f32(self.mask)

    def set_targets(self, views, beta, gain) -> None:
        """Upload βL, the weights folded into ``W g βL / T`` and the optional ray gain.

        ``views`` (N, H, W, 3) float32 linear, ``beta`` (N, H, W) float32 (a scalar β is taken
        from ``prob.beta_scalar`` when ``beta is prob.beta``), ``gain`` (N, H, W, 3) or None.
        """
        m, T = self.m, self.T
        L = np.asarray(views, dtype=np.float32).reshape(self.N * self.HW, 3)
        b = np.asarray(beta, dtype=np.float32).reshape(-1, 1)
        BL = (b * L).astype(np.float32)
        wmask = self.mask.reshape(-1, 1).astype(np.float32)
        g = None if gain is None else np.asarray(gain, dtype=np.float32).reshape(-1, 3)
        self.BL = [self._f32(BL[:, c]) for c in range(3)]
        yn = wmask * BL / T if g is None else wmask * g * BL / T
        self.yn = self._f32(np.concatenate([yn, np.zeros((yn.shape[0], 1), np.float32)], axis=1))  # packets of 4
        self.gain = None if g is None else [self._f32(g[:, c]) for c in range(3)]
        scalar = self.prob.beta_scalar if beta is self.prob.beta else None
        if scalar is not None:
            self.invb2 = self.dr.opaque(m.Float, 1.0 / (scalar * scalar))
        else:
            self.invb2 = self._f32(1.0 / (b[:, 0].astype(np.float64) ** 2))
        self.n_constrained = int(self.mask.sum())

    def upload_layers(self, front, rear) -> None:
        self.Fb = self._f32(to_packets(front, self.PL))
        self.Gb = self._f32(to_packets(rear, self.PL))
        self.dr.eval(self.Fb, self.Gb)

    def download_layers(self):
        T, H, W, P = self.T, self.H, self.W, self.PL
        return (from_packets(self.Fb.numpy(), T, H, W, P), from_packets(self.Gb.numpy(), T, H, W, P))

    # ------------------------------------------------------------------ kernels
    def _ray_coords(self):
        dr, m = self.dr, self.m
        n = self.N * self.HW
        idx = dr.arange(m.UInt32, n)
        i = idx // self.HW
        rem = idx - i * self.HW
        r = rem // self.W
        c = rem - r * self.W
        return idx, i * self.W + c, i * self.H + r, n

    def _bilinear(self, buf, layer: str, tx, ty, n, *, P=None, values=None, offset=None):
        """Bilinear samples of packed ``buf`` along every ray → list of ``3T`` Floats.

        ``layer`` selects the tap tables (``"F"``, ``"G"`` or a suffixed variant); ``tx``/``ty``
        index them per lane; ``P``/``values``: packet size and values used (default: layers);
        ``offset`` is added to the texel index (to address view ``i`` of a stack of images).
        """
        dr, m, W = self.dr, self.m, self.W
        tab = self.tab
        jx = dr.gather(m.UInt32, tab["jx" + layer], tx)
        fx = dr.gather(m.Float, tab["fx" + layer], tx)
        jy = dr.gather(m.UInt32, tab["jy" + layer], ty)
        fy = dr.gather(m.Float, tab["fy" + layer], ty)
        base = jy * W + jx
        if offset is not None:
            base = base + offset
        P = self.PL if P is None else P
        s00 = dr.gather(m.ArrayXf, buf, base, shape=(P, n))
        s01 = dr.gather(m.ArrayXf, buf, base + 1, shape=(P, n))
        s10 = dr.gather(m.ArrayXf, buf, base + W, shape=(P, n))
        s11 = dr.gather(m.ArrayXf, buf, base + (W + 1), shape=(P, n))
        gx = 1.0 - fx
        gy = 1.0 - fy
        out = []
        for k in range(self.C if values is None else values):
            top = dr.fma(s00[k], gx, s01[k] * fx)
            bot = dr.fma(s10[k], gx, s11[k] * fx)
            out.append(dr.fma(top, gy, bot * fy))
        return out

    def sample_pass(self, layer: str):
        """Per-ray packets ``[samples of layer, 0]`` (starts the alternation)."""
        dr, m = self.dr, self.m
        idx, tx, ty, n = self._ray_coords()
        s = self._bilinear(self.Fb if layer == "F" else self.Gb, layer, tx, ty, n)
        zero = dr.zeros(m.Float, n)
        out = dr.empty(m.Float, n * self.PR)
        dr.scatter(out, m.ArrayXf(s + [zero] * (self.PR - self.C)), idx)
        dr.eval(out)
        return out

    def ray_pass(self, layer: str, other):
        """Sample ``layer``, combine with the other layer's samples in ``other``.

        Returns the new per-ray packets ``[samples of layer, W g² R / T, 0]`` and the per-ray
        energy / PSNR terms (lazy).
        """
        dr, m, T, C = self.dr, self.m, self.T, self.C
        idx, tx, ty, n = self._ray_coords()
        s = self._bilinear(self.Fb if layer == "F" else self.Gb, layer, tx, ty, n)
        o = dr.gather(m.ArrayXf, other, idx, shape=(self.PR, n))
        invT = 1.0 / T
        R = []
        for c in range(3):
            acc = s[c] * o[c]
            for t in range(1, T):
                acc = dr.fma(s[3 * t + c], o[3 * t + c], acc)
            R.append(acc * invT)
        w = self.w
        if self.gain is not None:
            gR = [self.gain[c] * R[c] for c in range(3)]
            yd = [w * self.gain[c] * gR[c] * invT for c in range(3)]
        else:
            gR = R
            yd = [w * (R[c] * invT) for c in range(3)]
        d = [self.BL[c] - gR[c] for c in range(3)]
        e = w * dr.fma(d[0], d[0], dr.fma(d[1], d[1], d[2] * d[2]))
        pad = [dr.zeros(m.Float, n)] * (self.PR - C - 3)
        out = dr.empty(m.Float, n * self.PR)
        dr.scatter(out, m.ArrayXf(s + yd + pad), idx)
        ep = e * self.invb2 if self.psnr else None
        return out, e, ep

    def _texel_body(self, layer, i, l, k, ray, num, den):
        """Accumulate view ``i``'s adjoint contributions to texels ``(l, k)``.

        The first two contributing view pixels per axis are always gathered; further ones (the
        front layer's rare third, a_F < 1) sit behind a symbolic ``if`` on their weight, which
        the LLVM backend skips for whole vectors: rows share ``l`` and the lanes' columns are
        permuted so that columns needing a third tap are grouped (:meth:`set_geometry`).
        """
        dr, m, tab = self.dr, self.m, self.tab
        H, W, HW, C = self.H, self.W, self.HW, self.C
        n = HW
        Kx, Ky = tab["Kx" + layer], tab["Ky" + layer]
        bx = (i * W + k) * Kx
        by = (i * H + l) * Ky
        cols = [dr.gather(m.UInt32, tab["ix" + layer], bx + d) for d in range(Kx)]
        wxs = [dr.gather(m.Float, tab["wx" + layer], bx + d) for d in range(Kx)]
        rows = [dr.gather(m.UInt32, tab["iy" + layer], by + d) for d in range(Ky)]
        wys = [dr.gather(m.Float, tab["wy" + layer], by + d) for d in range(Ky)]
        rbase = [i * HW + rows[dy] * W for dy in range(Ky)]

        def acc(num, den, dy, dx):
            rid = rbase[dy] + cols[dx]
            wgt = wys[dy] * wxs[dx]
            pk = dr.gather(m.ArrayXf, ray, rid, shape=(self.PR, n))
            yn = dr.gather(m.ArrayXf, self.yn, rid, shape=(4, n))
            an = [wgt * yn[c] for c in range(3)]
            ad = [wgt * pk[C + c] for c in range(3)]
            for q in range(C):
                num[q] = dr.fma(pk[q], an[q % 3], num[q])
                den[q] = dr.fma(pk[q], ad[q % 3], den[q])

        num, den = list(num), list(den)
        bxs, bys = range(min(Kx, 2)), range(min(Ky, 2))
        for dy in bys:
            for dx in bxs:
                acc(num, den, dy, dx)

        def keep(num, den):
            return num, den

        for dx in range(2, Kx):
            def extra_col(num, den, dx=dx):
                num, den = list(num), list(den)
                for dy in range(Ky):
                    acc(num, den, dy, dx)
                return num, den
            num, den = (dr.if_stmt((num, den), wxs[dx] != 0, extra_col, keep) if self.branch_extra
                        else extra_col(num, den))
        for dy in range(2, Ky):
            def extra_row(num, den, dy=dy):
                num, den = list(num), list(den)
                for dx in bxs:
                    acc(num, den, dy, dx)
                return num, den
            num, den = (dr.if_stmt((num, den), wys[dy] != 0, extra_row, keep) if self.branch_extra
                        else extra_row(num, den))
        return num, den

    def _adjoint_sums(self, layer: str, ray, q):
        """Gather adjoint: ``A_Xᵀ`` of ``W g βL`` (num) and ``W g² R`` (den).

        Lane ``q`` handles texel row ``l = q // W`` and column ``perm[q mod W]``; returns
        ``(num, den, texel index)``.
        """
        dr, m = self.dr, self.m
        W, HW, C = self.W, self.HW, self.C
        n = HW
        l = q // W
        k = dr.gather(m.UInt32, self.tab["px" + layer], q - l * W)
        texel = l * W + k
        num = [dr.zeros(m.Float, n) for _ in range(C)]
        den = [dr.zeros(m.Float, n) for _ in range(C)]
        if self.N <= UNROLL_VIEWS:
            for i in range(self.N):
                num, den = self._texel_body(layer, i, l, k, ray, num, den)
        else:
            N = self.N

            def cond(i, num, den):
                return i < N

            def body(i, num, den):
                num, den = self._texel_body(layer, i, l, k, ray, num, den)
                return i + 1, num, den

            _, num, den = dr.while_loop(state=(dr.zeros(m.UInt32, n), num, den), cond=cond, body=body)
        return num, den, texel

    def texel_pass(self, layer: str, ray):
        """Multiplicative update of ``layer`` from the ray packets of the other layer."""
        dr, m = self.dr, self.m
        HW, C = self.HW, self.C
        n = HW
        q = dr.arange(m.UInt32, n)
        num, den, texel = self._adjoint_sums(layer, ray, q)
        X = self.Fb if layer == "F" else self.Gb
        old = dr.gather(m.ArrayXf, X, texel, shape=(self.PL, n))
        eps = self.eps
        new = []
        for c in range(C):
            v = old[c] * num[c] / (den[c] + eps)
            new.append(dr.minimum(v, 1.0) if self.clamp else v)
        new += [dr.zeros(m.Float, n)] * (self.PL - C)
        out = dr.empty(m.Float, n * self.PL)
        dr.scatter(out, m.ArrayXf(new), texel)
        dr.eval(out)
        if layer == "F":
            self.Fb = out
        else:
            self.Gb = out

    # ------------------------------------------------------------------ operator access (tests)
    def forward(self, front, rear) -> np.ndarray:
        """R = (1/T) Σ_t F_t G_t for every ray on the device ``(N, H, W, 3)`` float32 (0 off W)."""
        dr, m, T = self.dr, self.m, self.T
        self.upload_layers(front, rear)
        idx, tx, ty, n = self._ray_coords()
        fs = self._bilinear(self.Fb, "F", tx, ty, n)
        gs = self._bilinear(self.Gb, "G", tx, ty, n)
        R = []
        for c in range(3):
            acc = fs[c] * gs[c]
            for t in range(1, T):
                acc = dr.fma(fs[3 * t + c], gs[3 * t + c], acc)
            R.append(acc * (1.0 / T) * self.w)
        R = m.ArrayXf(R)
        dr.eval(R)
        return np.stack([R[c].numpy() for c in range(3)], -1).reshape(self.N, self.H, self.W, 3)

    def adjoint(self, layer: str, Y, other) -> np.ndarray:
        """``A_Xᵀ Y`` for fixed ``other`` layer (``layer`` "F" or "G"), via the gather kernel.

        ``Y`` is ``(N, H, W, 3)``; returns ``(T, H, W, 3)`` float32 (weights W applied).
        """
        dr, m = self.dr, self.m
        zeros = np.zeros_like(other)
        if layer == "F":
            self.upload_layers(zeros, other)
        else:
            self.upload_layers(other, zeros)
        saved = self.yn
        Yw = self.mask.reshape(-1, 1) * np.asarray(Y, np.float32).reshape(-1, 3) / self.T
        self.yn = self._f32(np.concatenate([Yw, np.zeros((Yw.shape[0], 1), np.float32)], axis=1))
        try:
            ray = self.sample_pass("G" if layer == "F" else "F")
            q = dr.arange(m.UInt32, self.HW)
            num, _, texel = self._adjoint_sums(layer, ray, q)
            out = m.ArrayXf(num)
            dr.eval(out, texel)
        finally:
            self.yn = saved
        flat = np.empty((self.HW, self.C), np.float32)                       # (HW, 3T)
        flat[texel.numpy()] = np.stack([out[c].numpy() for c in range(self.C)], -1)
        return np.moveaxis(flat.reshape(self.H, self.W, self.T, 3), 2, 0)

    # ------------------------------------------------------------------ driver
    def _energy(self, packets, e, ep):
        """Evaluate ``packets`` and reduce the energy (and PSNR) terms, in the same kernel.

        With ``fused_energy`` the per-ray terms are summed in float64 by a local (per-vector)
        reduction and one atomic per vector into a 2-element buffer inside the ray pass;
        otherwise they are stored and summed by ``dr.sum``.
        """
        dr, m = self.dr, self.m
        if not self.fused_energy:
            dr.eval(packets)
            return self._reduce(e, ep)
        acc = dr.zeros(m.Float64, 2)                   # float64 partial sums: no drift with size
        dr.scatter_reduce(dr.ReduceOp.Add, acc, m.Float64(e), m.UInt32(0), mode=dr.ReduceMode.Local)
        if ep is not None:
            dr.scatter_reduce(dr.ReduceOp.Add, acc, m.Float64(ep), m.UInt32(1), mode=dr.ReduceMode.Local)
        dr.eval(packets, acc)
        a = acc.numpy().astype(np.float64)
        return 0.5 * float(a[0]), (float(a[1]) if ep is not None else None)

    def _reduce(self, e, ep):
        dr = self.dr
        if ep is None:
            dr.eval(e)
            return 0.5 * float(dr.sum(e)[0]), None
        dr.eval(e, ep)
        return 0.5 * float(dr.sum(e)[0]), float(dr.sum(ep)[0])

    def _psnr(self, sq):
        if sq is None:
            return None
        mse = sq / max(3 * self.n_constrained, 1)
        return float("inf") if mse <= 0 else float(10.0 * math.log10(1.0 / mse))

    def _energy_acc(self, e, ep):
        """Float64 sums of the per-ray energy / PSNR terms into a 2-element device buffer."""
        dr, m = self.dr, self.m
        acc = dr.zeros(m.Float64, 2)
        dr.scatter_reduce(dr.ReduceOp.Add, acc, m.Float64(e), m.UInt32(0), mode=dr.ReduceMode.Local)
        if ep is not None:
            dr.scatter_reduce(dr.ReduceOp.Add, acc, m.Float64(ep), m.UInt32(1), mode=dr.ReduceMode.Local)
        return acc

    def _consts(self) -> dict:
        """Every device array the kernels read besides the layers (inputs of the frozen step)."""
        # the Python-level kernel parameters go in too, so a change re-traces the frozen step
        static = tuple(sorted((k, v) for k, v in self.tab.items() if k.startswith("K")))
        static += (("branch_extra", bool(self.branch_extra)), ("psnr", bool(self.psnr)),
                   ("eps", self.eps), ("clamp", self.clamp))
        return {"tab": {k: v for k, v in self.tab.items() if not k.startswith("K")}, "yn": self.yn,
                "BL": self.BL, "w": self.w, "gain": self.gain, "invb2": self.invb2, "static": static}

    def _bind(self, consts: dict) -> None:
        self.tab.update(consts["tab"])
        self.yn, self.BL, self.w = consts["yn"], consts["BL"], consts["w"]
        self.gain, self.invb2 = consts["gain"], consts["invb2"]

    def _step(self, consts, Fb, Gb, Fs):
        """One iteration from layers (Fb, Gb) and the front samples Fs of the current state.

        Returns the new layers, the new front samples and the energy sums of the *input* state.
        """
        # inside dr.freeze the arguments are recording-local variables: bind them for the
        # kernels and restore the outer ones afterwards, so none leaks out of the recording
        saved = (dict(self.tab), self._consts(), self.Fb, self.Gb)
        try:
            self._bind(consts)
            self.Fb, self.Gb = Fb, Gb
            Gs, e, ep = self.ray_pass("G", Fs)
            acc = self._energy_acc(e, ep)
            self.dr.eval(Gs, acc)
            self.texel_pass("F", Gs)
            Fs, _, _ = self.ray_pass("F", Gs)
            self.dr.eval(Fs)
            self.texel_pass("G", Fs)
            out = (self.Fb, self.Gb, Fs, acc)
        finally:
            self.tab = saved[0]
            self._bind(saved[1])
            self.Fb, self.Gb = saved[2], saved[3]
        return out

    def iterate(self, iterations: int, callback=None):
        """Run ``iterations`` iterations from the uploaded layers; returns (e0, history).

        With ``use_freeze`` (class attribute) the iteration is a ``dr.freeze`` function: traced
        and recorded, then replayed without Python tracing. The geometry and targets are inputs
        of the recording and the Python-level kernel parameters (tap counts, flags) part of its
        key, so new eyes or targets give correct results; with Dr.Jit 1.5 a new core or new
        tables (:meth:`set_geometry`) are recorded anew (twice: the first dry run of a fresh
        recording fails and re-records), after which every call replays.

        The step that computes iteration ``k`` also returns the energy of the state before it,
        so the energy of iteration ``k`` is known one step later (the last one from an extra
        ray pass). ``seconds`` of iteration ``k`` is the wall time of the step computing it
        (iteration 1 also includes the initial sample pass, the last one the final energy
        pass), so the entries sum to the wall time of the call.
        """
        dr = self.dr
        if self.use_freeze:
            if self._frozen is None:
                # the frozen function reaches the core through a weak reference: no reference
                # cycle, so it is freed with the core by reference counting, never by the GC
                self._frozen = dr.freeze(_weak_step(weakref.ref(self)))
            step = self._frozen
        else:
            step = self._step
        t0 = time.perf_counter()
        Fs = self.sample_pass("F")
        hist = []
        e0 = None
        step_seconds = 0.0                       # wall time of the step computing iteration `it`
        for it in range(iterations + 1):
            if it < iterations:
                with _gc_paused():
                    Fb, Gb, Fs_new, acc = step(self._consts(), self.Fb, self.Gb, Fs)
                a = acc.numpy()                               # energy of the state before step
                E, sq = 0.5 * float(a[0]), (float(a[1]) if self.psnr else None)
            else:
                Gs, e, ep = self.ray_pass("G", Fs)          # energy of the final state
                E, sq = self._energy(Gs, e, ep)
            dr.sync_thread()
            t1 = time.perf_counter()
            if it == 0:
                e0 = E
            else:
                # the step just run computed iteration it + 1; iteration it was the previous one
                seconds = step_seconds + (t1 - t0 if it == iterations else 0.0)
                entry = {"iteration": it, "energy": E, "psnr_db": self._psnr(sq), "seconds": seconds}
                hist.append(entry)
                if callback is not None:
                    callback(entry)
            if it < iterations:
                step_seconds = t1 - t0
                self.Fb, self.Gb, Fs = Fb, Gb, Fs_new
            t0 = time.perf_counter()
        return e0, hist


def _weak_step(core_ref):
    """A plain function calling ``core._step`` through a weak reference (for ``dr.freeze``)."""
    def step(consts, Fb, Gb, Fs):
        return core_ref()._step(consts, Fb, Gb, Fs)
    return step


@contextlib.contextmanager
def _gc_paused():
    """No Python garbage collection while a frozen function records or replays.

    A collection inside a ``dr.freeze`` recording may free an unrelated Dr.Jit array that wraps
    host memory; its release callback cannot be recorded and Dr.Jit 1.5 aborts the process
    (``RecordThreadState::enqueue_host_func(): this function cannot be recorded``).
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def run(prob: Problem, *, backend=None, callback=None, history_psnr=True) -> FactorizeResult:
    """Factorize ``prob`` with the exact method."""
    core = ExactCore(prob, backend, history_psnr=history_psnr)
    core.upload_layers(prob.front0, prob.rear0)
    e0, hist = core.iterate(prob.iterations, callback)
    front, rear = core.download_layers()
    return FactorizeResult(masks=_masks(prob, front, rear, "exact"), history=hist, initial_energy=e0,
                           method="exact", backend=core.backend,
                           unclamped=None if prob.clamp else (front, rear))


def _masks(prob: Problem, front, rear, method: str) -> Masks:
    front = np.clip(front, 0.0, 1.0) if not prob.clamp else front
    rear = np.clip(rear, 0.0, 1.0) if not prob.clamp else rear
    beta = prob.beta_scalar if prob.beta_scalar is not None else float(np.mean(prob.beta))
    extra = {"beta_per_ray": prob.beta_scalar is None}
    return Masks(front=front, rear=rear, display=prob.display, eyes=prob.eyes, beta=beta,
                 method=method, iterations=prob.iterations, extra=extra)
