"""The paper's three Toyoura sand grain shapes P1, P2, P3 (Mohamed et al. 2021, Section 2.3, Tables 1 and 2).

The paper traces three grains of a micrograph (Fig. 2, not available here) and builds convex polyhedra from
them with L3 = 0.75 L2. This module replaces the micrograph by three seeded synthetic outlines with the
micrograph's aspect ratios and lifts them the same way (:func:`grainlab.shapes.outline.lift`):

========  ===============  =================  =================  ==========================
particle  2D outline L1/L2  Group 1 3D L1/L2   Group 2 3D L1/L2   vertices / facets (Table 2)
========  ===============  =================  =================  ==========================
P1        2.3              2.3                1.6                128 / 252
P2        1.59             1.59               1.1                78 / 152
P3        1.86             1.85               1.3                203 / 402
========  ===============  =================  =================  ==========================

Outline (:func:`outline`): a closed curve r(θ) = 1 + Σ_{k=2..7} a_k cos(kθ + φ_k) with random phases and
amplitudes a_k = 0.2 u_k / k² (u_k uniform in [0.5, 1]), 360 points, made convex (its hull), then cut flat
by a few random chords (depth 3–10 % of the radius; sharp corners and straight facets, as on the angular
Toyoura grains), put in its principal frame and stretched along x to the exact 2D aspect ratio.

Group 1 (:func:`build`): the outline stretched along x by a factor found iteratively (the decimation moves
the 3D ratio slightly off the outline's) so that the final rounded polyhedron's L1/L2 (its descriptors)
is the Group 1 value to 10⁻⁵, lifted with the Table 2 vertex budget. Group 2: the Group 1 core scaled along
its L1 axis (the principal axis of least inertia) until L1/L2 is the Group 2 value, "reducing the length of
the larger principal dimension L1 while keeping the length of the two other principal dimensions
constant" (Section 2.3). Every shape is stored at unit scale (volume-equivalent radius 1), so a Group 2 file
has L2 and L3 larger by 1 / s than Group 1's, s = (meta ``group1_x_scale``)^(1/3) the ratio of their
volume-equivalent radii at equal L2 and L3.

Shipped files: ``grainlab/data/shapes/toyoura-g{1,2}-P{1,2,3}.json`` (relative rounding 0.0001, Table 5),
read by :func:`load` and :func:`group`; :func:`build` regenerates them bit for bit
(``python -m grainlab.shapes.toyoura [DIR]``).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from grainlab.shapes import outline as _outline

ROUNDING = 0.0001  # Table 5, Sets 1 and 2
L3_OVER_L2 = 0.75  # Section 2.3
AR_TOL = 1e-5  # the iterations stop when the 3D aspect ratio is this close to the target


@dataclass(frozen=True)
class Spec:
    particle: str
    seed: int
    ar_2d: float  # Table 1, "2D-image from Fig. 2"
    ar_group1: float  # Table 1, "3D-DEM Group 1"
    ar_group2: float  # Table 1, "3D-DEM Group 2"
    n_vertices: int  # Table 2
    n_facets: int  # Table 2
    n_cuts: int  # flat facets cut into the outline


SPECS = {
    "P1": Spec("P1", 2021, 2.3, 2.3, 1.6, 128, 252, 5),
    "P2": Spec("P2", 2022, 1.59, 1.59, 1.1, 78, 152, 4),
    "P3": Spec("P3", 2023, 1.86, 1.85, 1.3, 203, 402, 6),
}
PARTICLES = tuple(SPECS)
GROUPS = (1, 2)
NAMES = tuple(f"toyoura-g{g}-{p}" for g in GROUPS for p in PARTICLES)
GENERATOR = ("seeded synthetic outline (the micrograph of Fig. 2 is not available): r(θ) = 1 + Σ_{k=2..7} "
             "a_k cos(kθ + φ_k), a_k = 0.2 u_k / k², convex hull, flat chord cuts of depth 3-10 %, stretched along "
             "its principal x axis to the 2D aspect ratio; lifted with grainlab.shapes.outline.lift (L3 = 0.75 L2, "
             "ellipsoidal profile); Group 1: outline x-scale iterated to the 3D aspect ratio; Group 2: Group 1 core "
             "scaled along L1")


def name(group: int, particle: str) -> str:
    return f"toyoura-g{group}-{particle}"


def _clip(poly, u, c):
    """Sutherland–Hodgman: the part of the convex polygon [n, 2] with u·x ≤ c."""
    out = []
    n = poly.shape[0]
    d = poly @ u - c
    for i in range(n):
        j = (i + 1) % n
        if d[i] <= 0:
            out.append(poly[i])
        if (d[i] < 0 < d[j]) or (d[j] < 0 < d[i]):
            t = d[i] / (d[i] - d[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out)


def outline(particle: str) -> np.ndarray:
    """The seeded synthetic 2D outline [n, 2] of ``particle`` (P1, P2, P3), counter-clockwise, in its
    principal frame, with L1/L2 = the micrograph's value (Table 1) to rounding; see the module docstring."""
    spec = SPECS[particle]
    rng = np.random.default_rng(spec.seed)
    theta = 2 * np.pi * np.arange(360) / 360
    r = np.ones_like(theta)
    for k in range(2, 8):
        amp, phase = 0.20 * rng.uniform(0.5, 1.0) / k**2, rng.uniform(0, 2 * np.pi)
        r += amp * np.cos(k * theta + phase)
    poly = _outline.hull_2d(np.column_stack([r * np.cos(theta), r * np.sin(theta)]))
    for _ in range(spec.n_cuts):
        a = rng.uniform(0, 2 * np.pi)
        u = np.array([math.cos(a), math.sin(a)])
        poly = _clip(poly, u, float((poly @ u).max()) - rng.uniform(0.03, 0.10))
    poly = _outline.validate(_outline.align(poly), f"outline {particle}")
    L1x, L2y = np.ptp(poly, axis=0)
    poly = _outline.scale_x(poly, spec.ar_2d * L2y / L1x)  # along a principal axis: the axes stay principal
    return poly


