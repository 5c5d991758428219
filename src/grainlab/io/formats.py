"""Sphere packings in the formats of other codes: read, check, write.

| format          | file                                                                                   |
|---|---|
| `table`         | columns x y z r (CSV or whitespace; optional header naming them; `#` comments)          |
| `yade`          | YADE ``export.text`` / ``export.textExt``: ``#format x_y_z_r`` (or ``x_y_z_r_matId``)  |
| `liggghts-data` | LIGGGHTS/LAMMPS data file, ``atom_style granular`` (sphere): id type diameter density x y z |
| `liggghts-dump` | LIGGGHTS/LAMMPS dump (``dump custom``): ``ITEM: ATOMS`` with x y z and radius or diameter; the last frame |
| `vtk`           | legacy VTK (ASCII or binary) POLYDATA or UNSTRUCTURED_GRID with point data ``radius`` (or ``diameter``); ``.vtu`` through meshio |
| `polyhedra`     | grainlab's exchange file of rounded convex polyhedra: one self-contained JSON file, shapes and bodies (below) |

A :class:`Packing` keeps, for each body, the line of the file it came from, so that every error names
the file, the row and the problem. Units: a file's lengths are in ``units`` (m, cm, mm or µm); the
conversion shifts the decimal point of the numbers as written (exact decimal arithmetic), and numbers
are written as the shortest decimal that reads back to the same double (``repr``). So a text round
trip, export then import, gives back the same doubles in any unit (VTK is written binary in metres
and ASCII in other units for that reason).

Polyhedral packings (format ``polyhedra``, version 1): one UTF-8 JSON object, read into :class:`Polyhedra`::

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
doubles. Reading checks everything and raises :class:`FormatError` naming the file and the entry
(``shapes[k]``, ``bodies.rows[k]``): the tag and version, each shape (checksum, types, re-derived
through :func:`grainlab.shapes.polyhedron.polyhedron`, descriptors, a closed outward hull mesh and a
normalised template), each body row (11 columns, integers where due, finite numbers, size > 0, shape
in range, non-zero quaternion, density > 0), box lo < hi and every centre inside the box.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import numpy as np

from grainlab.io.results import write_atomic
from grainlab.engine import quaternion

SPHERE_FORMATS = ("table", "yade", "liggghts-data", "liggghts-dump", "vtk")
FORMATS = SPHERE_FORMATS + ("polyhedra",)  # polyhedra: rounded convex polyhedra, shapes included
UNITS = {"m": Decimal(1), "cm": Decimal("0.01"), "mm": Decimal("0.001"), "um": Decimal("0.000001")}  # m per unit


@dataclass
class Packing:
    """Spheres: centres ``pos`` [n, 3] and radii ``radius`` [n] (m); ``density`` [n] kg/m³ or None;
    ``box`` (lo [3], hi [3]) from the file or None; ``rows`` [n]: file line (1-based) of each body."""

    pos: np.ndarray
    radius: np.ndarray
    density: np.ndarray | None = None
    box: tuple | None = None
    rows: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.radius.shape[0]


class FormatError(ValueError):
    """A file that cannot be read as the stated format: the message names the file and the row."""


def _err(path, row, problem) -> FormatError:
    where = f"{str(path)!r}" + (f": row {row}" if row is not None else "")
    return FormatError(f"{where}: {problem}")


LENGTHS = {"x", "y", "z", "r", "radius", "diameter", "xlo", "xhi", "ylo", "yhi", "zlo", "zhi", "box bound"}


def _number(path, row, text, what, scale: Decimal = UNITS["m"]) -> float:
    """``text`` as a float; lengths (``what`` in :data:`LENGTHS`) converted to metres by ``scale``."""
    try:
        if "_" in text:
            raise ValueError
        v = float(text)
    except ValueError:
        raise _err(path, row, f"{what} = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise _err(path, row, f"{what} = {text!r} is not finite")
    return to_metres(text, scale) if what in LENGTHS else v


def to_metres(text: str, scale: Decimal) -> float:
    """A length written ``text`` in the unit ``scale`` (m per unit), in metres: the double nearest to the
    exact decimal product."""
    return float(text) if scale == 1 else float(Decimal(text) * scale)


def _text(v: float, scale: Decimal = UNITS["m"]) -> str:
    """A length in metres as the decimal of the file's unit that reads back to the same double."""
    text = repr(float(v))
    return text if scale == 1 else str(Decimal(text) / scale)


def _lines(path) -> list[str]:
    path = Path(path)
    if not path.is_file():
        raise _err(path, None, "no such file")
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()  # a byte-order mark (spreadsheets) is dropped
    except UnicodeDecodeError:
        raise _err(path, None, "not a text file") from None


# -- readers -----------------------------------------------------------------------------------------
def _fields(text: str) -> list[str]:
    """A row's fields: split at each comma if it has one (an empty cell stays an empty field), else at
    whitespace."""
    return [f.strip() for f in text.split(",")] if "," in text else text.split()


