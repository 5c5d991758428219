"""Figures of grainlab's rounded convex polyhedra (the paper's Toyoura shapes, Mohamed et al. 2021).

    python benchmarks/polyhedra/figures.py [--out docs/figures] [--sample FILE.npz]

writes into --out (PNG, 120 dpi, atomically):
  polyhedra-shapes.png        Groups 1 and 2, P1-P3, with L1/L2 and ψ (Fig. 2 / Table 1)
  polyhedra-rounding.png      Group 1 at relative roundings 0.0001, 0.01, 0.5 (Fig. 9)
  polyhedra-sphericity.png    ψ of each particle, and L1/L2 against ψ (Fig. 3)
  polyhedra-outline-lift.png  each Group 1 outline beside its lifted polyhedron, L1, L2, L3 marked
  polyhedra-sample.png        with --sample: the sample, polyhedra coloured by shape (Fig. 5)
and the descriptors the figures show into benchmarks/results/polyhedra/shapes.json.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from grainlab.io.results import write_atomic  # noqa: E402
from grainlab.shapes import toyoura  # noqa: E402
from grainlab.shapes.render import ROUNDINGS, _camera, _panel  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results" / "polyhedra"
GROUP_COLOURS = {1: "tab:blue", 2: "tab:orange"}
DPI = 120


def save(fig, path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
    print(path)


def extent(shapes, margin=1.06):
    """Half-widths (x, y) on screen that hold every shape of a figure: one length scale for all panels."""
    _, right, up, _ = _camera()
    ex = max(float(np.abs(s.verts @ right).max() + s.rounding) for s in shapes)
    ey = max(float(np.abs(s.verts @ up).max() + s.rounding) for s in shapes)
    return margin * ex, margin * ey


def label(s, rounding=False) -> str:
    r = f"r = {s.rounding:g}   " if rounding else ""
    return f"{r}L1/L2 = {s.aspect_ratio:.2f}   ψ = {s.sphericity:.3f}"


def shapes_figure(groups, path) -> None:
    ext = extent([s for g in groups.values() for s in g])
    fig, axes = plt.subplots(2, 3, figsize=(10, 2 * (3.3 * ext[1] / ext[0] + 0.6)),
                             layout="constrained")
    for row, (g, shapes) in zip(axes, groups.items()):
        for ax, s in zip(row, shapes):
            _panel(ax, s, ext)
            ax.set_title(f"Group {g}, {s.meta['particle']}  (Table 1: L1/L2 = {s.meta['target_aspect_ratio']:g})"
                         f"\n{label(s)}", fontsize=9)
    fig.suptitle("Toyoura polyhedra (unit volume-equivalent radius, relative rounding 0.0001, same scale)",
                 fontsize=10)
    save(fig, path)


def rounding_figure(group1, path) -> list:
    rows = [[s if r == s.rounding else s.with_rounding(r) for r in ROUNDINGS] for s in group1]
    ext = extent([s for r in rows for s in r])
    fig, axes = plt.subplots(3, 3, figsize=(10, 3 * (3.3 * ext[1] / ext[0] + 0.5)),
                             layout="constrained")
    for ax_row, row in zip(axes, rows):
        for ax, s in zip(ax_row, row):
            _panel(ax, s, ext)
            ax.set_title(f"Group 1, {s.meta['particle']}\n{label(s, rounding=True)}", fontsize=9)
    fig.suptitle("Relative rounding r = sweep radius / volume-equivalent radius (Fig. 9)", fontsize=10)
    save(fig, path)
    return [s for r in rows for s in r]


def sphericity_figure(groups, path) -> None:
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    x = np.arange(len(toyoura.PARTICLES))
    for k, (g, shapes) in enumerate(groups.items()):
        psi = [s.sphericity for s in shapes]
        bars = left.bar(x + (k - 0.5) * 0.38, psi, 0.38, color=GROUP_COLOURS[g], label=f"Group {g}")
        left.bar_label(bars, fmt="%.3f", fontsize=8, padding=2)
        ar = [s.aspect_ratio for s in shapes]
        right.plot(psi, ar, "o", ms=7, color=GROUP_COLOURS[g], label=f"Group {g}")
        for s in shapes:
            side = -1 if g == 1 else 1  # Group 1 labels on the left, Group 2 on the right: no overlap
            right.annotate(f"{s.meta['particle']} (G{g})", (s.sphericity, s.aspect_ratio), xytext=(7 * side, 4),
                           textcoords="offset points", fontsize=8, ha="right" if side < 0 else "left")
    left.set_xticks(x, toyoura.PARTICLES)
    left.set_ylim(0.75, 1.0)
    left.set(ylabel="true sphericity ψ (Eq. 10)", title="True sphericity of each particle")
    right.set(xlabel="true sphericity ψ", ylabel="aspect ratio L1/L2", title="Aspect ratio vs sphericity")
    right.margins(0.2)
    for ax, where in ((left, "upper left"), (right, "upper right")):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc=where)
    save(fig, path)


def box_corners(s) -> np.ndarray:
    """The 8 corners [8, 3] of the rounded body's principal box (corner i takes hi along axis k if bit k)."""
    lo, hi = s.verts.min(axis=0) - s.rounding, s.verts.max(axis=0) + s.rounding
    return np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])


