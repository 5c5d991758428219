"""Particle size distributions: grading curves (percent passing by mass) turned into sphere radii.

A grading CSV has the header ``diameter_mm,percent_passing`` and rows of a sieve curve (any order;
the curve must rise from 0 % below the finest grain to 100 % at the coarsest). Diameters are
sampled so that the *mass* of each size class matches the curve: the number density is the mass
density over d³. Absolute sizes do not matter to the mechanics (Eq. 3): the sample is rescaled to
the box after preparation.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .results import read_csv_rows


def read_grading(path) -> tuple[np.ndarray, np.ndarray]:
    """(diameter m, fraction passing 0..1) sorted by diameter; ``ValueError`` naming file, row and problem."""
    path = Path(path)
    rows = read_csv_rows(path, "psd")
    if not rows or not {"diameter_mm", "percent_passing"} <= set(rows[0]):
        raise ValueError(f"psd {str(path)!r}: needs the header diameter_mm,percent_passing")
    d, passing = [], []
    for k, r in enumerate(rows, start=2):
        try:
            dk, pk = float(r["diameter_mm"]), float(r["percent_passing"])
        except (TypeError, ValueError):
            raise ValueError(f"psd {str(path)!r}: row {k}: {r['diameter_mm']!r}, {r['percent_passing']!r} "
                             "are not two numbers") from None
        if not (math.isfinite(dk) and dk > 0):
            raise ValueError(f"psd {str(path)!r}: row {k}: diameter_mm = {r['diameter_mm']!r}, must be > 0")
        if not (math.isfinite(pk) and 0.0 <= pk <= 100.0):
            raise ValueError(f"psd {str(path)!r}: row {k}: percent_passing = {r['percent_passing']!r}, "
                             "must be in [0, 100]")
        d.append(dk * 1e-3)
        passing.append(pk / 100.0)
    d, passing = np.array(d), np.array(passing)
    order = np.argsort(d)
    d, passing = d[order], passing[order]
    if np.any(np.diff(d) == 0) or np.any(np.diff(passing) < 0):
        raise ValueError(f"psd {str(path)!r}: percent_passing must rise with diameter_mm, one row per diameter")
    if passing[0] > 0.0 or passing[-1] < 1.0:
        raise ValueError(f"psd {str(path)!r}: the curve must go from 0 % to 100 % passing "
                         f"(it goes from {100 * passing[0]:g} % to {100 * passing[-1]:g} %)")
    return d, passing


def sample_diameters(d: np.ndarray, passing: np.ndarray, n: int, rng: np.random.Generator,
                     resolution: int = 2000) -> np.ndarray:
    """``n`` diameters (m) whose mass distribution follows the curve (linear in log d between points)."""
    grid = np.exp(np.linspace(np.log(d[0]), np.log(d[-1]), resolution + 1))
    mass_cdf = np.interp(np.log(grid), np.log(d), passing)
    mids = np.sqrt(grid[1:] * grid[:-1])
    count = np.diff(mass_cdf) / mids**3  # number ∝ mass / d³ in each class
    cdf = np.concatenate([[0.0], np.cumsum(count)])
    cdf /= cdf[-1]
    u = rng.uniform(0.0, 1.0, n)
    return np.exp(np.interp(u, cdf, np.log(grid)))


def mass_passing(diameters: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Fraction of the mass (spheres, equal density) finer than each size in ``at``."""
    m = diameters**3
    order = np.argsort(diameters)
    cum = np.cumsum(m[order]) / m.sum()
    return np.interp(at, diameters[order], cum, left=0.0, right=1.0)
