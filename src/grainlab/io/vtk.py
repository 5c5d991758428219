"""Format ``vtk``: legacy VTK files (ASCII or binary) of POLYDATA or UNSTRUCTURED_GRID with point data
``radius`` (or ``diameter``), and ``.vtu`` files through meshio; and the legacy binary VTK writers of
points (:func:`vtk_points`) and of polyhedra (:func:`vtk_polyhedra`) that reports use. Spheres are written
binary in metres and ASCII in other units, so that the digits (and a round trip) stay exact."""

from __future__ import annotations

import io
from decimal import Decimal
from pathlib import Path

import numpy as np

from grainlab.io.packing import UNITS, Packing, bounds, format_error, join_rows, length_text, sphere_columns, to_metres
from grainlab.io.results import write_atomic

_VTK_TYPES = {"float": ">f4", "double": ">f8", "int": ">i4", "long": ">i8", "vtktypeint64": ">i8",
              "vtktypeuint64": ">u8", "unsigned_int": ">u4", "unsigned_long": ">u8", "short": ">i2",
              "unsigned_short": ">u2", "unsigned_char": "u1", "char": "i1", "bit": None}
LENGTH_ARRAYS = ("radius", "radii", "diameter", "grainlab_box")


# -- reading -------------------------------------------------------------------------------------------
def read_vtk(path, scale: Decimal = UNITS["m"]) -> Packing:
    path = Path(path)
    if not path.is_file():
        raise format_error(path, None, "no such file")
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

    def skip_block(self) -> None:
        """Lines up to an empty one (a version 5 METADATA block)."""
        while self.at < len(self.data) and self.line():
            pass

    def values(self, count: int, vtype: str, length: bool = False) -> np.ndarray:
        """``count`` values; ``length``: in the file's unit, returned in metres (exactly, for ASCII digits)."""
        if _VTK_TYPES.get(vtype.lower()) is None:
            raise format_error(self.path, None, f"VTK data type {vtype!r} is not one of {', '.join(_VTK_TYPES)}")
        dtype = np.dtype(_VTK_TYPES[vtype.lower()])
        if self.binary:
            size = count * dtype.itemsize
            if self.at + size > len(self.data):
                raise format_error(self.path, None, "truncated binary data")
            out = np.frombuffer(self.data, dtype=dtype, count=count, offset=self.at).astype(np.float64)
            self.at += size
            if length and self.scale != 1:
                out = np.array([to_metres(repr(float(v)), self.scale) for v in out])
            return out
        out = []
        while len(out) < count:
            text = self.next_line()
            if text is None:
                raise format_error(self.path, None, f"truncated: {count} values expected, {len(out)} found")
            out.extend(text.split())
        try:
            if length and self.scale != 1:
                return np.array([to_metres(v, self.scale) for v in out[:count]], dtype=np.float64)
            return np.array(out[:count], dtype=np.float64)
        except (ValueError, ArithmeticError):
            raise format_error(self.path, None, "a value is not a number") from None


def _read_legacy_vtk(path, scale: Decimal) -> Packing:
    data = path.read_bytes()
    if not data.startswith(b"# vtk DataFile"):
        raise format_error(path, 1, "not a legacy VTK file (first line '# vtk DataFile Version ...')")
    t = _Tokens(data, False, path, scale)
    t.line()
    t.line()  # title
    mode = t.line().upper()
    if mode not in ("ASCII", "BINARY"):
        raise format_error(path, 3, f"{mode!r}: must be ASCII or BINARY")
    t.binary = mode == "BINARY"
    dataset = t.line().split()
    if len(dataset) < 2 or dataset[1] not in ("POLYDATA", "UNSTRUCTURED_GRID"):
        raise format_error(path, 4, "the dataset must be POLYDATA or UNSTRUCTURED_GRID")
    s = _Sections(t)
    while (text := t.next_line()) is not None:
        s.read(text)
    if s.pos is None or s.n == 0:
        raise format_error(path, None, "no POINTS")
    return Packing(s.pos, _radius_field(path, s.fields, s.n), box=s.box, rows=np.arange(1, s.n + 1))


