"""Sphere packings as exchange files hold them: the :class:`Packing` record, :class:`FormatError`, the
length units, the parsing and writing helpers that the format modules share, the turn of a file's axial
direction into grainlab's z and back, and the check of an imported packing.

Units: a file's lengths are in ``units`` (m, cm, mm or µm); the conversion shifts the decimal point of
the numbers as written (exact decimal arithmetic), and numbers are written as the shortest decimal that
reads back to the same double (``repr``). So a text round trip, export then import, gives back the same
doubles in any unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import numpy as np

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

    def permuted(self, perm, q=None) -> Packing:
        """The packing with its axes permuted by ``perm`` (a rotation; spheres have no orientation ``q``)."""
        box = None if self.box is None else (self.box[0][perm], self.box[1][perm])
        return Packing(self.pos[:, perm], self.radius, self.density, box, self.rows)


class FormatError(ValueError):
    """A file that cannot be read as the stated format: the message names the file and the row."""


def format_error(path, row, problem) -> FormatError:
    """The error of ``problem`` in file ``path`` at line ``row`` (None: the file as a whole)."""
    where = f"{str(path)!r}" + (f": row {row}" if row is not None else "")
    return FormatError(f"{where}: {problem}")


# -- reading -------------------------------------------------------------------------------------------
LENGTHS = {"x", "y", "z", "r", "radius", "diameter", "xlo", "xhi", "ylo", "yhi", "zlo", "zhi", "box bound"}


def parse_number(path, row, text, what, scale: Decimal = UNITS["m"]) -> float:
    """``text`` as a float; lengths (``what`` in :data:`LENGTHS`) converted to metres by ``scale``."""
    try:
        if "_" in text:
            raise ValueError
        v = float(text)
    except ValueError:
        raise format_error(path, row, f"{what} = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise format_error(path, row, f"{what} = {text!r} is not finite")
    return to_metres(text, scale) if what in LENGTHS else v


def to_metres(text: str, scale: Decimal) -> float:
    """A length written ``text`` in the unit ``scale`` (m per unit), in metres: the double nearest to the
    exact decimal product."""
    return float(text) if scale == 1 else float(Decimal(text) * scale)


def read_lines(path) -> list[str]:
    """The lines of text file ``path``."""
    path = Path(path)
    if not path.is_file():
        raise format_error(path, None, "no such file")
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()  # a byte-order mark (spreadsheets) is dropped
    except UnicodeDecodeError:
        raise format_error(path, None, "not a text file") from None


def split_fields(text: str) -> list[str]:
    """A row's fields: split at each comma if it has one (an empty cell stays an empty field), else at
    whitespace."""
    return [f.strip() for f in text.split(",")] if "," in text else text.split()


def read_columns(path, lines, names, first_row=0, scale=UNITS["m"]):
    """Rows of whitespace or comma separated numbers whose columns ``names`` (index by name) are taken."""
    data, rows = [], []
    for k, line in enumerate(lines[first_row:], start=first_row + 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = split_fields(text)
        need = max(names.values()) + 1
        if len(fields) < need:
            raise format_error(path, k, f"{len(fields)} columns, {need} needed ({', '.join(names)})")
        data.append([parse_number(path, k, fields[i], name, scale) for name, i in names.items()])
        rows.append(k)
    if not data:
        raise format_error(path, None, "no bodies")
    return np.array(data, dtype=np.float64), np.array(rows)


def read_box_comment(path, lines, scale):
    """The box of a ``# box xlo ylo zlo xhi yhi zhi`` comment (written by grainlab), or None."""
    for k, line in enumerate(lines, start=1):
        if line.startswith("# box "):
            v = line.split()[2:]
            if len(v) != 6:
                raise format_error(path, k, "box comment: six numbers xlo ylo zlo xhi yhi zhi expected")
            v = [parse_number(path, k, x, "box bound", scale) for x in v]
            return np.array(v[:3]), np.array(v[3:])
    return None


# -- writing -------------------------------------------------------------------------------------------
def length_text(v: float, scale: Decimal = UNITS["m"]) -> str:
    """A length in metres as the decimal of the file's unit that reads back to the same double."""
    text = repr(float(v))
    return text if scale == 1 else str(Decimal(text) / scale)


def bounds(p: Packing) -> tuple:
    """(lo, hi): the packing's box, or the spheres' bounding box if it has none."""
    if p.box is not None:
        return p.box
    return np.min(p.pos - p.radius[:, None], axis=0), np.max(p.pos + p.radius[:, None], axis=0)


