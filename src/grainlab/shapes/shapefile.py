"""The grainlab shape file: one rounded convex polyhedron template as JSON.

Format (version 1; UTF-8 JSON object)::

    {
      "format": "grainlab-shape",          # tag, exactly this string
      "version": 1,                        # integer; this grainlab reads version 1
      "name": "P1",                        # string
      "rounding": 0.0001,                  # relative rounding in (0, 1): sweep radius / volume-equivalent radius
      "vertices": [[x, y, z], ...],        # core vertices [v, 3], unit scale, principal frame (see polyhedron.py)
      "triangles": [[i, j, k], ...],       # hull triangles [t, 3], 0-based indices, outward counter-clockwise
      "descriptors": {...},                # Polyhedron.descriptors(): n_vertices, n_facets, L1, L2, L3,
                                           #   aspect_ratio, sphericity, rounding, volume, surface
      "meta": {...},                       # free-form provenance (JSON object)
      "sha256": "<64 hex digits>"
    }

``sha256`` is the hex SHA-256 of the UTF-8 bytes of the canonical serialisation of the object WITHOUT the
``sha256`` key: ``json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
allow_nan=False)`` (floats as Python's shortest round-trip repr). It is computed on the parsed values, so
re-indenting the file keeps it valid while changing any value breaks it.

:func:`load` does not trust the stored numbers: it re-derives the template from ``vertices`` and
``rounding`` with :func:`grainlab.shapes.polyhedron.polyhedron` (the vertices must all be hull vertices),
and checks that the stored descriptors agree with the recomputed ones to 1e-9 relative (integers exactly).
Every problem raises :class:`ShapeFileError` (a ValueError) with a one-line message starting with the path.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile

import numpy as np

from grainlab.shapes.polyhedron import Polyhedron, polyhedron

FORMAT = "grainlab-shape"
VERSION = 1
REQUIRED = ("format", "version", "name", "rounding", "vertices", "triangles", "descriptors", "meta", "sha256")
DESCRIPTOR_RTOL = 1e-9


class ShapeFileError(ValueError):
    """A shape file that cannot be read, is malformed, altered or inconsistent (message starts with the path)."""


def _plain(x):
    """JSON-ready copy: NumPy scalars and arrays become Python numbers and lists."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return x


def canonical(doc: dict) -> bytes:
    """Canonical bytes of ``doc`` without its ``sha256`` key (see the module docstring)."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False).encode()


def checksum(doc: dict) -> str:
    return hashlib.sha256(canonical(doc)).hexdigest()


def to_document(shape: Polyhedron) -> dict:
    """The JSON object of ``shape``, with its checksum."""
    doc = {"format": FORMAT, "version": VERSION, "name": shape.name, "rounding": float(shape.rounding),
           "vertices": np.asarray(shape.verts, dtype=np.float64).tolist(),
           "triangles": np.asarray(shape.tris, dtype=np.int64).tolist(),
           "descriptors": shape.descriptors(), "meta": _plain(dict(shape.meta))}
    try:
        doc["sha256"] = checksum(doc)
    except (TypeError, ValueError) as e:
        raise ShapeFileError(f"shape {shape.name!r}: meta is not JSON-serialisable ({e})") from None
    return doc


def _dumps(doc: dict) -> str:
    """Readable layout: one key per line, one vertex / triangle per line."""
    lines = []
    for k in REQUIRED:
        v = doc[k]
        if k in ("vertices", "triangles"):
            rows = ",\n".join("    " + json.dumps(row) for row in v)
            lines.append(f'  "{k}": [\n{rows}\n  ]')
        else:
            lines.append(f"  {json.dumps(k)}: {json.dumps(v, sort_keys=True, ensure_ascii=False, allow_nan=False)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def save(shape: Polyhedron, path) -> None:
    """Write ``shape`` to ``path`` atomically (temporary file in the same folder, then os.replace)."""
    path = os.fspath(path)
    text = _dumps(to_document(shape))
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _reject_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def load(path) -> Polyhedron:
    """Read, check and re-derive a template from ``path`` (see the module docstring)."""
    path = os.fspath(path)

    def err(msg):
        return ShapeFileError(f"{path}: {msg}")

    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise err(f"cannot read ({e.strerror or e})") from None
    try:
        doc = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise err(f"truncated or not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except (UnicodeDecodeError, ValueError) as e:
        raise err(f"truncated or not JSON ({e})") from None
    if not isinstance(doc, dict):
        raise err(f"not a grainlab shape file (top level is a JSON {type(doc).__name__}, expected an object)")
    if doc.get("format") != FORMAT:
        raise err(f"format = {doc.get('format')!r}: not a grainlab shape file (expected {FORMAT!r})")
    version = doc.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool)) or version != VERSION:
        raise err(f"version = {version!r}: unsupported (this grainlab reads version {VERSION})")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise err(f"missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    sha = doc["sha256"]
    if not isinstance(sha, str) or checksum(doc) != sha.lower():
        raise err("checksum mismatch: the file was altered (sha256 over the canonical JSON without 'sha256')")

    name, rounding, verts, tris, desc, meta = (doc[k] for k in ("name", "rounding", "vertices", "triangles",
                                                                 "descriptors", "meta"))
    if not isinstance(name, str):
        raise err(f"name = {name!r}: must be a string")
    if not _number(rounding):
        raise err(f"rounding = {rounding!r}: must be a number in (0, 1)")
    if not isinstance(desc, dict):
        raise err(f"descriptors = {type(desc).__name__}: must be a JSON object")
    if not isinstance(meta, dict):
        raise err(f"meta = {type(meta).__name__}: must be a JSON object")
    if not (isinstance(verts, list) and len(verts) >= 4):
        raise err("vertices: must be a list of at least 4 [x, y, z] rows")
    for i, row in enumerate(verts):
        if not (isinstance(row, list) and len(row) == 3 and all(_number(x) and math.isfinite(x) for x in row)):
            raise err(f"vertices[{i}] = {row!r}: must be 3 finite numbers")
    if not (isinstance(tris, list) and len(tris) >= 4):
        raise err("triangles: must be a list of at least 4 [i, j, k] rows")
    nv = len(verts)
    for i, row in enumerate(tris):
        ok = isinstance(row, list) and len(row) == 3 and all(
            isinstance(x, int) and not isinstance(x, bool) and 0 <= x < nv for x in row)
        if not ok:
            raise err(f"triangles[{i}] = {row!r}: must be 3 integer vertex indices in [0, {nv - 1}]")

    try:
        shape = polyhedron(np.array(verts, dtype=np.float64), rounding, name=name, convex_hull=False, meta=meta)
    except ValueError as e:
        raise err(str(e)) from None
    if shape.verts.shape[0] != nv:
        raise err(f"vertices: {nv} stored but the convex hull has {shape.verts.shape[0]} vertices")
    if shape.tris.shape[0] != len(tris):
        raise err(f"triangles: {len(tris)} stored but the convex hull has {shape.tris.shape[0]} triangles")

    fresh = shape.descriptors()
    for key, value in fresh.items():
        if key not in desc:
            raise err(f"descriptors: missing {key!r}")
        stored = desc[key]
        if isinstance(value, int):
            ok = isinstance(stored, int) and not isinstance(stored, bool) and stored == value
        else:
            ok = _number(stored) and abs(stored - value) <= DESCRIPTOR_RTOL * max(abs(stored), abs(value))
        if not ok:
            raise err(f"descriptors: {key} = {stored!r} stored but {value!r} recomputed "
                      f"(allowed relative difference {DESCRIPTOR_RTOL:g})")
    return shape