def dimension_box(ax, s) -> None:
    """The principal box's outline on screen (dotted) with one edge per axis marked L1, L2, L3: the lowest
    silhouette edge along L1 and L2, the leftmost along L3 (silhouette: edges off the nearest and farthest
    corners, so the marks stay outside the body)."""
    d, right, up, _ = _camera()
    c = box_corners(s)
    xy = np.column_stack([c @ right, c @ up])
    near, far = int(np.argmax(c @ d)), int(np.argmin(c @ d))
    for k in range(3):
        edges = [(i, i | 1 << k) for i in range(8) if not i >> k & 1 and not {i, i | 1 << k} & {near, far}]
        for e in edges:
            ax.plot(*xy[list(e)].T, ":", lw=0.6, color="0.5", zorder=3)
        mids = [0.5 * (xy[i] + xy[j]) for i, j in edges]
        i, j = edges[int(np.argmin([m[0] if k == 2 else m[1] for m in mids]))]
        ax.annotate("", xy[i], xy[j], arrowprops=dict(arrowstyle="<->", lw=0.8, shrinkA=0, shrinkB=0), zorder=4)
        mid = 0.5 * (xy[i] + xy[j])
        off = mid - xy.mean(axis=0)
        ax.annotate(f"L{k + 1} = {c[j, k] - c[i, k]:.2f}", mid, xytext=16 * off / np.linalg.norm(off),
                    textcoords="offset points", ha="center", va="center", fontsize=8, zorder=4)


def matched_outline(s) -> np.ndarray:
    """The shape file's 2D outline in the body's units and frame: x-stretched as in the lift, scaled to the
    core's L2 width, centred on the core's box, and flipped (the principal axes' signs are arbitrary) to lie
    closest to the core's top view."""
    o = np.asarray(s.meta["outline"], dtype=float) * [s.meta["outline_x_scale"], 1.0]
    v = s.verts[:, :2]
    o = o * np.ptp(v[:, 1]) / np.ptp(o[:, 1])
    best = None
    for flip in ([1, 1], [-1, 1], [1, -1], [-1, -1]):
        f = o * flip
        f = f - 0.5 * (f.max(0) + f.min(0)) + 0.5 * (v.max(0) + v.min(0))
        gap = np.sqrt(((v[:, None, :] - f[None, :, :]) ** 2).sum(-1)).min(axis=1).mean()
        if best is None or gap < best[0]:
            best = (gap, f)
    return best[1]