def _group1(spec: Spec, version: str):
    from grainlab.shapes.polyhedron import polyhedron

    poly = outline(spec.particle)
    levels = _outline.lift_levels(poly, L3_OVER_L2, spec.n_vertices)
    meta = dict(group=1, particle=spec.particle, target_aspect_ratio=spec.ar_group1, micrograph_aspect_ratio=spec.ar_2d,
                outline=poly.tolist(), outline_aspect_ratio=_outline.aspect_ratio_2d(poly), seed=spec.seed,
                l3_over_l2=L3_OVER_L2, levels=levels, table2_vertices=spec.n_vertices, table2_facets=spec.n_facets,
                generator=GENERATOR, grainlab_version=version,
                source="Mohamed et al. 2021, Section 2.3, Tables 1 and 2 (synthetic outline)")
    f, shape = 1.0, None
    for _ in range(40):
        pts = _outline.lift(_outline.scale_x(poly, f), L3_OVER_L2, spec.n_vertices, seed=spec.seed, levels=levels)
        shape = polyhedron(pts, ROUNDING, name=name(1, spec.particle), meta={**meta, "outline_x_scale": f})
        err = shape.aspect_ratio / spec.ar_group1
        if abs(shape.aspect_ratio - spec.ar_group1) < AR_TOL:
            break
        f /= err
    return shape


def _group2(spec: Spec, g1, version: str):
    from grainlab.shapes.polyhedron import polyhedron

    v = np.array(g1.verts)
    long_axis = int(np.argmax(np.ptp(v, axis=0)))  # the L1 axis of the principal frame
    meta = {**g1.meta, "group": 2, "target_aspect_ratio": spec.ar_group2, "group1_shape": g1.name,
            "grainlab_version": version}
    g, shape = spec.ar_group2 / g1.aspect_ratio, None
    for _ in range(40):
        w = v.copy()
        w[:, long_axis] *= g
        shape = polyhedron(w, ROUNDING, name=name(2, spec.particle), meta={**meta, "group1_x_scale": g})
        err = shape.aspect_ratio / spec.ar_group2
        if abs(shape.aspect_ratio - spec.ar_group2) < AR_TOL:
            break
        g /= err
    return shape


def generate(version: str | None = None) -> list:
    """The six shapes [g1-P1, g1-P2, g1-P3, g2-P1, g2-P2, g2-P3] built from scratch (see the module docstring);
    ``version`` is the grainlab version stamped in their meta (default: this one)."""
    if version is None:
        from grainlab import __version__ as version

    g1 = [_group1(SPECS[p], version) for p in PARTICLES]
    g2 = [_group2(SPECS[p], s, version) for p, s in zip(PARTICLES, g1)]
    return g1 + g2


def build(out_dir, version: str | None = None) -> list[Path]:
    """Regenerate the six shape files into ``out_dir`` (created if missing); returns their paths.

    Deterministic: the same code writes the same bytes (same sha256). The files record the grainlab
    version that made them (meta ``grainlab_version``); pass ``version`` to stamp another one, e.g. the
    shipped files' own, to check that this code still reproduces them after a version bump."""
    import os

    from grainlab.shapes import shapefile

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for shape in generate(version):
        path = out / f"{shape.name}.json"
        shapefile.save(shape, path)
        os.chmod(path, 0o644)  # package data: readable by all (the atomic save's temporary file is 0600)
        paths.append(path)
    return paths


def data_dir():
    """The folder of the shipped shape files (a Traversable of the installed package)."""
    return resources.files("grainlab") / "data" / "shapes"


def canonical_name(text: str) -> str:
    """``toyoura-g1-P1`` from ``toyoura-g1-P1``, ``g1-P1``, ``g1/P1``, ``1/P1`` or ``P1`` (Group 1), any case.
    ValueError for anything else."""
    t = str(text).strip()
    low = t.lower().removeprefix("toyoura-").removeprefix("toyoura/")
    group, particle = "1", low
    for sep in ("/", "-"):
        if sep in low:
            group, particle = low.split(sep, 1)
            break
    group = group.removeprefix("g").removeprefix("group")
    particle = particle.upper()
    if group not in ("1", "2") or particle not in SPECS:
        raise ValueError(f"shape {text!r}: not a built-in shape; built-in: {', '.join(NAMES)} (or g1/P1, P1, ...)")
    return name(int(group), particle)


def load(text: str):
    """The shipped shape ``text`` (see :func:`canonical_name`) as a Polyhedron (relative rounding 0.0001)."""
    from grainlab.shapes import shapefile

    key = canonical_name(text)
    with resources.as_file(data_dir() / f"{key}.json") as path:
        return shapefile.load(path)


def group(number: int, rounding: float = ROUNDING) -> list:
    """[P1, P2, P3] of Group ``number`` (1: Table 1's Group 1, 2: Group 2) at relative ``rounding``."""
    if number not in GROUPS:
        raise ValueError(f"group = {number!r}: must be 1 or 2 (Table 1)")
    shapes = [load(name(number, p)) for p in PARTICLES]
    return [s if s.rounding == rounding else s.with_rounding(rounding) for s in shapes]


def main(argv=None) -> int:
    """``python -m grainlab.shapes.toyoura [DIR]``: rebuild the shape files (default: the package's data)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(str(data_dir()))
    for path in build(out):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