def _read_columns(path, lines, names, first_row=0, scale=UNITS["m"]):
    """Rows of whitespace or comma separated numbers whose columns ``names`` (index by name) are taken."""
    data, rows = [], []
    for k, line in enumerate(lines[first_row:], start=first_row + 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = _fields(text)
        need = max(names.values()) + 1
        if len(fields) < need:
            raise _err(path, k, f"{len(fields)} columns, {need} needed ({', '.join(names)})")
        data.append([_number(path, k, fields[i], name, scale) for name, i in names.items()])
        rows.append(k)
    if not data:
        raise _err(path, None, "no bodies")
    return np.array(data, dtype=np.float64), np.array(rows)


def read_table(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = _lines(path)
    names = {"x": 0, "y": 1, "z": 2, "r": 3}
    start = 0
    for k, line in enumerate(lines):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = [f.lower() for f in _fields(text)]
        if not re.match(r"^[-+.\d]", fields[0]):  # a header
            alias = {"radius": "r", "rad": "r"}
            fields = [alias.get(f, f) for f in fields]
            missing = [c for c in ("x", "y", "z", "r") if c not in fields]
            if missing:
                raise _err(path, k + 1, f"header {line.strip()!r} lacks column {', '.join(missing)} (x, y, z, r)")
            names = {c: fields.index(c) for c in ("x", "y", "z", "r")}
            start = k + 1
        break
    a, rows = _read_columns(path, lines, names, start, scale)
    return Packing(a[:, :3], a[:, 3], box=_box_comment(path, lines, scale), rows=rows)


def read_yade(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = _lines(path)
    fmt, row = "x_y_z_r", None
    for k, line in enumerate(lines, start=1):
        if line.startswith("#format"):
            fmt, row = (line.split()[1] if len(line.split()) > 1 else ""), k
            break
    known = {"x_y_z_r": 0, "x_y_z_r_matId": 0, "x_y_z_r_attrs": 0, "id_x_y_z_r_matId": 1}
    if fmt not in known:
        raise _err(path, row, f"YADE format {fmt!r} is not one of {', '.join(known)}")
    s = known[fmt]
    a, rows = _read_columns(path, lines, {"x": s, "y": s + 1, "z": s + 2, "r": s + 3}, scale=scale)
    return Packing(a[:, :3], a[:, 3], box=_box_comment(path, lines, scale), rows=rows)


def read_liggghts_data(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = _lines(path)
    n, box = None, [None, None, None]
    atoms = None
    for k, line in enumerate(lines[1:], start=2):  # line 1 is a title
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        m = re.match(r"^(\d+)\s+atoms$", text)
        if m:
            n = int(m.group(1))
        for axis, a in enumerate("xyz"):
            m = re.match(rf"^(\S+)\s+(\S+)\s+{a}lo\s+{a}hi$", text)
            if m:
                box[axis] = (_number(path, k, m.group(1), f"{a}lo", scale),
                             _number(path, k, m.group(2), f"{a}hi", scale))
        if re.match(r"^\S+\s+\S+\s+\S+\s+xy\s+xz\s+yz$", text):
            raise _err(path, k, "a triclinic box (xy xz yz): only orthogonal boxes are supported")
        if text.split()[0] == "Atoms":
            atoms = k
            break
    if atoms is None:
        raise _err(path, None, "no 'Atoms' section (a LIGGGHTS data file, atom_style granular)")
    if n is None:
        raise _err(path, None, "no 'N atoms' line in the header")
    body, rows = [], []
    for k in range(atoms, len(lines)):  # lines after the Atoms keyword (0-based index k is row k + 1)
        text = lines[k].split("#", 1)[0].strip()
        if not text:
            continue
        if re.match(r"^[A-Za-z]", text) or len(body) == n:
            break  # the next section (Velocities, ...)
        fields = text.split()
        if len(fields) < 7:
            raise _err(path, k + 1, f"{len(fields)} columns, 7 needed (id type diameter density x y z)")
        body.append([_number(path, k + 1, f, w, scale) for f, w in zip(fields[:7], ("id", "type", "diameter",
                                                                                     "density", "x", "y", "z"))])
        rows.append(k + 1)
    if len(body) != n:
        raise _err(path, None, f"{len(body)} atoms in the Atoms section, the header says {n}")
    a = np.array(body)
    order = _by_id(path, a[:, 0], np.array(rows))
    a, rows = a[order], np.array(rows)[order]
    lohi = (np.array([b[0] for b in box]), np.array([b[1] for b in box])) if all(b is not None for b in box) else None
    return Packing(a[:, 4:7], 0.5 * a[:, 2], density=a[:, 3], box=lohi, rows=rows)


def read_liggghts_dump(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = _lines(path)
    starts = [k for k, line in enumerate(lines) if line.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise _err(path, None, "no 'ITEM: TIMESTEP' (a LIGGGHTS dump file)")
    k = starts[-1]
    box, n, cols, first = None, None, None, None
    while k < len(lines):
        line = lines[k]
        if line.startswith("ITEM: NUMBER OF ATOMS"):
            text = lines[k + 1].strip() if k + 1 < len(lines) else ""
            if not text.isdigit():
                raise _err(path, k + 2, f"number of atoms {text!r}: must be an integer >= 1")
            n = int(text)
        elif line.startswith("ITEM: BOX BOUNDS"):
            if "xy" in line.split():
                raise _err(path, k + 1, "a triclinic box: only orthogonal boxes are supported")
            b = [lines[k + 1 + j].split()[:2] if k + 1 + j < len(lines) else [] for j in range(3)]
            for j, pair in enumerate(b):
                if len(pair) != 2:
                    raise _err(path, k + 2 + j, "box bounds: two numbers (lo hi) expected")
            b = [[_number(path, k + 2 + j, v, "box bound", scale) for v in pair] for j, pair in enumerate(b)]
            box = (np.array([r[0] for r in b]), np.array([r[1] for r in b]))
        elif line.startswith("ITEM: ATOMS"):
            cols = line.split()[2:]
            first = k + 1
            break
        k += 1
    if cols is None or n is None:
        raise _err(path, None, "no 'ITEM: NUMBER OF ATOMS' and 'ITEM: ATOMS' in the last frame")
    scaled = all(c in cols for c in ("xs", "ys", "zs")) and "x" not in cols
    xyz = ("xs", "ys", "zs") if scaled else ("x", "y", "z")
    size = "radius" if "radius" in cols else "diameter" if "diameter" in cols else None
    missing = [c for c in xyz if c not in cols] + ([] if size else ["radius (or diameter)"])
    if missing:
        raise _err(path, first, f"ITEM: ATOMS lacks column {', '.join(missing)}")
    names = {c: cols.index(c) for c in xyz}  # xs, ys, zs are fractions of the box: not lengths
    names[size] = cols.index(size)
    if "id" in cols:
        names["id"] = cols.index("id")
    a, rows = _read_columns(path, lines[: first + n], names, first, scale)
    if a.shape[0] != n:
        raise _err(path, None, f"{a.shape[0]} atoms in the last frame, its header says {n}")
    pos = a[:, :3]
    if scaled:
        if box is None:
            raise _err(path, None, "scaled coordinates (xs ys zs) without ITEM: BOX BOUNDS")
        pos = box[0] + pos * (box[1] - box[0])
    radius = a[:, 3] * (0.5 if size == "diameter" else 1.0)
    if "id" in names:
        order = _by_id(path, a[:, 4], rows)
        pos, radius, rows = pos[order], radius[order], rows[order]
    return Packing(pos, radius, box=box, rows=rows)


def _by_id(path, ids: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The order that sorts the atoms by id; two atoms with one id are an error."""
    order = np.argsort(ids, kind="stable")
    same = np.nonzero(np.diff(ids[order]) == 0)[0]
    if same.size:
        k = order[same[0] + 1]
        raise _err(path, int(rows[k]), f"atom id {int(ids[k])} already used on row {int(rows[order[same[0]]])}")
    return order


def _box_comment(path, lines, scale):
    """The box of a ``# box xlo ylo zlo xhi yhi zhi`` comment (written by grainlab), or None."""
    for k, line in enumerate(lines, start=1):
        if line.startswith("# box "):
            v = line.split()[2:]
            if len(v) != 6:
                raise _err(path, k, "box comment: six numbers xlo ylo zlo xhi yhi zhi expected")
            v = [_number(path, k, x, "box bound", scale) for x in v]
            return np.array(v[:3]), np.array(v[3:])
    return None


_VTK_TYPES = {"float": ">f4", "double": ">f8", "int": ">i4", "long": ">i8", "vtktypeint64": ">i8",
              "vtktypeuint64": ">u8", "unsigned_int": ">u4", "unsigned_long": ">u8", "short": ">i2",
              "unsigned_short": ">u2", "unsigned_char": "u1", "char": "i1", "bit": None}


class _Tokens:
    """Legacy VTK reader: whitespace tokens for ASCII files, raw big-endian blocks for binary ones."""

    def __init__(self, data: bytes, binary: bool, path, scale: Decimal = Decimal(1)):
        self.data, self.at, self.binary, self.path, self.scale = data, 0, binary, path, scale

    def line(self) -> str:
        end = self.data.find(b"\n", self.at)
        end = len(self.data) if end < 0 else end
        text = self.data[self.at:end].decode("ascii", errors="replace").strip()
        self.at = end + 1
        return text

    def next_line(self) -> str | None:
        while self.at < len(self.data):
            text = self.line()
            if text:
                return text
        return None

    def values(self, count: int, vtype: str, length: bool = False) -> np.ndarray:
        """``count`` values; ``length``: in the file's unit, returned in metres (exactly, for ASCII digits)."""
        if _VTK_TYPES.get(vtype.lower()) is None:
            raise _err(self.path, None, f"VTK data type {vtype!r} is not one of {', '.join(_VTK_TYPES)}")
        dtype = np.dtype(_VTK_TYPES[vtype.lower()])
        if self.binary:
            size = count * dtype.itemsize
            if self.at + size > len(self.data):
                raise _err(self.path, None, "truncated binary data")
            out = np.frombuffer(self.data, dtype=dtype, count=count, offset=self.at).astype(np.float64)
            self.at += size
            if length and self.scale != 1:
                out = np.array([to_metres(repr(float(v)), self.scale) for v in out])
            return out
        out = []
        while len(out) < count:
            text = self.next_line()
            if text is None:
                raise _err(self.path, None, f"truncated: {count} values expected, {len(out)} found")
            out.extend(text.split())
        try:
            if length and self.scale != 1:
                return np.array([to_metres(v, self.scale) for v in out[:count]], dtype=np.float64)
            return np.array(out[:count], dtype=np.float64)
        except (ValueError, ArithmeticError):
            raise _err(self.path, None, "a value is not a number") from None


def read_vtk(path, scale: Decimal = UNITS["m"]) -> Packing:
    path = Path(path)
    if not path.is_file():
        raise _err(path, None, "no such file")
    if path.suffix.lower() != ".vtu":
        return _read_legacy_vtk(path, scale)
    p = _read_vtu(path)
    if scale != 1:
        def metres(a):
            return np.vectorize(lambda v: float(Decimal(repr(float(v))) * scale), otypes=[np.float64])(a)

        p.pos, p.radius = metres(p.pos), metres(p.radius)
        if p.box is not None:
            p.box = (metres(p.box[0]), metres(p.box[1]))
    return p


LENGTH_ARRAYS = ("radius", "radii", "diameter", "grainlab_box")


def _read_legacy_vtk(path, scale: Decimal) -> Packing:
    data = path.read_bytes()
    if not data.startswith(b"# vtk DataFile"):
        raise _err(path, 1, "not a legacy VTK file (first line '# vtk DataFile Version ...')")
    t = _Tokens(data, False, path, scale)
    t.line()
    t.line()  # title
    mode = t.line().upper()
    if mode not in ("ASCII", "BINARY"):
        raise _err(path, 3, f"{mode!r}: must be ASCII or BINARY")
    t.binary = mode == "BINARY"
    dataset = t.line().split()
    if len(dataset) < 2 or dataset[1] not in ("POLYDATA", "UNSTRUCTURED_GRID"):
        raise _err(path, 4, "the dataset must be POLYDATA or UNSTRUCTURED_GRID")
    pos, fields, n, ncells, section, box = None, {}, None, 0, None, None

    def count() -> int:  # values per array in the current POINT_DATA / CELL_DATA section
        if section is None:
            raise _err(path, None, "an attribute array before POINT_DATA or CELL_DATA")
        return n if section == "POINT_DATA" else ncells

    def skip_metadata() -> None:  # version 5: optional METADATA block after an array, up to an empty line
        mark = t.at
        if (t.next_line() or "").upper() == "METADATA":
            while t.at < len(t.data) and t.line():
                pass
        else:
            t.at = mark

    while (text := t.next_line()) is not None:
        word = text.split()
        key = word[0].upper()
        need = {"POINTS": 3, "VERTICES": 3, "LINES": 3, "POLYGONS": 3, "TRIANGLE_STRIPS": 3, "CELLS": 3,
                "CELL_TYPES": 2, "POINT_DATA": 2, "CELL_DATA": 2, "SCALARS": 3, "VECTORS": 3, "NORMALS": 3,
                "FIELD": 3}.get(key, 1)
        if len(word) < need:
            raise _err(path, None, f"{text!r}: {need - 1} values expected after {key}")
        if key == "POINTS":
            n = _count(path, word[1])
            pos = t.values(3 * n, word[2], length=True).reshape(n, 3)
        elif key in ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS", "CELLS"):
            ncells = _count(path, word[1])
            mark = t.at
            nxt = t.next_line() or ""
            if nxt.upper().startswith("OFFSETS"):  # version 5: offsets and connectivity arrays
                ncells -= 1
                t.values(int(word[1]), nxt.split()[1] if len(nxt.split()) > 1 else "int")
                conn = t.next_line() or ""
                t.values(_count(path, word[2]), conn.split()[1] if len(conn.split()) > 1 else "int")
            else:
                t.at = mark
                t.values(_count(path, word[2]), "int")
        elif key == "METADATA":
            while t.at < len(t.data) and t.line():
                pass
        elif key == "CELL_TYPES":
            t.values(_count(path, word[1]), "int")
        elif key in ("POINT_DATA", "CELL_DATA"):
            section = key
        elif key == "SCALARS":
            ncomp = _count(path, word[3]) if len(word) > 3 else 1
            nxt = t.next_line() or ""
            if not nxt.upper().startswith("LOOKUP_TABLE"):
                raise _err(path, None, f"SCALARS {word[1]}: LOOKUP_TABLE line expected")
            values = t.values(ncomp * count(), word[2], length=word[1].lower() in LENGTH_ARRAYS).reshape(-1, ncomp)
            if section == "POINT_DATA":
                fields[word[1]] = values
        elif key in ("VECTORS", "NORMALS"):
            values = t.values(3 * count(), word[2]).reshape(-1, 3)
            if section == "POINT_DATA":
                fields[word[1]] = values
        elif key == "FIELD":
            for _ in range(_count(path, word[2])):
                head = (t.next_line() or "").split()
                if len(head) < 4:
                    raise _err(path, None, f"FIELD {word[1]}: array header 'name components tuples type' expected")
                name, ncomp, ntup, vtype = head[:4]
                values = t.values(_count(path, ncomp) * _count(path, ntup), vtype,
                                  length=name.lower() in LENGTH_ARRAYS).reshape(-1, _count(path, ncomp))
                skip_metadata()
                if section == "POINT_DATA":
                    fields[name] = values
                elif section is None and name == "grainlab_box" and values.size == 6:
                    box = (values.reshape(-1)[:3], values.reshape(-1)[3:])
        else:
            raise _err(path, None, f"unsupported VTK keyword {key!r}")
        if key in ("SCALARS", "VECTORS", "NORMALS"):
            skip_metadata()
    if pos is None or n == 0:
        raise _err(path, None, "no POINTS")
    return Packing(pos, _radius_field(path, fields, n), box=box, rows=np.arange(1, n + 1))


def _count(path, text: str) -> int:
    if not text.isdigit():
        raise _err(path, None, f"count {text!r}: must be a non-negative integer")
    return int(text)


def _radius_field(path, fields: dict, n: int) -> np.ndarray:
    lower = {k.lower(): v for k, v in fields.items()}
    for name, factor in (("radius", 1.0), ("radii", 1.0), ("diameter", 0.5)):
        if name in lower and lower[name].shape == (n, 1):
            return lower[name][:, 0] * factor
        if name in lower:
            raise _err(path, None, f"point data {name!r} has {lower[name].shape[1]} components, 1 expected")
    raise _err(path, None, f"no point data 'radius' (or 'diameter'); found {', '.join(fields) or 'none'}")


def _read_vtu(path) -> Packing:
    import meshio

    import contextlib

    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            mesh = meshio.read(path, file_format="vtu")
    except (Exception, SystemExit) as e:  # meshio raises many types for a bad file, and exits on some
        raise _err(path, None, f"not a readable VTU file ({type(e).__name__}: {e})") from None
    n = mesh.points.shape[0]
    fields = {k: np.asarray(v, dtype=np.float64).reshape(n, -1) for k, v in mesh.point_data.items()}
    return Packing(np.asarray(mesh.points, dtype=np.float64), _radius_field(path, fields, n),
                   rows=np.arange(1, n + 1))


READERS = {"table": read_table, "yade": read_yade, "liggghts-data": read_liggghts_data,
           "liggghts-dump": read_liggghts_dump, "vtk": read_vtk}


# -- writers -----------------------------------------------------------------------------------------
def _rows(a: np.ndarray) -> str:
    return "\n".join(" ".join(repr(float(v)) for v in r) for r in a) + "\n"


def write_packing(path, fmt: str, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """Write ``p`` (SI) in format ``fmt``, lengths in the unit ``scale`` (m per unit); the box and the
    density go where the format has a place for them. Format ``polyhedra`` takes :class:`Polyhedra`."""
    if fmt == "polyhedra" or isinstance(p, Polyhedra):
        if not (fmt == "polyhedra" and isinstance(p, Polyhedra)):
            raise ValueError(f"--format = {fmt!r}: polyhedra are written in format 'polyhedra' only, and only "
                             "polyhedra are")
        write_polyhedra(path, p, scale)
        return
    n = p.n
    lo, hi = p.box if p.box is not None else (np.min(p.pos - p.radius[:, None], axis=0),
                                               np.max(p.pos + p.radius[:, None], axis=0))
    density = p.density if p.density is not None else np.full(n, 2650.0)

    def rows(*cols):
        return "\n".join(" ".join(v for v in r) for r in zip(*cols)) + "\n"

    xyz = [[_text(v, scale) for v in p.pos[:, k]] for k in range(3)]
    r = [_text(v, scale) for v in p.radius]
    box = "# box " + " ".join(_text(v, scale) for v in (*lo, *hi)) + "\n"  # read back by grainlab, skipped by YADE
    if fmt == "table":
        text = box + "x,y,z,r\n" + rows(*xyz, r).replace(" ", ",")
    elif fmt == "yade":
        text = "#format x_y_z_r\n# grainlab export\n" + box + rows(*xyz, r)
    elif fmt == "liggghts-data":
        head = ["LIGGGHTS data file (atom_style granular) written by grainlab", "", f"{n} atoms", "1 atom types", ""]
        head += [f"{_text(lo[k], scale)} {_text(hi[k], scale)} {a}lo {a}hi" for k, a in enumerate("xyz")]
        ids = [str(k + 1) for k in range(n)]
        body = rows(ids, ["1"] * n, [_text(2.0 * v, scale) for v in p.radius], [repr(float(v)) for v in density], *xyz)
        text = "\n".join(head) + "\n\nAtoms\n\n" + body
    elif fmt == "liggghts-dump":
        head = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS ff ff ff"]
        head += [f"{_text(lo[k], scale)} {_text(hi[k], scale)}" for k in range(3)]
        head.append("ITEM: ATOMS id type x y z radius")
        text = "\n".join(head) + "\n" + rows([str(k + 1) for k in range(n)], ["1"] * n, *xyz, r)
    elif fmt == "vtk" and scale == 1:
        write_atomic(path, vtk_points(p.pos, {"radius": p.radius, "diameter": 2.0 * p.radius},
                                      box=np.concatenate([lo, hi])))
        return
    elif fmt == "vtk":  # another unit: ASCII, so that the digits (and a round trip) stay exact
        head = ["# vtk DataFile Version 3.0", "grainlab bodies", "ASCII", "DATASET POLYDATA", "FIELD FieldData 1",
                "grainlab_box 6 1 double", " ".join(_text(v, scale) for v in (*lo, *hi)), f"POINTS {n} double"]
        cells = "\n".join(f"1 {k}" for k in range(n))
        d = [_text(2.0 * v, scale) for v in p.radius]
        text = ("\n".join(head) + "\n" + rows(*xyz) + f"VERTICES {n} {2 * n}\n{cells}\nPOINT_DATA {n}\n"
                "SCALARS radius double 1\nLOOKUP_TABLE default\n" + rows(r) +
                "SCALARS diameter double 1\nLOOKUP_TABLE default\n" + rows(d))
    else:
        raise ValueError(f"--format = {fmt!r}: must be one of {', '.join(FORMATS)}")
    write_atomic(path, text.encode())


def vtk_points(pos: np.ndarray, point_data: dict, dataset: str = "POLYDATA", title: str = "grainlab bodies",
               box=None) -> bytes:
    """Legacy binary VTK file of points, one vertex cell each, with point data (name → [n] or [n, 3],
    float or int arrays); ``dataset`` POLYDATA or UNSTRUCTURED_GRID; ``box`` (xlo ylo zlo xhi yhi zhi) as
    the dataset's field ``grainlab_box``."""
    n = pos.shape[0]
    buf = io.BytesIO()
    buf.write(f"# vtk DataFile Version 3.0\n{title}\nBINARY\nDATASET {dataset}\n".encode())
    if box is not None:
        buf.write(b"FIELD FieldData 1\ngrainlab_box 6 1 double\n")
        buf.write(np.asarray(box, dtype=">f8").tobytes() + b"\n")
    buf.write(f"POINTS {n} double\n".encode())
    buf.write(np.ascontiguousarray(pos, dtype=">f8").tobytes())
    cells = np.column_stack([np.ones(n), np.arange(n)]).astype(">i4").tobytes()
    if dataset == "POLYDATA":
        buf.write(f"\nVERTICES {n} {2 * n}\n".encode() + cells)
    else:
        buf.write(f"\nCELLS {n} {2 * n}\n".encode() + cells)
        buf.write(f"\nCELL_TYPES {n}\n".encode() + np.ones(n, dtype=">i4").tobytes())  # VTK_VERTEX
    buf.write(f"\nPOINT_DATA {n}\n".encode())
    _vtk_data(buf, point_data)
    return buf.getvalue()


def _vtk_data(buf, data: dict) -> None:
    """SCALARS ([n]) and VECTORS ([n, 3]) sections, int or double, big-endian binary."""
    for name, values in data.items():
        values = np.asarray(values)
        integer = np.issubdtype(values.dtype, np.integer)
        kind, dtype = ("int", ">i4") if integer else ("double", ">f8")
        if values.ndim == 2:
            buf.write(f"VECTORS {name} {kind}\n".encode())
        else:
            buf.write(f"SCALARS {name} {kind} 1\nLOOKUP_TABLE default\n".encode())
        buf.write(np.ascontiguousarray(values, dtype=dtype).tobytes())
        buf.write(b"\n")


# -- checks and conversion -----------------------------------------------------------------------------
def to_grainlab(p: Packing, axis: str = "z") -> Packing:
    """Turn the axial direction ``axis`` of a file into grainlab's z, by the cyclic permutation of the
    axes (a rotation) that takes it there."""
    perm = {"x": [1, 2, 0], "y": [2, 0, 1], "z": [0, 1, 2]}[axis]
    if isinstance(p, Polyhedra):  # the same rotation turns the orientations: q ← q_axis ⊗ q
        return _permuted(p, perm, _AXIS_QUAT[axis])
    box = None if p.box is None else (p.box[0][perm], p.box[1][perm])
    return Packing(p.pos[:, perm], p.radius, p.density, box, p.rows)


def from_grainlab(p: Packing, axis: str = "z") -> Packing:
    """The inverse of :func:`to_grainlab`."""
    inv = {"x": [2, 0, 1], "y": [1, 2, 0], "z": [0, 1, 2]}[axis]
    if isinstance(p, Polyhedra):
        q = _AXIS_QUAT[axis]
        return _permuted(p, inv, None if q is None else q * np.array([1.0, -1.0, -1.0, -1.0]))
    box = None if p.box is None else (p.box[0][inv], p.box[1][inv])
    return Packing(p.pos[:, inv], p.radius, p.density, box, p.rows)


def check(path, p: Packing, box, overlap_tol: float) -> None:
    """Radii > 0; every sphere inside ``box`` (lo, hi), its walls penetrated by at most ``overlap_tol``
    of the radius; no two spheres overlapping by more than ``overlap_tol`` of the smaller radius."""
    from grainlab.engine.broadphase import neighbour_pairs

    rows = p.rows if p.rows is not None else np.arange(1, p.n + 1)
    bad = np.nonzero(~(p.radius > 0))[0]
    if bad.size:
        raise _err(path, int(rows[bad[0]]), f"radius {float(p.radius[bad[0]])!r} m: must be > 0")
    lo, hi = box
    if np.any(hi <= lo):
        raise FormatError(f"{str(path)!r}: box {lo.tolist()} .. {hi.tolist()} m is empty")
    slack = overlap_tol * p.radius[:, None]
    out = (p.pos - p.radius[:, None] < lo - slack) | (p.pos + p.radius[:, None] > hi + slack)
    if out.any():
        b, k = np.argwhere(out)[0]
        raise _err(path, int(rows[b]), f"sphere at {p.pos[b].tolist()} (radius {float(p.radius[b])!r}) m leaves the "
                                       f"box along {'xyz'[k]} [{float(lo[k])!r}, {float(hi[k])!r}] by more than "
                                       f"{overlap_tol:g} of its radius (grainlab's axes, axial z, metres)")
    pi, pj = neighbour_pairs(p.pos, p.radius, 1e-12 * float(p.radius.mean()))
    if pi.size:
        d = np.linalg.norm(p.pos[pi] - p.pos[pj], axis=1)
        ratio = (p.radius[pi] + p.radius[pj] - d) / np.minimum(p.radius[pi], p.radius[pj])
        k = int(np.argmax(ratio))
        if ratio[k] > overlap_tol:
            raise _err(path, int(rows[pi[k]]), f"sphere overlaps the sphere of row {int(rows[pj[k]])} by "
                                               f"{ratio[k]:.3g} of the smaller radius: more than the tolerance "
                                               f"{overlap_tol:g} (--overlap-tol)")


def vtk_polyhedra(points: np.ndarray, body_of_point: np.ndarray, tris: np.ndarray, body_of_tri: np.ndarray,
                  cell_data: dict, title: str = "grainlab polyhedra") -> bytes:
    """Legacy binary VTK unstructured grid with one VTK_POLYHEDRON cell per body, so that ParaView shows
    the real shapes: ``points`` [V, 3] (m), ``body_of_point`` [V] (bodies numbered 0 … n−1, points of a body
    contiguous), ``tris`` [T, 3] outward triangles (global point ids), ``body_of_tri`` [T] (sorted), and
    ``cell_data`` (name → [n] or [n, 3]) per body."""
    n = int(body_of_point.max()) + 1 if body_of_point.size else 0
    buf = io.BytesIO()
    buf.write(f"# vtk DataFile Version 3.0\n{title}\nBINARY\nDATASET UNSTRUCTURED_GRID\n".encode())
    buf.write(f"POINTS {points.shape[0]} double\n".encode())
    buf.write(np.ascontiguousarray(points, dtype=">f8").tobytes())
    nf = np.bincount(body_of_tri, minlength=n)
    # per cell: [1 + 4 nF, nF, (3, a, b, c) × nF]
    stream = np.empty(2 * n + 4 * tris.shape[0], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(2 + 4 * nf)[:-1]])
    stream[starts] = 1 + 4 * nf
    stream[starts + 1] = nf
    first_tri = np.concatenate([[0], np.cumsum(nf)[:-1]])
    slot = starts[body_of_tri] + 2 + 4 * (np.arange(tris.shape[0]) - first_tri[body_of_tri])
    stream[slot] = 3
    for a in range(3):
        stream[slot + 1 + a] = tris[:, a]
    buf.write(f"\nCELLS {n} {stream.shape[0]}\n".encode() + stream.astype(">i4").tobytes())
    buf.write(f"\nCELL_TYPES {n}\n".encode() + np.full(n, 42, dtype=">i4").tobytes())  # VTK_POLYHEDRON
    buf.write(f"\nCELL_DATA {n}\n".encode())
    _vtk_data(buf, cell_data)
    return buf.getvalue()


# -- polyhedral packings (format "polyhedra") ------------------------------------------------------------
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


# q of the rotation that makes the file's axial direction z (see to_grainlab): a cyclic permutation of the
# axes is the rotation by ∓120° about (1, 1, 1); None for the identity
_AXIS_QUAT = {"x": np.array([0.5, -0.5, -0.5, -0.5]), "y": np.array([0.5, 0.5, 0.5, 0.5]), "z": None}




def _permuted(p: Polyhedra, perm, q) -> Polyhedra:
    """``p`` with its axes permuted by ``perm`` (a rotation whose quaternion is ``q``)."""
    quat = p.quat if q is None else quaternion.multiply(q, p.quat)
    return dataclasses.replace(p, pos=p.pos[:, perm], quat=quat, box=(p.box[0][perm], p.box[1][perm]))


def _at(path, where, problem) -> FormatError:
    return FormatError(f"{str(path)!r}: {where}: {problem}" if where else f"{str(path)!r}: {problem}")


def _is_number(x) -> bool:
    return isinstance(x, (int, Decimal)) and not isinstance(x, bool)


def _plain_floats(x):
    """A parsed JSON value with its Decimals (JSON numbers with a fraction or exponent) made floats."""
    if isinstance(x, dict):
        return {k: _plain_floats(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_plain_floats(v) for v in x]
    return float(x) if isinstance(x, Decimal) else x


def _reject_constant(name):
    raise ValueError(f"{name} is not a JSON number")


def _template(path, k: int, doc):
    """Shape ``k`` of a polyhedra file: checked as :func:`grainlab.shapes.shapefile.load` checks a shape
    file, re-derived through :func:`grainlab.shapes.polyhedron.polyhedron`, and required to be a closed
    outward hull mesh of a normalised template; returned with the vertices and triangles as stored."""
    from grainlab.shapes import shapefile
    from grainlab.shapes.polyhedron import mass_properties, polyhedron

    where = f"shapes[{k}]"
    if not isinstance(doc, dict):
        raise _at(path, where, f"a JSON {type(doc).__name__}: must be a shape document (a JSON object, as in a "
                               "grainlab shape file)")
    if doc.get("format") != shapefile.FORMAT:
        raise _at(path, where, f"format = {doc.get('format')!r}: not a grainlab shape (expected {shapefile.FORMAT!r})")
    version = doc.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool)) or version != shapefile.VERSION:
        raise _at(path, where, f"version = {version!r}: unsupported (this grainlab reads version {shapefile.VERSION})")
    missing = [key for key in shapefile.REQUIRED if key not in doc]
    if missing:
        raise _at(path, where, f"missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    sha = doc["sha256"]
    if not isinstance(sha, str) or shapefile.checksum(doc) != sha.lower():
        raise _at(path, where, "checksum mismatch: the shape was altered (sha256 over its canonical JSON without "
                               "'sha256')")
    name, rounding, verts, tris, desc, meta = (doc[key] for key in ("name", "rounding", "vertices", "triangles",
                                                                     "descriptors", "meta"))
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
        if not (isinstance(row, list) and len(row) == 3 and all(
                isinstance(x, int) and not isinstance(x, bool) and 0 <= x < nv for x in row)):
            raise _at(path, where, f"triangles[{i}] = {row!r}: must be 3 integer vertex indices in [0, {nv - 1}]")
    v = np.array(verts, dtype=np.float64)
    t = np.array(tris, dtype=np.int32)
    try:
        fresh = polyhedron(v, rounding, name=name, convex_hull=False, meta=meta)
    except ValueError as e:
        raise _at(path, where, str(e)) from None
    if fresh.verts.shape[0] != nv or fresh.tris.shape[0] != len(tris):
        raise _at(path, where, f"{nv} vertices and {len(tris)} triangles stored, the convex hull has "
                               f"{fresh.verts.shape[0]} and {fresh.tris.shape[0]}")
    for key, value in fresh.descriptors().items():
        stored = desc.get(key)
        if isinstance(value, int):
            ok = isinstance(stored, int) and not isinstance(stored, bool) and stored == value
        else:
            ok = (isinstance(stored, (int, float)) and not isinstance(stored, bool)
                  and abs(stored - value) <= shapefile.DESCRIPTOR_RTOL * max(abs(stored), abs(value)))
        if not ok:
            raise _at(path, where, f"descriptors: {key} = {stored!r} stored but {value!r} recomputed (allowed "
                                   f"relative difference {shapefile.DESCRIPTOR_RTOL:g})")
    problem = _hull_mesh_problem(v, t)
    if problem:
        raise _at(path, where, f"triangles: {problem}")
    mp = mass_properties(v, t, float(rounding))
    inertia = mp["inertia"]
    diag = np.diag(inertia)
    if not abs(mp["volume"] / fresh.volume - 1.0) <= TEMPLATE_RTOL:
        problem = f"volume {mp['volume']!r}, 4/3 π = {fresh.volume!r} expected (unit volume-equivalent radius)"
    elif not np.abs(mp["centroid"]).max() <= TEMPLATE_RTOL:
        problem = f"centroid {mp['centroid'].tolist()}, the origin expected"
    elif not (np.abs(inertia - np.diag(diag)).max() <= TEMPLATE_RTOL * diag.max()
              and np.all(diag[:-1] <= diag[1:] * (1.0 + TEMPLATE_RTOL))):
        problem = "not in its principal frame (a diagonal inertia with ascending moments I1 ≤ I2 ≤ I3 expected)"
    else:
        problem = None
    if problem:
        raise _at(path, where, f"not a normalised template: {problem}")
    v.setflags(write=False)
    t.setflags(write=False)
    return dataclasses.replace(fresh, verts=v, tris=t)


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


def read_polyhedra(path, units: str | None = None) -> Polyhedra:
    """Read and check a polyhedra file (see the module docstring); lengths in metres, grainlab's
    orientation convention, the file's axes. ``units``: the unit the caller expects, which the file's
    ``units`` must be (None: any)."""
    path = Path(path)
    if not path.is_file():
        raise _err(path, None, "no such file")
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
    if not (isinstance(version, int) and not isinstance(version, bool)) or version != POLYHEDRA_VERSION:
        raise _at(path, "version", f"{_shown(version)}: unsupported (this grainlab reads version {POLYHEDRA_VERSION})")
    missing = [key for key in ("units", "box", "shapes", "bodies") if key not in doc]
    if missing:
        raise _at(path, None, f"missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    unit = doc["units"]
    if not isinstance(unit, str) or unit not in UNITS:
        raise _at(path, "units", f"{_shown(unit)}: must be one of {', '.join(UNITS)}")
    if units is not None and unit != units:
        raise _at(path, "units", f"the file's lengths are in {unit}, but --units {units} was given; import it "
                                 f"with --units {unit}")
    scale = UNITS[unit]

    def length(where, x, what):
        if not _is_number(x):
            raise _at(path, where, f"{what} = {_shown(x)}: must be a number")
        v = to_metres(str(x), scale)
        if not math.isfinite(v):
            raise _at(path, where, f"{what} = {_shown(x)}: must be finite")
        return v

    box = doc["box"]
    if not (isinstance(box, dict) and all(isinstance(box.get(b), list) and len(box[b]) == 3 for b in ("lo", "hi"))):
        raise _at(path, "box", 'must be {"lo": [x, y, z], "hi": [x, y, z]}')
    lo = np.array([length("box", x, f"lo[{i}]") for i, x in enumerate(box["lo"])])
    hi = np.array([length("box", x, f"hi[{i}]") for i, x in enumerate(box["hi"])])
    empty = np.nonzero(~(lo < hi))[0]
    if empty.size:
        i = int(empty[0])
        raise _at(path, "box", f"lo[{i}] = {_shown(box['lo'][i])} is not below hi[{i}] = {_shown(box['hi'][i])} "
                               f"{unit}: the box is empty")

    shapes = doc["shapes"]
    if not (isinstance(shapes, list) and shapes):
        raise _at(path, "shapes", "must be a non-empty list of shape documents")
    templates = [_template(path, k, _plain_floats(s)) for k, s in enumerate(shapes)]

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
        where = f"bodies.rows[{k}]"
        if not isinstance(row, list) or len(row) != len(BODY_COLUMNS):
            got = f"{len(row)} columns" if isinstance(row, list) else f"a JSON {type(row).__name__}"
            raise _at(path, where, f"{got}, {len(BODY_COLUMNS)} needed ({' '.join(BODY_COLUMNS)})")
        for j, name in ((0, "id"), (1, "shape")):
            if not (isinstance(row[j], int) and not isinstance(row[j], bool)):
                raise _at(path, where, f"{name} = {_shown(row[j])}: must be an integer")
        ids[k] = row[0]
        if not 0 <= row[1] < len(templates):
            raise _at(path, where, f"shape = {row[1]}: no such shape (the file has {len(templates)}, indices 0 to "
                                   f"{len(templates) - 1})")
        shape[k] = row[1]
        for j, name in enumerate(BODY_COLUMNS[2:], start=2):
            if name in ("size", "x", "y", "z"):
                num[k, j - 2] = length(where, row[j], name)
            else:
                if not _is_number(row[j]):
                    raise _at(path, where, f"{name} = {_shown(row[j])}: must be a number")
                num[k, j - 2] = float(row[j])
                if not math.isfinite(num[k, j - 2]):
                    raise _at(path, where, f"{name} = {_shown(row[j])}: must be finite")
        if not num[k, 0] > 0:
            raise _at(path, where, f"size = {_shown(row[2])} {unit}: must be > 0 (the volume-equivalent radius)")
        if not num[k, 8] > 0:
            raise _at(path, where, f"density = {_shown(row[10])} kg/m3: must be > 0")
        if not np.linalg.norm(num[k, 4:8]) > 0.0:  # also a norm that underflows
            raise _at(path, where, f"quaternion qw qx qy qz = {' '.join(_shown(x) for x in row[6:10])}: an "
                                   "orientation must be non-zero")
        out = np.nonzero((num[k, 1:4] < lo) | (num[k, 1:4] > hi))[0]
        if out.size:
            i = int(out[0])
            raise _at(path, where, f"centre {'xyz'[i]} = {_shown(row[3 + i])} {unit} is outside the box "
                                   f"[{_shown(box['lo'][i])}, {_shown(box['hi'][i])}] {unit}")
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


def _shown(x) -> str:
    """A parsed JSON value as the file wrote it (short)."""
    text = str(x) if isinstance(x, Decimal) else json.dumps(x, default=str)
    return text if len(text) <= 80 else text[:77] + "..."


def write_polyhedra(path, p: Polyhedra, scale: Decimal = UNITS["m"]) -> None:
    """Write ``p`` (SI) as a polyhedra file with lengths in the unit ``scale`` (m per unit); one shape and
    one body per line."""
    from grainlab.shapes import shapefile

    unit = next(name for name, s in UNITS.items() if s == scale)
    values = [p.pos, p.size, p.quat, p.density, p.box[0], p.box[1]]
    if not all(np.isfinite(np.asarray(v, dtype=np.float64)).all() for v in values):
        raise ValueError("polyhedra: non-finite positions, sizes, orientations, densities or box")
    lo, hi = p.box

    def length(v):  # _text, without exponents for ordinary magnitudes, always a JSON float (-0.0 keeps its sign)
        text = _text(v, scale)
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
    from grainlab.engine.quaternion import rotation_matrices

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
    rot = rotation_matrices(p.quat / np.linalg.norm(p.quat, axis=1)[:, None])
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