class _Sections:
    """The body of a legacy VTK file, read one keyword line at a time: the points ``pos`` [n, 3], the point
    data arrays ``fields`` (name → [n, components]) and the dataset's field ``grainlab_box``."""

    NEED = {"POINTS": 3, "VERTICES": 3, "LINES": 3, "POLYGONS": 3, "TRIANGLE_STRIPS": 3, "CELLS": 3,
            "CELL_TYPES": 2, "POINT_DATA": 2, "CELL_DATA": 2, "SCALARS": 3, "VECTORS": 3, "NORMALS": 3,
            "FIELD": 3}  # words a keyword line needs (1 for the others)

    def __init__(self, t: _Tokens):
        self.t, self.path = t, t.path
        self.pos, self.fields, self.n, self.ncells, self.section, self.box = None, {}, None, 0, None, None

    def read(self, text: str) -> None:
        word = text.split()
        key = word[0].upper()
        need = self.NEED.get(key, 1)
        if len(word) < need:
            raise format_error(self.path, None, f"{text!r}: {need - 1} values expected after {key}")
        cells = ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS", "CELLS")
        handler = {"POINTS": self._points, **dict.fromkeys(cells, self._cells), "METADATA": self._metadata,
                   "CELL_TYPES": self._cell_types, "POINT_DATA": self._section, "CELL_DATA": self._section,
                   "SCALARS": self._scalars, "VECTORS": self._vectors, "NORMALS": self._vectors,
                   "FIELD": self._field}.get(key)
        if handler is None:
            raise format_error(self.path, None, f"unsupported VTK keyword {key!r}")
        handler(word)
        if key in ("SCALARS", "VECTORS", "NORMALS"):
            self._skip_metadata()

    def _count(self) -> int:
        """Values per array in the current POINT_DATA / CELL_DATA section."""
        if self.section is None:
            raise format_error(self.path, None, "an attribute array before POINT_DATA or CELL_DATA")
        return self.n if self.section == "POINT_DATA" else self.ncells

    def _skip_metadata(self) -> None:
        """Version 5: an optional METADATA block after an array, up to an empty line."""
        mark = self.t.at
        if (self.t.next_line() or "").upper() == "METADATA":
            self.t.skip_block()
        else:
            self.t.at = mark

    def _points(self, word) -> None:
        self.n = _count(self.path, word[1])
        self.pos = self.t.values(3 * self.n, word[2], length=True).reshape(self.n, 3)

    def _cells(self, word) -> None:
        t = self.t
        self.ncells = _count(self.path, word[1])
        mark = t.at
        nxt = t.next_line() or ""
        if nxt.upper().startswith("OFFSETS"):  # version 5: offsets and connectivity arrays
            self.ncells -= 1
            t.values(int(word[1]), nxt.split()[1] if len(nxt.split()) > 1 else "int")
            conn = t.next_line() or ""
            t.values(_count(self.path, word[2]), conn.split()[1] if len(conn.split()) > 1 else "int")
        else:
            t.at = mark
            t.values(_count(self.path, word[2]), "int")

    def _metadata(self, word) -> None:
        self.t.skip_block()

    def _cell_types(self, word) -> None:
        self.t.values(_count(self.path, word[1]), "int")

    def _section(self, word) -> None:
        self.section = word[0].upper()

    def _scalars(self, word) -> None:
        ncomp = _count(self.path, word[3]) if len(word) > 3 else 1
        nxt = self.t.next_line() or ""
        if not nxt.upper().startswith("LOOKUP_TABLE"):
            raise format_error(self.path, None, f"SCALARS {word[1]}: LOOKUP_TABLE line expected")
        length = word[1].lower() in LENGTH_ARRAYS
        values = self.t.values(ncomp * self._count(), word[2], length=length).reshape(-1, ncomp)
        if self.section == "POINT_DATA":
            self.fields[word[1]] = values

    def _vectors(self, word) -> None:
        values = self.t.values(3 * self._count(), word[2]).reshape(-1, 3)
        if self.section == "POINT_DATA":
            self.fields[word[1]] = values

    def _field(self, word) -> None:
        for _ in range(_count(self.path, word[2])):
            head = (self.t.next_line() or "").split()
            if len(head) < 4:
                raise format_error(self.path, None, f"FIELD {word[1]}: array header 'name components tuples type' "
                                                    "expected")
            name, ncomp, ntup, vtype = head[:4]
            values = self.t.values(_count(self.path, ncomp) * _count(self.path, ntup), vtype,
                                   length=name.lower() in LENGTH_ARRAYS).reshape(-1, _count(self.path, ncomp))
            self._skip_metadata()
            if self.section == "POINT_DATA":
                self.fields[name] = values
            elif self.section is None and name == "grainlab_box" and values.size == 6:
                self.box = (values.reshape(-1)[:3], values.reshape(-1)[3:])


