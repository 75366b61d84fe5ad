"""Drive calibration: transmittance ↔ panel drive level.

Masks are transmittances in [0, 1]; a panel takes integer drive levels ``0 .. 2^bits − 1``. A
:class:`DriveCalibration` holds the panel's measured or simulated response — the transmittance
produced by each drive level — and inverts it so that a mask value produces the intended
transmittance. The hardware driver (``lfsim.driver``) and the stack simulator (``lfsim.stack``)
both use it; the stack builds one from its physical panel model
(``lfsim.stack.panel_calibration``).

Convention: ``response`` is a non-decreasing ``(K,)`` array of relative transmittance for
``K = 2^bits`` equally spaced drive levels, normalised so that ``response[-1] == 1`` (the
panel's white). A response that is not monotone (TN grey-level inversion off-axis) cannot be
inverted and is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["DriveCalibration"]


@dataclass(frozen=True)
class DriveCalibration:
    """Monotone panel response and its inverse.

    Parameters
    ----------
    response : (K,) float
        Relative transmittance at drive levels ``0 .. K−1`` (K = 2^bit_depth), non-decreasing,
        ``response[-1] == 1``. ``response[0]`` is the black level (1 / contrast).
    bit_depth : int
        Bits per channel of the panel input.
    name : str
        Where the calibration came from ("gamma 2.2", "tn on-axis", a measurement file, ...).
    min_level : int
        Darkest level the inverse may use (the *envelope start*). Off-axis a TN panel's darkest
        reachable state is often an intermediate drive, not level 0 (dark-end grey inversion);
        the calibration then starts there: transmittance 0 drives ``min_level`` and no level
        below it is ever chosen (``response`` below it is flat at ``response[min_level]``).
    """

    response: np.ndarray
    bit_depth: int = 8
    name: str = field(default="custom")
    min_level: int = 0

    def __post_init__(self):
        r = np.asarray(self.response, dtype=np.float64).reshape(-1)
        if r.size != 2 ** self.bit_depth:
            raise ValueError(f"calibration '{self.name}': response has {r.size} entries, "
                             f"expected 2^{self.bit_depth} = {2 ** self.bit_depth}")
        if not np.all(np.isfinite(r)) or r.min() < 0:
            raise ValueError(f"calibration '{self.name}': response must be finite and >= 0")
        if np.any(np.diff(r) < 0):
            k = int(np.nonzero(np.diff(r) < 0)[0][0])
            raise ValueError(f"calibration '{self.name}': response decreases between levels {k} and {k + 1} "
                             "(grey-level inversion cannot be calibrated away)")
        if r[-1] <= 0:
            raise ValueError(f"calibration '{self.name}': white level must be > 0")
        if int(self.min_level) != self.min_level or not (0 <= self.min_level < r.size):
            raise ValueError(f"calibration '{self.name}': min_level must be an integer in [0, {r.size - 1}], "
                             f"got {self.min_level!r}")
        object.__setattr__(self, "min_level", int(self.min_level))
        object.__setattr__(self, "response", r / r[-1])

    # ------------------------------------------------------------------ constructors
    @classmethod
    def gamma(cls, gamma: float = 2.2, bit_depth: int = 8, black_level: float = 0.0) -> "DriveCalibration":
        """A power-law panel ``T = b + (1 − b)·(level / max)^γ`` (sRGB-like monitors: γ ≈ 2.2)."""
        if not (gamma > 0 and 0 <= black_level < 1):
            raise ValueError(f"gamma must be > 0 and black_level in [0, 1), got {gamma}, {black_level}")
        x = np.linspace(0.0, 1.0, 2 ** bit_depth)
        return cls(black_level + (1 - black_level) * x ** gamma, bit_depth, f"gamma {gamma:g}")

    @classmethod
    def linear(cls, bit_depth: int = 8) -> "DriveCalibration":
        """Drive level proportional to transmittance (an ideal linear modulator)."""
        return cls(np.linspace(0.0, 1.0, 2 ** bit_depth), bit_depth, "linear")

    # ------------------------------------------------------------------ conversion
    @property
    def max_level(self) -> int:
        return 2 ** self.bit_depth - 1

    @property
    def dtype(self):
        return np.uint8 if self.bit_depth <= 8 else np.uint16

    def drive_levels(self, transmittance) -> np.ndarray:
        """Integer drive levels whose response is nearest to ``transmittance`` (any shape).

        Values below the black level map to the darkest usable level (:attr:`min_level`, 0
        unless the response inverts at the dark end); values are clipped to [0, 1] first.
        """
        t = np.clip(np.asarray(transmittance, dtype=np.float64), 0.0, 1.0)
        r = self.response
        hi = np.clip(np.searchsorted(r, t, side="left"), 1, r.size - 1)
        lo = hi - 1
        pick = np.where(np.abs(r[lo] - t) <= np.abs(r[hi] - t), lo, hi)
        return np.maximum(pick, self.min_level).astype(self.dtype)

    def transmittance(self, levels) -> np.ndarray:
        """Relative transmittance produced by integer drive ``levels`` (float32, same shape)."""
        lv = np.asarray(levels)
        if lv.size and (lv.min() < 0 or lv.max() > self.max_level):
            raise ValueError(f"drive levels must lie in [0, {self.max_level}], got [{lv.min()}, {lv.max()}]")
        return self.response[lv.astype(np.int64)].astype(np.float32)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        return {"name": self.name, "bit_depth": self.bit_depth, "min_level": self.min_level,
                "response": self.response.tolist()}

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "calibration") -> "DriveCalibration":
        try:
            return cls(np.asarray(d["response"], dtype=np.float64), int(d["bit_depth"]), str(d.get("name", source)),
                       int(d.get("min_level", 0)))
        except KeyError as exc:
            raise ValueError(f"{source}: missing field {exc.args[0]!r}") from None
