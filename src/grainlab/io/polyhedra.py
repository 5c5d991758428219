"""Format ``polyhedra``: grainlab's exchange file of rounded convex polyhedra, read into and written from
:class:`Polyhedra`, and the check of an imported polyhedral packing.

The file (version 1) is one self-contained UTF-8 JSON object, shapes and bodies::

    {
      "format": "grainlab-polyhedra",      # tag, exactly this string
      "version": 1,                        # integer; this grainlab reads version 1
      "units": "m",                        # unit of every length below: m, cm, mm or um
      "box": {"lo": [x, y, z], "hi": [x, y, z]},          # the walls' box, lo < hi on each axis
      "shapes": [{...}, ...],              # templates: shape documents as grainlab shape files hold them
                                           #   (grainlab.shapes.shapefile: tag, vertices, triangles,
                                           #   rounding, descriptors, sha256), referenced by index from 0
      "bodies": {
        "columns": ["id", "shape", "size", "x", "y", "z", "qw", "qx", "qy", "qz", "density"],
        "rows": [[1, 0, 0.0005, 0.0015, ...], ...]
      }
    }

Each body row: ``id`` an integer (distinct; bodies are read in id order), ``shape`` the index of its
template in ``shapes``, ``size`` its volume-equivalent radius (a length, > 0), ``x y z`` the centroid
(lengths, inside the box), ``qw qx qy qz`` the orientation (w first, body → world: the template's
principal frame to the file's axes; non-zero, normalised on read unless already unit to 1e-12) and
``density`` kg/m³ (> 0, whatever ``units`` says). Body k's core vertices are ``x + size·Q(q)·v`` for
the template's vertices ``v`` (unit volume-equivalent radius, centroid at the origin, principal frame),
its rounding ``size·rounding``. Lengths are written as in the other formats (shortest round-trip
decimal of the unit), the template numbers as Python's float repr, so a round trip gives back the same
doubles. Reading checks everything and raises :class:`~grainlab.io.packing.FormatError` naming the file
and the entry (``shapes[k]``, ``bodies.rows[k]``): the tag and version, each shape (checksum, types,
re-derived through :func:`grainlab.shapes.polyhedron.polyhedron`, descriptors, a closed outward hull mesh
and a normalised template), each body row (11 columns, integers where due, finite numbers, size > 0,
shape in range, non-zero quaternion, density > 0), box lo < hi and every centre inside the box.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import numpy as np

from grainlab.engine import quaternion
from grainlab.io.packing import UNITS, FormatError, format_error, length_text, to_metres
from grainlab.io.results import write_atomic

POLYHEDRA_FORMAT = "grainlab-polyhedra"
POLYHEDRA_VERSION = 1
BODY_COLUMNS = ("id", "shape", "size", "x", "y", "z", "qw", "qx", "qy", "qz", "density")
TEMPLATE_RTOL = 1e-9  # a template's volume, centroid and inertia off-diagonals against the normalised ones


@dataclass
class Polyhedra:
    """Rounded convex polyhedra: centroids ``pos`` [n, 3] m, volume-equivalent radii ``size`` [n] m,
    orientations ``quat`` [n, 4] (w, x, y, z; body → world), template indices ``shape`` [n] into
    ``shapes`` (:class:`grainlab.shapes.polyhedron.Polyhedron`, unit scale, principal frame), ``density``
    [n] kg/m³, ``box`` (lo [3], hi [3]) m; ``rows`` [n]: index of each body in the file's ``bodies.rows``."""

    pos: np.ndarray
    size: np.ndarray
    quat: np.ndarray
    shape: np.ndarray
    density: np.ndarray
    shapes: list
    box: tuple
    rows: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.size.shape[0]

    def permuted(self, perm, q) -> Polyhedra:
        """The bodies with their axes permuted by ``perm`` (a rotation whose quaternion is ``q``, None for
        the identity)."""
        quat = self.quat if q is None else quaternion.multiply(q, self.quat)
        return dataclasses.replace(self, pos=self.pos[:, perm], quat=quat,
                                   box=(self.box[0][perm], self.box[1][perm]))


def _at(path, where, problem) -> FormatError:
    return FormatError(f"{str(path)!r}: {where}: {problem}" if where else f"{str(path)!r}: {problem}")