def _count(path, text: str) -> int:
    if not text.isdigit():
        raise format_error(path, None, f"count {text!r}: must be a non-negative integer")
    return int(text)


def _radius_field(path, fields: dict, n: int) -> np.ndarray:
    lower = {k.lower(): v for k, v in fields.items()}
    for name, factor in (("radius", 1.0), ("radii", 1.0), ("diameter", 0.5)):
        if name in lower and lower[name].shape == (n, 1):
            return lower[name][:, 0] * factor
        if name in lower:
            raise format_error(path, None, f"point data {name!r} has {lower[name].shape[1]} components, 1 expected")
    raise format_error(path, None, f"no point data 'radius' (or 'diameter'); found {', '.join(fields) or 'none'}")


def _read_vtu(path) -> Packing:
    import meshio

    import contextlib

    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            mesh = meshio.read(path, file_format="vtu")
    except (Exception, SystemExit) as e:  # meshio raises many types for a bad file, and exits on some
        raise format_error(path, None, f"not a readable VTU file ({type(e).__name__}: {e})") from None
    n = mesh.points.shape[0]
    fields = {k: np.asarray(v, dtype=np.float64).reshape(n, -1) for k, v in mesh.point_data.items()}
    return Packing(np.asarray(mesh.points, dtype=np.float64), _radius_field(path, fields, n),
                   rows=np.arange(1, n + 1))


# -- writing -------------------------------------------------------------------------------------------
def write_vtk(path, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """``p`` (SI) as a legacy VTK file of points with point data radius and diameter and the box as the
    field ``grainlab_box``: binary in metres, ASCII in another unit ``scale`` (m per unit)."""
    lo, hi = bounds(p)
    if scale == 1:
        write_atomic(path, vtk_points(p.pos, {"radius": p.radius, "diameter": 2.0 * p.radius},
                                      box=np.concatenate([lo, hi])))
        return
    n = p.n
    x, y, z, r = sphere_columns(p, scale)
    head = ["# vtk DataFile Version 3.0", "grainlab bodies", "ASCII", "DATASET POLYDATA", "FIELD FieldData 1",
            "grainlab_box 6 1 double", " ".join(length_text(v, scale) for v in (*lo, *hi)), f"POINTS {n} double"]
    cells = "\n".join(f"1 {k}" for k in range(n))
    d = [length_text(2.0 * v, scale) for v in p.radius]
    text = ("\n".join(head) + "\n" + join_rows(x, y, z) + f"VERTICES {n} {2 * n}\n{cells}\nPOINT_DATA {n}\n"
            "SCALARS radius double 1\nLOOKUP_TABLE default\n" + join_rows(r) +
            "SCALARS diameter double 1\nLOOKUP_TABLE default\n" + join_rows(d))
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
