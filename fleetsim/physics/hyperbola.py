"""The rotated hyperbola MOVES uses for cumulative TVV (DELTA report IV.c, Equation 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleetsim.errors import FleetsimInputError, check_range


@dataclass(frozen=True)
class Hyperbola:
    """``y = (−(B·x + E) + sqrt((B·x + E)² − 4·C·(A·x² + D·x + F))) / (2·C)``, clamped at y >= 0.

    x is cumulative (equivalent) tank vapor generated [g], y cumulative tank vapor vented [g]. The
    positive root is taken, as MOVES evaluates it. A negative discriminant is treated as 0 under
    the root; :meth:`negative_discriminant` says where that happens so a fitter can report it.

    References
    ----------
    .. [1] DELTA report, section IV.c, Equation 2; Tables 6–8.
    .. [2] EPA MOVES5 default table cumTVVCoeffs.
    """

    A: float
    B: float
    C: float
    D: float
    E: float
    F: float
    name: str = field(default="", compare=False)
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        """Refuse non-finite coefficients."""
        for name in "ABCDEF":
            value = getattr(self, name)
            if isinstance(value, float) and math.isfinite(value):
                # A finite float (NumPy's too) passes check_range as it is, so it skips the
                # general check: the fits make thousands of these.
                object.__setattr__(self, name, float(value))
                continue
            value = check_range(name, value)
            if value.ndim:
                raise FleetsimInputError(f"{name}: must be one number, got {value.tolist()!r}")
            object.__setattr__(self, name, float(value))
        if self.C <= 0:
            # The positive root divides by 2C; MOVES' and the report's sets all have C > 0.
            raise FleetsimInputError(f"C: must be > 0, got {self.C:g} (C must be non-zero: it "
                                     "divides the positive root; every published set has C > 0)")

    @property
    def coefficients(self) -> tuple[float, float, float, float, float, float]:
        """(A, B, C, D, E, F)."""
        return (self.A, self.B, self.C, self.D, self.E, self.F)

    def discriminant(self, tvg_g):
        """``(B·x + E)² − 4·C·(A·x² + D·x + F)`` at ``tvg_g``."""
        x = np.asarray(tvg_g, dtype=float)
        bxe = self.B * x + self.E
        return bxe * bxe - 4.0 * self.C * (self.A * x * x + self.D * x + self.F)

    def negative_discriminant(self, tvg_g) -> np.ndarray:
        """Boolean mask of the x values where the discriminant is negative."""
        return self.discriminant(tvg_g) < 0

    def root(self, tvg_g) -> np.ndarray:
        """Return the positive root before the clamp at 0 [g] (MOVES blends these, then clamps)."""
        x = np.asarray(tvg_g, dtype=float)
        root = np.sqrt(np.maximum(self.discriminant(x), 0.0))
        return (-(self.B * x + self.E) + root) / (2.0 * self.C)

    def __call__(self, tvg_g):
        """Cumulative TVV [g] at cumulative TVG ``tvg_g`` [g]; broadcasts."""
        y = np.maximum(self.root(tvg_g), 0.0)
        return float(y) if y.ndim == 0 else y

    @property
    def slope(self) -> float:
        """Asymptotic slope m, the root of ``C·m² + B·m + A = 0`` that the positive branch takes.

        As x → ∞ the positive root behaves as ``x·(−B + sqrt(B² − 4·A·C)) / (2·C)``. Physically it
        is 1 (past saturation every extra gram vents); Table 6 gives 1.10 and Table 7 0.79. NaN if
        the hyperbola has no real asymptote.
        """
        disc = self.B * self.B - 4.0 * self.A * self.C
        if disc < 0:
            return float("nan")
        return (-self.B + np.sqrt(disc)) / (2.0 * self.C)


@dataclass(frozen=True)
class HyperbolaBlend:
    """A weighted sum of hyperbolas, as MOVES blends curves for the 1996–98 phase-in years.

    MOVES mixes the components' *unclamped* positive roots and clamps the sum:
    ``max(0, Σ wᵢ·rootᵢ(x))`` (its T3–T5 equations; shared/moves/README.md).
    """

    components: tuple[tuple[float, Hyperbola], ...]
    name: str = field(default="", compare=False)
    source: str = field(default="", compare=False)

    def __call__(self, tvg_g):
        """Return the blend's TVV [g] at X = ``tvg_g`` [g]: the clamped sum of the roots."""
        y = np.maximum(sum(w * h.root(tvg_g) for w, h in self.components), 0.0)
        return float(y) if np.ndim(y) == 0 else y

    @property
    def slope(self) -> float:
        """Return the blend's asymptotic slope dTVV/dX."""
        return float(sum(w * h.slope for w, h in self.components))