def sphere_columns(p: Packing, scale: Decimal) -> list[list[str]]:
    """The columns x, y, z, r of the spheres as text in the unit ``scale``."""
    xyz = [[length_text(v, scale) for v in p.pos[:, k]] for k in range(3)]
    return xyz + [[length_text(v, scale) for v in p.radius]]


def join_rows(*cols) -> str:
    """Lines of the columns' cells, separated by a space."""
    return "\n".join(" ".join(v for v in r) for r in zip(*cols)) + "\n"


def box_comment(lo, hi, scale: Decimal) -> str:
    """The comment line that :func:`read_box_comment` reads (other codes skip it)."""
    return "# box " + " ".join(length_text(v, scale) for v in (*lo, *hi)) + "\n"


# -- conversion and check ------------------------------------------------------------------------------
_TO_Z = {"x": [1, 2, 0], "y": [2, 0, 1], "z": [0, 1, 2]}  # the cyclic permutation that makes ``axis`` z
_FROM_Z = {"x": [2, 0, 1], "y": [1, 2, 0], "z": [0, 1, 2]}  # its inverse
# q of the rotation that makes the file's axial direction z: a cyclic permutation of the axes is the rotation
# by ∓120° about (1, 1, 1); None for the identity
_AXIS_QUAT = {"x": np.array([0.5, -0.5, -0.5, -0.5]), "y": np.array([0.5, 0.5, 0.5, 0.5]), "z": None}


def to_grainlab(p: Packing, axis: str = "z") -> Packing:
    """Turn the axial direction ``axis`` of a file into grainlab's z, by the cyclic permutation of the
    axes (a rotation) that takes it there. ``p``: a :class:`Packing` or a
    :class:`grainlab.io.polyhedra.Polyhedra`, whose orientations the same rotation turns (q ← q_axis ⊗ q)."""
    return p.permuted(_TO_Z[axis], _AXIS_QUAT[axis])


def from_grainlab(p: Packing, axis: str = "z") -> Packing:
    """The inverse of :func:`to_grainlab`."""
    q = _AXIS_QUAT[axis]
    return p.permuted(_FROM_Z[axis], None if q is None else q * np.array([1.0, -1.0, -1.0, -1.0]))


def check(path, p: Packing, box, overlap_tol: float) -> None:
    """Radii > 0; every sphere inside ``box`` (lo, hi), its walls penetrated by at most ``overlap_tol``
    of the radius; no two spheres overlapping by more than ``overlap_tol`` of the smaller radius."""
    from grainlab.engine.broadphase import neighbour_pairs

    rows = p.rows if p.rows is not None else np.arange(1, p.n + 1)
    bad = np.nonzero(~(p.radius > 0))[0]
    if bad.size:
        raise format_error(path, int(rows[bad[0]]), f"radius {float(p.radius[bad[0]])!r} m: must be > 0")
    lo, hi = box
    if np.any(hi <= lo):
        raise FormatError(f"{str(path)!r}: box {lo.tolist()} .. {hi.tolist()} m is empty")
    slack = overlap_tol * p.radius[:, None]
    out = (p.pos - p.radius[:, None] < lo - slack) | (p.pos + p.radius[:, None] > hi + slack)
    if out.any():
        b, k = np.argwhere(out)[0]
        raise format_error(path, int(rows[b]), f"sphere at {p.pos[b].tolist()} (radius {float(p.radius[b])!r}) m "
                                               f"leaves the box along {'xyz'[k]} [{float(lo[k])!r}, "
                                               f"{float(hi[k])!r}] by more than {overlap_tol:g} of its radius "
                                               "(grainlab's axes, axial z, metres)")
    pi, pj = neighbour_pairs(p.pos, p.radius, 1e-12 * float(p.radius.mean()))
    if pi.size:
        d = np.linalg.norm(p.pos[pi] - p.pos[pj], axis=1)
        ratio = (p.radius[pi] + p.radius[pj] - d) / np.minimum(p.radius[pi], p.radius[pj])
        k = int(np.argmax(ratio))
        if ratio[k] > overlap_tol:
            raise format_error(path, int(rows[pi[k]]), f"sphere overlaps the sphere of row {int(rows[pj[k]])} by "
                                                       f"{ratio[k]:.3g} of the smaller radius: more than the "
                                                       f"tolerance {overlap_tol:g} (--overlap-tol)")
