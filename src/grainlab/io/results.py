"""Result files, written atomically (temporary file in the same folder, then rename): a half-written
file never carries the final name. Curves are CSV, summaries JSON, samples NPZ.

Samples and checkpoints carry a format tag, a format version and SHA-256 checksums of their arrays
and of their metadata; reading checks them all and never unpickles (``allow_pickle=False``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

SAMPLE_FORMAT = "grainlab-sample"
SAMPLE_VERSION = 1
SAMPLE_ARRAYS = ("pos", "radius", "density", "wall_point", "wall_normal")
# polyhedral samples add the orientations, sizes, shapes and the shape table they index
POLYHEDRON_ARRAYS = ("quat", "size", "shape", "shape_verts", "shape_vstart", "shape_tris", "shape_tstart",
                     "shape_rounding")  # and, optionally, "shape_names" (str)
_UMASK = os.umask(0)
os.umask(_UMASK)


def write_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _clean(value):
    """JSON-safe copy: NumPy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_json(path, obj: dict) -> None:
    write_atomic(path, (json.dumps(_clean(obj), indent=2) + "\n").encode())


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    return repr(x) if math.isfinite(x) else ""


def write_csv(path, columns, rows) -> None:
    """CSV with a header row, written atomically: numbers to the last digit (``repr``), text as it is,
    None and non-finite values empty."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(x) for x in r])
    write_atomic(path, buf.getvalue().encode())


def read_csv_rows(path, label: str) -> list[dict]:
    """Rows of a user CSV file as dicts (lines starting with ``#`` are comments, e.g. the data's source);
    ``ValueError`` starting with ``label 'path':`` when unreadable."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{label} {str(path)!r}: no such file")
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(line for line in f if not line.lstrip().startswith("#")))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{label} {str(path)!r}: not a readable CSV file ({e})") from None


def _checksum(arrays: dict, names) -> str:
    h = hashlib.sha256()
    for name in names:
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _meta_checksum(meta) -> str:
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()


def save_npz(path, fmt: str, version: int, arrays: dict, meta: dict, compress: bool = True) -> None:
    """An NPZ file of ``arrays`` (plain dtypes only) behind a JSON header: format tag, version, the array
    names, ``meta``, and SHA-256 checksums of the arrays and of ``meta``; written atomically."""
    names = list(arrays)
    meta = _clean(meta)
    header = {"format": fmt, "version": version, "arrays": names, "checksum": _checksum(arrays, names),
              "meta_checksum": _meta_checksum(meta), "meta": meta}
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, header=np.array(json.dumps(_clean(header))), **arrays)
    write_atomic(path, buf.getvalue())


def load_npz(path, fmt: str, version: int, label: str, names=None) -> tuple[dict, dict]:
    """Read a file written by :func:`save_npz` (``names``: the arrays of files that predate the name
    list); ``ValueError`` starting with ``label 'path':`` if it is missing, unreadable, foreign, of
    another version or corrupted. Never unpickles."""
    path = Path(path)
    where = f"{label} {str(path)!r}"
    if not path.is_file():
        raise ValueError(f"{where}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            tag = header.get("format") if isinstance(header, dict) else None
            if tag != fmt:
                raise ValueError(f"{where}: not a grainlab {label} (format tag "
                                 f"{'missing' if tag is None else repr(tag)})")
            names = header.get("arrays", names)
            arrays = {k: z[k] for k in names}
    except ValueError as e:
        if str(e).startswith(where):
            raise
        raise ValueError(f"{where}: not a readable grainlab {label} ({type(e).__name__}: {e})") from None
    except (OSError, KeyError, TypeError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise ValueError(f"{where}: not a readable grainlab {label} ({type(e).__name__}: {e})") from None
    if header.get("version") != version:
        raise ValueError(f"{where}: format version {header.get('version')!r}, this grainlab reads version {version}")
    meta = header.get("meta", {})
    if header.get("checksum") != _checksum(arrays, names) or (
            "meta_checksum" in header and header["meta_checksum"] != _meta_checksum(meta)):
        raise ValueError(f"{where}: checksum mismatch, the file is corrupted")
    return arrays, meta


def save_sample(path, arrays: dict, meta: dict) -> None:
    """Save a sample: ``arrays`` holds :data:`SAMPLE_ARRAYS` (SI units), ``meta`` JSON-able metadata."""
    stored = {k: np.asarray(arrays[k], dtype=np.float64) for k in SAMPLE_ARRAYS}
    stored.update({k: np.asarray(arrays[k]) for k in (*POLYHEDRON_ARRAYS, "shape_names") if k in arrays})
    save_npz(path, SAMPLE_FORMAT, SAMPLE_VERSION, stored, meta)


def load_sample(path) -> tuple[dict, dict]:
    """Read a sample written by :func:`save_sample`; ``ValueError`` naming the file on any problem."""
    return load_npz(path, SAMPLE_FORMAT, SAMPLE_VERSION, "sample", names=SAMPLE_ARRAYS)


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