def _is_number(x) -> bool:
    return isinstance(x, (int, Decimal)) and not isinstance(x, bool)


def _is_integer(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _shown(x) -> str:
    """A parsed JSON value as the file wrote it (short)."""
    text = str(x) if isinstance(x, Decimal) else json.dumps(x, default=str)
    return text if len(text) <= 80 else text[:77] + "..."


def _plain_floats(x):
    """A parsed JSON value with its Decimals (JSON numbers with a fraction or exponent) made floats."""
    if isinstance(x, dict):
        return {k: _plain_floats(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_plain_floats(v) for v in x]
    return float(x) if isinstance(x, Decimal) else x


def _reject_constant(name):
    raise ValueError(f"{name} is not a JSON number")


def _missing(path, where, doc: dict, keys) -> None:
    """An error naming the ``keys`` that ``doc`` lacks, if any."""
    missing = [key for key in keys if key not in doc]
    if missing:
        raise _at(path, where, f"missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")


# -- reading -------------------------------------------------------------------------------------------
def read_polyhedra(path, units: str | None = None) -> Polyhedra:
    """Read and check a polyhedra file (see the module docstring); lengths in metres, grainlab's
    orientation convention, the file's axes. ``units``: the unit the caller expects, which the file's
    ``units`` must be (None: any)."""
    path = Path(path)
    doc = _document(path)
    unit = _unit(path, doc["units"], units)
    lo, hi = _box(path, doc["box"], unit)
    shapes = doc["shapes"]
    if not (isinstance(shapes, list) and shapes):
        raise _at(path, "shapes", "must be a non-empty list of shape documents")
    templates = [_template(path, k, _plain_floats(s)) for k, s in enumerate(shapes)]
    ids, shape, num = _bodies(path, doc, len(templates), unit, lo, hi)
    order = np.argsort(ids, kind="stable")
    same = np.nonzero(np.diff(ids[order]) == 0)[0]
    if same.size:
        k = int(order[same[0] + 1])
        raise _at(path, f"bodies.rows[{k}]", f"id {int(ids[k])} already used by bodies.rows[{int(order[same[0]])}]")
    quat = num[:, 4:8]
    norm = np.linalg.norm(quat, axis=1)
    off = np.abs(norm - 1.0) > 1e-12  # unit quaternions (written by grainlab) are kept to the bit
    quat[off] /= norm[off, None]
    num = num[order]
    return Polyhedra(pos=num[:, 1:4].copy(), size=num[:, 0].copy(), quat=num[:, 4:8].copy(), shape=shape[order],
                     density=num[:, 8].copy(), shapes=templates, box=(lo, hi), rows=order)


def _document(path: Path) -> dict:
    """The file's JSON object, with its tag, version and keys checked; numbers with a fraction as Decimal."""
    if not path.is_file():
        raise format_error(path, None, "no such file")
    try:
        doc = json.loads(path.read_bytes().decode("utf-8-sig"), parse_float=Decimal, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise _at(path, None, f"truncated or not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise _at(path, None, f"truncated or not JSON ({type(e).__name__}: {e})") from None
    if not isinstance(doc, dict):
        raise _at(path, None, f"top level is a JSON {type(doc).__name__}: not a grainlab polyhedra file")
    if doc.get("format") != POLYHEDRA_FORMAT:
        raise _at(path, "format", f"{_shown(doc.get('format'))}: not a grainlab polyhedra file (expected "
                                  f"{POLYHEDRA_FORMAT!r})")
    version = doc.get("version")
    if not _is_integer(version) or version != POLYHEDRA_VERSION:
        raise _at(path, "version", f"{_shown(version)}: unsupported (this grainlab reads version {POLYHEDRA_VERSION})")
    _missing(path, None, doc, ("units", "box", "shapes", "bodies"))
    return doc


def _unit(path, unit, units: str | None) -> str:
    """The file's unit ``unit``, checked against the caller's ``units`` (None: any)."""
    if not isinstance(unit, str) or unit not in UNITS:
        raise _at(path, "units", f"{_shown(unit)}: must be one of {', '.join(UNITS)}")
    if units is not None and unit != units:
        raise _at(path, "units", f"the file's lengths are in {unit}, but --units {units} was given; import it "
                                 f"with --units {unit}")
    return unit


def _length(path, where, x, what, unit: str) -> float:
    """A length ``x`` of the file, in metres."""
    if not _is_number(x):
        raise _at(path, where, f"{what} = {_shown(x)}: must be a number")
    v = to_metres(str(x), UNITS[unit])
    if not math.isfinite(v):
        raise _at(path, where, f"{what} = {_shown(x)}: must be finite")
    return v


def _box(path, box, unit: str) -> tuple:
    """(lo, hi) of the file's box, in metres."""
    if not (isinstance(box, dict) and all(isinstance(box.get(b), list) and len(box[b]) == 3 for b in ("lo", "hi"))):
        raise _at(path, "box", 'must be {"lo": [x, y, z], "hi": [x, y, z]}')
    lo = np.array([_length(path, "box", x, f"lo[{i}]", unit) for i, x in enumerate(box["lo"])])
    hi = np.array([_length(path, "box", x, f"hi[{i}]", unit) for i, x in enumerate(box["hi"])])
    empty = np.nonzero(~(lo < hi))[0]
    if empty.size:
        i = int(empty[0])
        raise _at(path, "box", f"lo[{i}] = {_shown(box['lo'][i])} is not below hi[{i}] = {_shown(box['hi'][i])} "
                               f"{unit}: the box is empty")
    return lo, hi


def _bodies(path, doc: dict, n_shapes: int, unit: str, lo, hi) -> tuple:
    """The body rows in file order: ids [n], template indices [n] and the numbers [n, 9] (size x y z qw qx
    qy qz density; lengths in metres)."""
    bodies = doc["bodies"]
    if not (isinstance(bodies, dict) and "columns" in bodies and "rows" in bodies):
        raise _at(path, "bodies", 'must be {"columns": [...], "rows": [[...], ...]}')
    if bodies["columns"] != list(BODY_COLUMNS):
        raise _at(path, "bodies.columns", f"{_shown(bodies['columns'])}: must be {list(BODY_COLUMNS)}")
    rows = bodies["rows"]
    if not (isinstance(rows, list) and rows):
        raise _at(path, "bodies.rows", "no bodies (must be a non-empty list of rows)")
    n = len(rows)
    ids, shape = np.zeros(n, np.int64), np.zeros(n, np.int32)
    num = np.zeros((n, 9))  # size x y z qw qx qy qz density
    for k, row in enumerate(rows):
        ids[k], shape[k], num[k] = _body(path, f"bodies.rows[{k}]", row, n_shapes, unit, doc["box"], lo, hi)
    return ids, shape, num


def _body(path, where, row, n_shapes: int, unit: str, box: dict, lo, hi) -> tuple:
    """One body row, checked: its id, template index and numbers [9] (see :func:`_bodies`); ``box``: the
    file's box as written, ``lo``, ``hi`` in metres."""
    if not isinstance(row, list) or len(row) != len(BODY_COLUMNS):
        got = f"{len(row)} columns" if isinstance(row, list) else f"a JSON {type(row).__name__}"
        raise _at(path, where, f"{got}, {len(BODY_COLUMNS)} needed ({' '.join(BODY_COLUMNS)})")
    for j, name in ((0, "id"), (1, "shape")):
        if not _is_integer(row[j]):
            raise _at(path, where, f"{name} = {_shown(row[j])}: must be an integer")
    ident = np.int64(row[0])  # OverflowError beyond int64
    if not 0 <= row[1] < n_shapes:
        raise _at(path, where, f"shape = {row[1]}: no such shape (the file has {n_shapes}, indices 0 to "
                               f"{n_shapes - 1})")
    num = np.zeros(9)
    for j, name in enumerate(BODY_COLUMNS[2:], start=2):
        if name in ("size", "x", "y", "z"):
            num[j - 2] = _length(path, where, row[j], name, unit)
        else:
            if not _is_number(row[j]):
                raise _at(path, where, f"{name} = {_shown(row[j])}: must be a number")
            num[j - 2] = float(row[j])
            if not math.isfinite(num[j - 2]):
                raise _at(path, where, f"{name} = {_shown(row[j])}: must be finite")
    if not num[0] > 0:
        raise _at(path, where, f"size = {_shown(row[2])} {unit}: must be > 0 (the volume-equivalent radius)")
    if not num[8] > 0:
        raise _at(path, where, f"density = {_shown(row[10])} kg/m3: must be > 0")
    if not np.linalg.norm(num[4:8]) > 0.0:  # also a norm that underflows
        raise _at(path, where, f"quaternion qw qx qy qz = {' '.join(_shown(x) for x in row[6:10])}: an "
                               "orientation must be non-zero")
    out = np.nonzero((num[1:4] < lo) | (num[1:4] > hi))[0]
    if out.size:
        i = int(out[0])
        raise _at(path, where, f"centre {'xyz'[i]} = {_shown(row[3 + i])} {unit} is outside the box "
                               f"[{_shown(box['lo'][i])}, {_shown(box['hi'][i])}] {unit}")
    return ident, row[1], num


# -- the templates -------------------------------------------------------------------------------------
def _template(path, k: int, doc):
    """Shape ``k`` of a polyhedra file: checked as :func:`grainlab.shapes.shapefile.load` checks a shape
    file, re-derived through :func:`grainlab.shapes.polyhedron.polyhedron`, and required to be a closed
    outward hull mesh of a normalised template; returned with the vertices and triangles as stored."""
    from grainlab.shapes.polyhedron import polyhedron

    where = f"shapes[{k}]"
    _check_shape_document(path, where, doc)
    name, rounding, verts, tris, desc, meta = (doc[key] for key in ("name", "rounding", "vertices", "triangles",
                                                                     "descriptors", "meta"))
    _check_shape_fields(path, where, name, rounding, verts, tris, desc, meta)
    nv = len(verts)
    v = np.array(verts, dtype=np.float64)
    t = np.array(tris, dtype=np.int32)
    try:
        fresh = polyhedron(v, rounding, name=name, convex_hull=False, meta=meta)
    except ValueError as e:
        raise _at(path, where, str(e)) from None
    if fresh.verts.shape[0] != nv or fresh.tris.shape[0] != len(tris):
        raise _at(path, where, f"{nv} vertices and {len(tris)} triangles stored, the convex hull has "
                               f"{fresh.verts.shape[0]} and {fresh.tris.shape[0]}")
    _check_descriptors(path, where, fresh, desc)
    problem = _hull_mesh_problem(v, t)
    if problem:
        raise _at(path, where, f"triangles: {problem}")
    problem = _normalised_problem(v, t, rounding, fresh)
    if problem:
        raise _at(path, where, f"not a normalised template: {problem}")
    v.setflags(write=False)
    t.setflags(write=False)
    return dataclasses.replace(fresh, verts=v, tris=t)


def _check_shape_document(path, where, doc) -> None:
    """A shape document's tag, version, keys and checksum."""
    from grainlab.shapes import shapefile

    if not isinstance(doc, dict):
        raise _at(path, where, f"a JSON {type(doc).__name__}: must be a shape document (a JSON object, as in a "
                               "grainlab shape file)")
    if doc.get("format") != shapefile.FORMAT:
        raise _at(path, where, f"format = {doc.get('format')!r}: not a grainlab shape (expected {shapefile.FORMAT!r})")
    version = doc.get("version")
    if not _is_integer(version) or version != shapefile.VERSION:
        raise _at(path, where, f"version = {version!r}: unsupported (this grainlab reads version {shapefile.VERSION})")
    _missing(path, where, doc, shapefile.REQUIRED)
    sha = doc["sha256"]
    if not isinstance(sha, str) or shapefile.checksum(doc) != sha.lower():
        raise _at(path, where, "checksum mismatch: the shape was altered (sha256 over its canonical JSON without "
                               "'sha256')")


def _check_shape_fields(path, where, name, rounding, verts, tris, desc, meta) -> None:
    """The types of a shape document's fields: name, rounding, descriptors, meta, vertices, triangles."""
    if not isinstance(name, str):
        raise _at(path, where, f"name = {name!r}: must be a string")
    if not (isinstance(rounding, (int, float)) and not isinstance(rounding, bool)):
        raise _at(path, where, f"rounding = {rounding!r}: must be a number in (0, 1)")
    if not isinstance(desc, dict) or not isinstance(meta, dict):
        raise _at(path, where, "descriptors and meta: must be JSON objects")
    if not (isinstance(verts, list) and len(verts) >= 4):
        raise _at(path, where, "vertices: must be a list of at least 4 [x, y, z] rows")
    for i, row in enumerate(verts):
        if not (isinstance(row, list) and len(row) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in row)):
            raise _at(path, where, f"vertices[{i}] = {row!r}: must be 3 finite numbers")
    nv = len(verts)
    if not (isinstance(tris, list) and len(tris) >= 4):
        raise _at(path, where, "triangles: must be a list of at least 4 [i, j, k] rows")
    for i, row in enumerate(tris):
        if not (isinstance(row, list) and len(row) == 3 and all(_is_integer(x) and 0 <= x < nv for x in row)):
            raise _at(path, where, f"triangles[{i}] = {row!r}: must be 3 integer vertex indices in [0, {nv - 1}]")


def _check_descriptors(path, where, fresh, desc: dict) -> None:
    """The stored descriptors against those recomputed for the shape ``fresh``."""
    from grainlab.shapes import shapefile

    for key, value in fresh.descriptors().items():
        stored = desc.get(key)
        if isinstance(value, int):
            ok = _is_integer(stored) and stored == value
        else:
            ok = (isinstance(stored, (int, float)) and not isinstance(stored, bool)
                  and abs(stored - value) <= shapefile.DESCRIPTOR_RTOL * max(abs(stored), abs(value)))
        if not ok:
            raise _at(path, where, f"descriptors: {key} = {stored!r} stored but {value!r} recomputed (allowed "
                                   f"relative difference {shapefile.DESCRIPTOR_RTOL:g})")


def _hull_mesh_problem(v: np.ndarray, t: np.ndarray) -> str | None:
    """Why triangles ``t`` are not a closed, outward counter-clockwise mesh of the convex hull of ``v``."""
    nv = v.shape[0]
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]).astype(np.int64)
    key, twin = e[:, 0] * nv + e[:, 1], e[:, 1] * nv + e[:, 0]
    if np.unique(key).size != key.size or not np.isin(twin, key).all():
        return "not a closed, consistently oriented mesh (every edge must be in two triangles, once each way)"
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    normal = np.cross(b - a, c - a)
    norm = np.linalg.norm(normal, axis=1)
    diameter = float(np.ptp(v, axis=0).max())
    if norm.min() <= 1e-14 * diameter**2:
        return f"triangle {int(np.argmin(norm))} has no area"
    height = (v @ normal.T - np.einsum("ij,ij->i", normal, a)[None, :]) / norm[None, :]  # [v, t]
    worst = int(np.argmax(height.max(axis=0)))
    if height[:, worst].max() > 1e-9 * diameter:
        return (f"triangle {worst} is not an outward face of the convex hull (vertices lie beyond its plane; "
                "faces must be counter-clockwise seen from outside)")
    return None


def _normalised_problem(v: np.ndarray, t: np.ndarray, rounding, fresh) -> str | None:
    """Why the mesh (``v``, ``t``) with ``rounding`` is not a normalised template (the volume of a unit
    volume-equivalent radius, the centroid at the origin, the principal frame), or None."""
    from grainlab.shapes.polyhedron import mass_properties

    mp = mass_properties(v, t, float(rounding))
    inertia = mp["inertia"]
    diag = np.diag(inertia)
    if not abs(mp["volume"] / fresh.volume - 1.0) <= TEMPLATE_RTOL:
        return f"volume {mp['volume']!r}, 4/3 π = {fresh.volume!r} expected (unit volume-equivalent radius)"
    if not np.abs(mp["centroid"]).max() <= TEMPLATE_RTOL:
        return f"centroid {mp['centroid'].tolist()}, the origin expected"
    if not (np.abs(inertia - np.diag(diag)).max() <= TEMPLATE_RTOL * diag.max()
            and np.all(diag[:-1] <= diag[1:] * (1.0 + TEMPLATE_RTOL))):
        return "not in its principal frame (a diagonal inertia with ascending moments I1 ≤ I2 ≤ I3 expected)"
    return None


# -- writing and the check -----------------------------------------------------------------------------
def write_polyhedra(path, p: Polyhedra, scale: Decimal = UNITS["m"]) -> None:
    """Write ``p`` (SI) as a polyhedra file with lengths in the unit ``scale`` (m per unit); one shape and
    one body per line."""
    from grainlab.shapes import shapefile

    unit = next(name for name, s in UNITS.items() if s == scale)
    values = [p.pos, p.size, p.quat, p.density, p.box[0], p.box[1]]
    if not all(np.isfinite(np.asarray(v, dtype=np.float64)).all() for v in values):
        raise ValueError("polyhedra: non-finite positions, sizes, orientations, densities or box")
    lo, hi = p.box

    def length(v):  # length_text, without exponents for ordinary magnitudes, always a JSON float (-0.0 keeps its sign)
        text = length_text(v, scale)
        if scale != 1 and -7 < Decimal(text).adjusted() < 16:
            text = format(Decimal(text), "f")
        return text if any(c in text for c in ".eE") else text + ".0"

    def lengths(vs):
        return ", ".join(length(v) for v in vs)

    docs = [json.dumps(shapefile.to_document(s), allow_nan=False) for s in p.shapes]
    rows = []
    for k in range(p.n):
        cells = [str(k + 1), str(int(p.shape[k])), length(p.size[k]), lengths(p.pos[k]),
                 ", ".join(repr(float(v)) for v in p.quat[k]), repr(float(p.density[k]))]
        rows.append("      [" + ", ".join(cells) + "]")
    text = "\n".join([
        "{", f'  "format": "{POLYHEDRA_FORMAT}",', f'  "version": {POLYHEDRA_VERSION},', f'  "units": "{unit}",',
        f'  "box": {{"lo": [{lengths(lo)}], "hi": [{lengths(hi)}]}},', '  "shapes": [',
        ",\n".join("    " + d for d in docs), "  ],", '  "bodies": {',
        f'    "columns": {json.dumps(list(BODY_COLUMNS))},', '    "rows": [', ",\n".join(rows), "    ]", "  }", "}"]) + "\n"
    write_atomic(path, text.encode())


def check_polyhedra(path, p: Polyhedra, box, overlap_tol: float) -> None:
    """Every centre inside ``box`` (lo, hi) and every body inside it but for at most ``overlap_tol`` of its
    size (its rounded core's extent along each axis, from its vertices). Body–body overlaps are not checked."""
    lo, hi = box
    if np.any(~(lo < hi)):
        raise FormatError(f"{str(path)!r}: box {lo.tolist()} .. {hi.tolist()} m is empty")
    rows = p.rows if p.rows is not None else np.arange(p.n)
    out = (p.pos < lo) | (p.pos > hi)
    if out.any():
        b, k = np.argwhere(out)[0]
        raise _at(path, f"bodies.rows[{int(rows[b])}]", f"centre {p.pos[b].tolist()} m is outside the box along "
                                                        f"{'xyz'[k]} [{float(lo[k])!r}, {float(hi[k])!r}] m "
                                                        "(grainlab's axes, axial z)")
    rot = quaternion.rotation_matrices(p.quat / np.linalg.norm(p.quat, axis=1)[:, None])
    low, high = np.empty((p.n, 3)), np.empty((p.n, 3))
    for s, shape in enumerate(p.shapes):
        sel = np.nonzero(p.shape == s)[0]
        if sel.size:
            world = np.einsum("nij,vj->nvi", rot[sel], np.asarray(shape.verts))  # unit scale, world axes
            low[sel] = world.min(axis=1) - shape.rounding
            high[sel] = world.max(axis=1) + shape.rounding
    size = p.size[:, None]
    out = (p.pos + size * low < lo - overlap_tol * size) | (p.pos + size * high > hi + overlap_tol * size)
    if out.any():
        b, k = np.argwhere(out)[0]
        raise _at(path, f"bodies.rows[{int(rows[b])}]", f"the body at {p.pos[b].tolist()} m (size "
                                                        f"{float(p.size[b])!r} m) leaves the box along {'xyz'[k]} "
                                                        f"[{float(lo[k])!r}, {float(hi[k])!r}] m by more than "
                                                        f"{overlap_tol:g} of its size (grainlab's axes, axial z; "
                                                        "--overlap-tol)")
