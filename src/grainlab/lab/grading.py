"""Particle size distributions: grading curves (percent passing by mass) turned into sphere radii.

A grading is named by ``psd``:

- ``toyoura`` (the sphere presets' default): the Toyoura sand sieve curve of Yang & Sze (2011),
  Géotechnique 61(1) 59–73 (D50 0.20 mm, C_U 1.29, 0.10–0.50 mm), shipped in ``data/``. The paper's
  own curve (Fig. 4, after Dong et al. 2016, C_U = 1.7) is not published as numbers.
- ``uniform-R``: diameters uniform (by number) between d and R·d, e.g. ``uniform-1.7`` (grainlab's
  grading before the Toyoura curve was built in).
- a CSV file with the header ``diameter_mm,percent_passing`` and rows of a sieve curve (any order,
  ``#`` lines are comments; the curve must rise from 0 % below the finest grain to 100 % at the
  coarsest).

Diameters are sampled so that the *mass* of each size class matches the curve: the number density
is the mass density over d³. Absolute sizes do not matter to the mechanics (Eq. 3): the sample is
rescaled to the box after preparation, which is why :func:`check_fits` judges a grading by the grains
it gives in the box.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grainlab.io.results import read_csv_rows

DATA = Path(__file__).parents[1] / "data"  # grainlab/data
BUILTIN = {"toyoura": DATA / "toyoura-grading.csv"}
UNIFORM = "uniform-"
UNIFORM_RANGE = (1.0, 10.0)  # allowed R of uniform-R
MIN_ACROSS = 2.5  # the box's shortest side must hold this many of the largest grains
MAX_SIZE_RATIO = 10.0  # largest over smallest sampled diameter: dt follows the smallest, cells the largest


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


def is_file(spec: str) -> bool:
    """Whether ``psd`` names a grading file (not a built-in grading or ``uniform-R``)."""
    return spec not in BUILTIN and not spec.startswith(UNIFORM)


def _uniform_ratio(spec: str) -> float:
    lo, hi = UNIFORM_RANGE
    try:
        ratio = float(spec[len(UNIFORM):])
    except ValueError:
        ratio = math.nan
    if not (math.isfinite(ratio) and lo <= ratio <= hi):
        raise ValueError(f"psd = {spec!r}: uniform-R needs a size ratio R in [{lo:g}, {hi:g}], e.g. uniform-1.7")
    return ratio


def check_spec(spec: str) -> None:
    """``ValueError`` (one line) unless ``psd`` names a built-in grading, a valid uniform-R or a readable,
    valid grading file."""
    if spec in BUILTIN:
        return
    if spec.startswith(UNIFORM):
        _uniform_ratio(spec)
        return
    if not Path(spec).is_file():
        raise ValueError(f"psd = {spec!r}: no built-in grading and no such file; built-in: "
                         f"{', '.join(BUILTIN)}, uniform-R (R in [{UNIFORM_RANGE[0]:g}, {UNIFORM_RANGE[1]:g}], e.g. "
                         "uniform-1.7), or a CSV file diameter_mm,percent_passing")
    read_grading(spec)


def diameters(spec: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` sphere diameters (m; their scale is arbitrary until the sample is fitted to its box) for the
    grading ``spec`` (see the module docstring)."""
    if spec.startswith(UNIFORM) and spec not in BUILTIN:
        from grainlab.lab.packing import uniform_radii

        return 2.0 * uniform_radii(n, 1e-3, _uniform_ratio(spec), rng)  # radii bit-identical to grainlab 0.1
    d, passing = read_grading(BUILTIN.get(spec, spec))
    return sample_diameters(d, passing, n, rng)


def check_fits(spec: str, sizes: np.ndarray, porosity: float, box) -> None:
    """``ValueError`` if the grading gives grains that do not make a sample of this box: fewer than
    :data:`MIN_ACROSS` of the largest grains across the shortest side once the solids fill the box at
    ``porosity`` (too narrow or too coarse for N), or a size ratio above :data:`MAX_SIZE_RATIO` (too
    wide: the time step follows the smallest grain, the neighbour cells the largest)."""
    ratio = float(sizes.max() / sizes.min())
    if ratio > MAX_SIZE_RATIO:
        raise ValueError(f"psd = {spec!r}: too wide; its {sizes.size} sampled grains span a size ratio of "
                         f"{ratio:.3g}, allowed [1, {MAX_SIZE_RATIO:g}] (the time step follows the smallest grain "
                         "and the neighbour search the largest)")
    solids = (1.0 - porosity) * float(np.prod(box))
    scale = (solids / float((math.pi / 6.0 * sizes**3).sum())) ** (1.0 / 3.0)
    across = min(box) / (scale * float(sizes.max()))
    if across < MIN_ACROSS:
        raise ValueError(f"psd = {spec!r}: too coarse for n = {sizes.size} grains in the "
                         f"{' x '.join(f'{1e3 * b:g}' for b in box)} mm box: its largest grain "
                         f"({1e3 * scale * float(sizes.max()):.3g} mm) fits {across:.2f} times across the "
                         f"shortest side, at least {MIN_ACROSS:g} needed; use more grains (--n) or a narrower grading")
