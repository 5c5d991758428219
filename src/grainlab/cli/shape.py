"""``grainlab shape``: make a grain shape from a 2D outline, draw a shape, list the built-in Toyoura shapes.

    grainlab shape from-outline INPUT --out SHAPE.json [--l3-l2 0.75] [--vertices 128] [--rounding 0.0001]
                                [--hull] [--name NAME] [--picture PNG] [--threshold LEVEL]
    grainlab shape show FILE_OR_BUILTIN --out PNG [--roundings 0.0001,0.01,0.5]
    grainlab shape list

``from-outline`` reads a polygon CSV (x, y) or an image of one grain (png, jpg, tif, bmp), lifts the outline
to 3D with L3 = (--l3-l2) · L2 (Section 2.3; :func:`grainlab.shapes.outline.lift`), writes the shape file
and a picture (default: SHAPE.png beside it) and prints one JSON line with the vertex and facet counts,
L1/L2 and ψ. The polyhedron is always convex (the lift yields a point cloud whose convex hull is the core).
``--hull`` is the consent to convexify: without it, a polygon CSV that is not convex, or an image outline
whose concavities are deeper than half a pixel on average (pixel steps are not concavities), is refused
with a line suggesting ``--hull``; with it, the convex hull of the outline is lifted.

``show`` draws a shape file or a built-in shape (``toyoura-g1-P1``, ``g2/P3``, ``P2``, ...) at the
relative roundings of Fig. 9. ``list`` prints the built-in shapes and their descriptors.

Bad values exit with status 2 and one line (through grainlab.cli, which turns ValueError into that).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from grainlab.cli.table import Command

MAX_VERTICES = 5000


def _number(option, low, high, low_open=True, high_open=True, integer=False):
    lo_b, hi_b = "(" if low_open else "[", ")" if high_open else "]"
    allowed = f"an integer in [{low}, {high}]" if integer else f"a number in {lo_b}{low:g}, {high:g}{hi_b}"

    def parse(text):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} = {text!r}: must be {allowed}") from None
        ok = math.isfinite(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
        if not ok:
            raise argparse.ArgumentTypeError(f"{option} = {text!r}: must be {allowed}")
        return v
    return parse


def _from_outline_options(fo) -> None:
    from grainlab.shapes.outline import IMAGE_SUFFIXES

    kinds = ", ".join(s[1:] for s in IMAGE_SUFFIXES)
    fo.add_argument("input", metavar="INPUT", help=f"polygon CSV (columns x, y) or image of one grain ({kinds})")
    fo.add_argument("--out", required=True, metavar="SHAPE.json", help="shape file to write")
    fo.add_argument("--l3-l2", dest="l3_l2", type=_number("--l3-l2", 0.0, 1.0, high_open=False), default=0.75,
                    help="L3 / L2, the missing third dimension (default 0.75, Section 2.3)")
    fo.add_argument("--vertices", type=_number("--vertices", 4, MAX_VERTICES, integer=True), default=128,
                    help=f"vertex budget of the polyhedron, 4 to {MAX_VERTICES} (default 128; the hull has it "
                         "to 10 %%)")
    fo.add_argument("--rounding", type=_number("--rounding", 0.0, 1.0), default=0.0001,
                    help="relative rounding: sweep radius / volume-equivalent radius, in (0, 1) (default 0.0001)")
    fo.add_argument("--hull", action="store_true",
                    help="accept a non-convex outline and lift its convex hull (without it a non-convex outline "
                         "is refused)")
    fo.add_argument("--name", default=None, help="shape name (default: INPUT's file name without suffix)")
    fo.add_argument("--picture", metavar="PNG", default=None, help="picture to write (default: SHAPE.png)")
    fo.add_argument("--threshold", type=float, default=None,
                    help="grey level separating grain and background in an image (default: Otsu's)")


def _show_options(sh) -> None:
    sh.add_argument("shape", metavar="FILE_OR_BUILTIN",
                    help="a shape file or a built-in name (see grainlab shape list)")
    sh.add_argument("--out", required=True, metavar="PNG", help="picture to write")
    sh.add_argument("--roundings", default="0.0001,0.01,0.5", metavar="R1,R2,...",
                    help="relative roundings, one panel each (default 0.0001,0.01,0.5)")


def _folder_of(option, path) -> Path:
    p = Path(path)
    if not p.parent.is_dir():
        raise ValueError(f"{option} = {str(path)!r}: the folder {str(p.parent)!r} does not exist")
    if p.is_dir():
        raise ValueError(f"{option} = {str(path)!r}: is a folder; give a file name")
    return p


def _from_outline(args) -> int:
    from grainlab import __version__
    from grainlab.shapes import outline, shapefile
    from grainlab.shapes.polyhedron import polyhedron
    from grainlab.shapes.render import render

    out = _folder_of("--out", args.out)
    picture = _folder_of("--picture", args.picture if args.picture else out.with_suffix(".png"))
    src = Path(args.input)
    poly = outline.read_outline(src, args.threshold)
    image = src.suffix.lower() in outline.IMAGE_SUFFIXES
    depth = outline.concavity_depth(poly)
    scale = float(max(outline.principal_dimensions_2d(poly)))
    tol = 0.5 if image else 1e-9 * scale
    if depth > tol and not args.hull:
        unit = " px" if image else ""
        raise ValueError(f"{src}: the outline is not convex (convexity {outline.convexity(poly):.4f}, mean concavity "
                         f"depth {depth:.3g}{unit}); pass --hull to use its convex hull")
    pts = outline.lift(poly, args.l3_l2, args.vertices)
    name = args.name if args.name is not None else src.stem
    meta = dict(source=src.name, outline=poly.tolist(), outline_aspect_ratio=outline.aspect_ratio_2d(poly),
                outline_convexity=outline.convexity(poly), l3_over_l2=args.l3_l2, vertex_budget=args.vertices,
                convex_hull_of_outline=bool(args.hull), grainlab_version=__version__,
                generator="grainlab shape from-outline (grainlab.shapes.outline.lift)")
    if image:
        meta["threshold"] = args.threshold
    shape = polyhedron(pts, args.rounding, name=name, meta=meta)
    shapefile.save(shape, out)
    render(shape, picture)
    d = shape.descriptors()
    print(json.dumps({"shape": str(out), "picture": str(picture), "name": name, "n_vertices": d["n_vertices"],
                      "n_facets": d["n_facets"], "aspect_ratio": round(d["aspect_ratio"], 4),
                      "sphericity": round(d["sphericity"], 4), "rounding": d["rounding"]}, ensure_ascii=False))
    return 0


def load_shape(text: str):
    """A shape file (a path that exists, or ends in .json) or a built-in Toyoura shape."""
    from grainlab.shapes import shapefile, toyoura

    p = Path(text)
    if p.exists() or p.suffix.lower() == ".json":
        return shapefile.load(p)
    try:
        return toyoura.load(text)
    except ValueError:
        raise ValueError(f"{text!r}: no such shape file, and not a built-in shape (built-in: "
                         f"{', '.join(toyoura.NAMES)}; see grainlab shape list)") from None


def _roundings(text: str) -> list[float]:
    values = []
    for part in str(text).split(","):
        try:
            v = float(part)
        except ValueError:
            v = float("nan")
        if not 0.0 < v < 1.0:
            raise ValueError(f"--roundings = {text!r}: each value must be a number in (0, 1)")
        values.append(v)
    if not 1 <= len(values) <= 6:
        raise ValueError(f"--roundings = {text!r}: give 1 to 6 values")
    return values


def _show(args) -> int:
    from grainlab.shapes.render import render_roundings

    roundings = _roundings(args.roundings)
    out = _folder_of("--out", args.out)
    shape = load_shape(args.shape)
    render_roundings(shape, out, roundings)
    print(json.dumps({"picture": str(out), "shape": shape.name, "roundings": roundings}))
    return 0


def table_rows():
    """(name, group, descriptors) of the six built-in shapes."""
    from grainlab.shapes import toyoura

    return [(n, int(n.split("-g")[1][0]), toyoura.load(n).descriptors()) for n in toyoura.NAMES]


def _list(args) -> int:
    head = f"{'name':<15} {'group':>5} {'vertices':>8} {'facets':>6} {'L1':>6} {'L2':>6} {'L3':>6} {'L1/L2':>6} " \
           f"{'psi':>6} {'rounding':>8}"
    lines = [head]
    for n, g, d in table_rows():
        lines.append(f"{n:<15} {g:>5} {d['n_vertices']:>8} {d['n_facets']:>6} {d['L1']:>6.3f} {d['L2']:>6.3f} "
                     f"{d['L3']:>6.3f} {d['aspect_ratio']:>6.3f} {d['sphericity']:>6.3f} {d['rounding']:>8g}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


# ``grainlab shape``, registered in the CLI's table of commands (grainlab.cli.commands); the handlers raise
# ValueError for bad input (the CLI makes it exit status 2)
COMMAND = Command("grain shapes: from a 2D outline, pictures, the built-in Toyoura shapes", sub={
    "from-outline": Command("make a rounded convex polyhedron from a 2D grain outline (Section 2.3)",
                            _from_outline_options, _from_outline),
    "show": Command("draw a shape at the relative roundings of Fig. 9 (0.0001, 0.01, 0.5)", _show_options, _show),
    "list": Command("the built-in Toyoura shapes (Groups 1 and 2, Table 1) and their descriptors", run=_list),
})