def outline_figure(group1, path) -> None:
    from scipy.spatial import ConvexHull

    _, right, up, _ = _camera()
    outlines = [matched_outline(s) for s in group1]
    screen = np.vstack([np.column_stack([c @ right, c @ up]) for c in map(box_corners, group1)])
    ex = max(np.abs(screen[:, 0]).max(), max(np.abs(o[:, 0]).max() for o in outlines)) * 1.12
    ey = max(np.abs(screen[:, 1]).max(), max(np.abs(o[:, 1]).max() for o in outlines)) * 1.1
    fig, axes = plt.subplots(3, 2, figsize=(9.5, 3 * (4.6 * ey / ex + 0.6)), layout="constrained")
    for (a2, a3), s, o in zip(axes, group1, outlines):
        top = s.verts[ConvexHull(s.verts[:, :2]).vertices, :2]
        a2.fill(*o.T, color="0.85", ec="k", lw=1.0, label="2D outline (shape file meta)")
        a2.plot(*np.vstack([top, top[:1]]).T, "--", color="tab:red", lw=0.9, label="3D core seen from L3")
        (x0, y0), (x1, y1) = o.min(axis=0), o.max(axis=0)
        a2.annotate("", (x0, y0 - 0.1 * ey), (x1, y0 - 0.1 * ey), arrowprops=dict(arrowstyle="<->", lw=0.8))
        a2.text(0.5 * (x0 + x1), y0 - 0.14 * ey, f"L1 = {x1 - x0:.2f}", ha="center", va="top", fontsize=8)
        a2.annotate("", (x1 + 0.05 * ex, y0), (x1 + 0.05 * ex, y1), arrowprops=dict(arrowstyle="<->", lw=0.8))
        a2.text(x1 + 0.07 * ex, 0.5 * (y0 + y1), f"L2 = {y1 - y0:.2f}", va="center", fontsize=8, rotation=90)
        a2.set(xlim=(-ex, ex), ylim=(-ey, ey), aspect="equal", xticks=[], yticks=[])
        a2.spines[:].set_visible(False)  # as the 3D panels
        a2.set_title(f"{s.meta['particle']}: outline L1/L2 = {s.meta['outline_aspect_ratio']:.2f} (micrograph "
                     f"{s.meta['micrograph_aspect_ratio']:g}), stretched ×{s.meta['outline_x_scale']:.4f} "
                     "along L1", fontsize=8.5)
        a2.legend(fontsize=7, loc="upper left", frameon=False)
        _panel(a3, s, (ex, ey))
        dimension_box(a3, s)
        a3.set_title(f"{s.meta['particle']}: lifted with L3 = {s.meta['l3_over_l2']:g} L2, {s.meta['levels']} "
                     f"levels, {s.verts.shape[0]} vertices\n{label(s)}", fontsize=8.5)
    fig.suptitle("Group 1: the 2D outline (scaled to the body's L2) and the lifted 3D polyhedron, same scale",
                 fontsize=10)
    save(fig, path)


def sample_figure(sample, path) -> None:
    from grainlab.experiments import law_of
    from grainlab.lab.preparation import sample_simulation
    from grainlab.experiments.report import render_sample
    from grainlab.io.results import load_sample

    arrays, meta = load_sample(sample)
    render_sample(path, sample_simulation(arrays, law_of(meta["config"])))
    print(path)


def descriptors(groups, rounded) -> dict:
    out = {"source": "grainlab.shapes.toyoura (Mohamed et al. 2021, Tables 1 and 2); unit volume-equivalent "
                     "radius, rounding = relative rounding; written by benchmarks/polyhedra/figures.py",
           "shapes": {}, "roundings": {}}
    for g, shapes in groups.items():
        for s in shapes:
            m = s.meta
            out["shapes"][s.name] = {**s.descriptors(), "group": g, "particle": m["particle"],
                                     "target_aspect_ratio": m["target_aspect_ratio"],
                                     "micrograph_aspect_ratio": m["micrograph_aspect_ratio"],
                                     "outline_aspect_ratio": m["outline_aspect_ratio"],
                                     "table2_vertices": m["table2_vertices"], "table2_facets": m["table2_facets"]}
    for s in rounded:
        out["roundings"].setdefault(s.name, {})[f"{s.rounding:g}"] = s.descriptors()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures", help="folder of the PNGs")
    ap.add_argument("--sample", type=Path, default=None, metavar="FILE.npz",
                    help="a polyhedral sample written by grainlab prepare")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    groups = {g: toyoura.group(g) for g in toyoura.GROUPS}
    shapes_figure(groups, args.out / "polyhedra-shapes.png")
    rounded = rounding_figure(groups[1], args.out / "polyhedra-rounding.png")
    sphericity_figure(groups, args.out / "polyhedra-sphericity.png")
    outline_figure(groups[1], args.out / "polyhedra-outline-lift.png")
    if args.sample is not None:
        sample_figure(args.sample, args.out / "polyhedra-sample.png")
    text = json.dumps(descriptors(groups, rounded), indent=1, ensure_ascii=False) + "\n"
    write_atomic(RESULTS / "shapes.json", text.encode())
    print(RESULTS / "shapes.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
