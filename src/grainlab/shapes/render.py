"""Pictures (PNG, matplotlib's Agg canvas, no display needed) of rounded convex polyhedra.

``render(shape, path)``                                   one panel
``render_roundings(shape, path, (0.0001, 0.01, 0.5))``    the shape at several relative roundings (a row of
                                                          Fig. 9; each panel ``shape.with_rounding(r)``)
``render_group(shapes, path)``                            several shapes side by side (e.g. Group 1)
``render_grid(rows, path)``                               rows of panels (Fig. 9: P1, P2, P3 × 3 roundings)

Every panel shows its body in its principal frame (L1 along the screen's horizontal, looked at obliquely
from the L3 side), orthographic, flat-shaded, with the same length scale in all panels of a picture (unit
volume-equivalent radius, so the panels compare as the shapes do in a sample), and a title with the name,
the relative rounding, L1/L2 and ψ (Eq. 10) of the exact rounded body.

For display only, the rounded body core ⊕ B(r) is approximated by the convex hull of the core vertices each
offset by the points of a small Fibonacci sphere of radius r (12 to 64 points: its faces are flat, its
edges and corners slightly faceted); where r is below 0.2 % of the body's size the sweep is under a pixel
and the core itself is drawn, with its facet edges. Since the body is convex, the faces turned towards the
viewer never overlap in projection, so they are drawn without depth sorting (fast: well under a second a
panel).
"""

from __future__ import annotations

import math

import numpy as np

VIEW_AZIMUTH = -75.0  # degrees, about the L3 axis, from the L1 axis
VIEW_ELEVATION = 50.0  # degrees above the L1–L2 plane
COLOUR = np.array([0.80, 0.68, 0.45])  # sand
ROUNDINGS = (0.0001, 0.01, 0.5)  # Fig. 9


def _camera():
    az, el = math.radians(VIEW_AZIMUTH), math.radians(VIEW_ELEVATION)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])  # towards the viewer
    right = np.cross([0.0, 0.0, 1.0], d)
    right /= np.linalg.norm(right)
    up = np.cross(d, right)
    light = d + 0.6 * up - 0.5 * right
    return d, right, up, light / np.linalg.norm(light)


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors [n, 3]."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    rho = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def display_mesh(shape) -> tuple[np.ndarray, np.ndarray, bool]:
    """(vertices, triangles, is_core) drawn for ``shape``: the core, or the hull of the core vertices offset
    by a small sphere of radius ``shape.rounding`` (see the module docstring)."""
    from grainlab.shapes.table import hull

    v = np.asarray(shape.verts, dtype=np.float64)
    r = float(shape.rounding)
    if r < 0.002 * float(np.ptp(v, axis=0).max()):
        return v, np.asarray(shape.tris), True
    n = int(np.clip(4000 // v.shape[0], 12, 64))
    pts = (v[:, None, :] + r * fibonacci_sphere(n)[None, :, :]).reshape(-1, 3)
    hv, ht = hull(pts)
    return hv, ht, False


def _panel(ax, shape, extent):
    from matplotlib.collections import PolyCollection

    d, right, up, light = _camera()
    v, t, core = display_mesh(shape)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    front = n @ d > 0
    xy = np.stack([v @ right, v @ up], axis=1)[t[front]]  # [f, 3, 2]
    shade = 0.35 + 0.65 * np.clip(n[front] @ light, 0.0, 1.0)
    colours = np.clip(shade[:, None] * COLOUR[None, :], 0, 1)
    edge = (colours * 0.75) if core else colours
    ax.add_collection(PolyCollection(xy, facecolors=colours, edgecolors=edge, linewidths=0.3 if core else 0.15,
                                     antialiaseds=True))
    ax.set_xlim(-extent[0], extent[0])
    ax.set_ylim(-extent[1], extent[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)
    title = (f"{shape.name or 'shape'}\nr = {shape.rounding:g}   L1/L2 = {shape.aspect_ratio:.2f}   "
             f"ψ = {shape.sphericity:.3f}")
    ax.set_title(title, fontsize=8)


def render_grid(rows, path, dpi: int = 110) -> None:
    """Rows of shapes (a list of lists of Polyhedron), one panel each, the same scale everywhere, as PNG to
    ``path`` (a file name or a binary file object)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [list(r) for r in rows]
    if not rows or not all(rows):
        raise ValueError("render: no shape to draw")
    ncol = max(len(r) for r in rows)
    _, right, up, _ = _camera()
    ex = 1.04 * max(float(np.abs(s.verts @ right).max() + s.rounding) for r in rows for s in r)
    ey = 1.04 * max(float(np.abs(s.verts @ up).max() + s.rounding) for r in rows for s in r)
    fig = Figure(figsize=(3.0 * ncol, (3.0 * ey / ex + 0.7) * len(rows)))
    FigureCanvasAgg(fig)
    for i, r in enumerate(rows):
        for j, s in enumerate(r):
            _panel(fig.add_subplot(len(rows), ncol, i * ncol + j + 1), s, (ex, ey))
    fig.tight_layout(pad=0.4)
    fig.savefig(path if hasattr(path, "write") else str(path), dpi=dpi, format="png")  # a path or a file object


def render(shape, path) -> None:
    """One PNG of the rounded ``shape``."""
    render_grid([[shape]], path)


def render_roundings(shape, path, roundings=ROUNDINGS) -> None:
    """``shape`` at each relative rounding (Fig. 9's 0.0001, 0.01, 0.5 by default), one panel each."""
    render_grid([[shape if r == shape.rounding else shape.with_rounding(r) for r in roundings]], path)


def render_group(shapes, path) -> None:
    """Several shapes side by side, at their own roundings."""
    render_grid([list(shapes)], path)
