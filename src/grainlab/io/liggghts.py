"""Formats ``liggghts-data`` and ``liggghts-dump``: LIGGGHTS/LAMMPS data files (``atom_style granular``,
spheres: id type diameter density x y z) and dumps (``dump custom``: ``ITEM: ATOMS`` with x y z and radius
or diameter; the last frame is read). Both hold an orthogonal box of their own."""

from __future__ import annotations

import re
from decimal import Decimal

import numpy as np

from grainlab.io.packing import (UNITS, Packing, bounds, format_error, join_rows, length_text, parse_number,
                                 read_columns, read_lines, sphere_columns)
from grainlab.io.results import write_atomic


def read_liggghts_data(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = read_lines(path)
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
                box[axis] = (parse_number(path, k, m.group(1), f"{a}lo", scale),
                             parse_number(path, k, m.group(2), f"{a}hi", scale))
        if re.match(r"^\S+\s+\S+\s+\S+\s+xy\s+xz\s+yz$", text):
            raise format_error(path, k, "a triclinic box (xy xz yz): only orthogonal boxes are supported")
        if text.split()[0] == "Atoms":
            atoms = k
            break
    if atoms is None:
        raise format_error(path, None, "no 'Atoms' section (a LIGGGHTS data file, atom_style granular)")
    if n is None:
        raise format_error(path, None, "no 'N atoms' line in the header")
    body, rows = [], []
    for k in range(atoms, len(lines)):  # lines after the Atoms keyword (0-based index k is row k + 1)
        text = lines[k].split("#", 1)[0].strip()
        if not text:
            continue
        if re.match(r"^[A-Za-z]", text) or len(body) == n:
            break  # the next section (Velocities, ...)
        fields = text.split()
        if len(fields) < 7:
            raise format_error(path, k + 1, f"{len(fields)} columns, 7 needed (id type diameter density x y z)")
        body.append([parse_number(path, k + 1, f, w, scale)
                     for f, w in zip(fields[:7], ("id", "type", "diameter", "density", "x", "y", "z"))])
        rows.append(k + 1)
    if len(body) != n:
        raise format_error(path, None, f"{len(body)} atoms in the Atoms section, the header says {n}")
    a = np.array(body)
    order = _by_id(path, a[:, 0], np.array(rows))
    a, rows = a[order], np.array(rows)[order]
    lohi = (np.array([b[0] for b in box]), np.array([b[1] for b in box])) if all(b is not None for b in box) else None
    return Packing(a[:, 4:7], 0.5 * a[:, 2], density=a[:, 3], box=lohi, rows=rows)


def read_liggghts_dump(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = read_lines(path)
    starts = [k for k, line in enumerate(lines) if line.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise format_error(path, None, "no 'ITEM: TIMESTEP' (a LIGGGHTS dump file)")
    k = starts[-1]
    box, n, cols, first = None, None, None, None
    while k < len(lines):
        line = lines[k]
        if line.startswith("ITEM: NUMBER OF ATOMS"):
            text = lines[k + 1].strip() if k + 1 < len(lines) else ""
            if not text.isdigit():
                raise format_error(path, k + 2, f"number of atoms {text!r}: must be an integer >= 1")
            n = int(text)
        elif line.startswith("ITEM: BOX BOUNDS"):
            if "xy" in line.split():
                raise format_error(path, k + 1, "a triclinic box: only orthogonal boxes are supported")
            b = [lines[k + 1 + j].split()[:2] if k + 1 + j < len(lines) else [] for j in range(3)]
            for j, pair in enumerate(b):
                if len(pair) != 2:
                    raise format_error(path, k + 2 + j, "box bounds: two numbers (lo hi) expected")
            b = [[parse_number(path, k + 2 + j, v, "box bound", scale) for v in pair] for j, pair in enumerate(b)]
            box = (np.array([r[0] for r in b]), np.array([r[1] for r in b]))
        elif line.startswith("ITEM: ATOMS"):
            cols = line.split()[2:]
            first = k + 1
            break
        k += 1
    if cols is None or n is None:
        raise format_error(path, None, "no 'ITEM: NUMBER OF ATOMS' and 'ITEM: ATOMS' in the last frame")
    scaled = all(c in cols for c in ("xs", "ys", "zs")) and "x" not in cols
    xyz = ("xs", "ys", "zs") if scaled else ("x", "y", "z")
    size = "radius" if "radius" in cols else "diameter" if "diameter" in cols else None
    missing = [c for c in xyz if c not in cols] + ([] if size else ["radius (or diameter)"])
    if missing:
        raise format_error(path, first, f"ITEM: ATOMS lacks column {', '.join(missing)}")
    names = {c: cols.index(c) for c in xyz}  # xs, ys, zs are fractions of the box: not lengths
    names[size] = cols.index(size)
    if "id" in cols:
        names["id"] = cols.index("id")
    a, rows = read_columns(path, lines[: first + n], names, first, scale)
    if a.shape[0] != n:
        raise format_error(path, None, f"{a.shape[0]} atoms in the last frame, its header says {n}")
    pos = a[:, :3]
    if scaled:
        if box is None:
            raise format_error(path, None, "scaled coordinates (xs ys zs) without ITEM: BOX BOUNDS")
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
        raise format_error(path, int(rows[k]), f"atom id {int(ids[k])} already used on row "
                                               f"{int(rows[order[same[0]]])}")
    return order


def write_liggghts_data(path, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """``p`` (SI) as a LIGGGHTS data file (atom_style granular), lengths in the unit ``scale`` (m per unit);
    the density 2650 kg/m³ where ``p`` has none."""
    n, (lo, hi) = p.n, bounds(p)
    density = p.density if p.density is not None else np.full(n, 2650.0)
    head = ["LIGGGHTS data file (atom_style granular) written by grainlab", "", f"{n} atoms", "1 atom types", ""]
    head += [f"{length_text(lo[k], scale)} {length_text(hi[k], scale)} {a}lo {a}hi" for k, a in enumerate("xyz")]
    ids = [str(k + 1) for k in range(n)]
    body = join_rows(ids, ["1"] * n, [length_text(2.0 * v, scale) for v in p.radius],
                     [repr(float(v)) for v in density], *sphere_columns(p, scale)[:3])
    write_atomic(path, ("\n".join(head) + "\n\nAtoms\n\n" + body).encode())


def write_liggghts_dump(path, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """``p`` (SI) as one frame of a LIGGGHTS dump (id type x y z radius), lengths in the unit ``scale``."""
    n, (lo, hi) = p.n, bounds(p)
    head = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS ff ff ff"]
    head += [f"{length_text(lo[k], scale)} {length_text(hi[k], scale)}" for k in range(3)]
    head.append("ITEM: ATOMS id type x y z radius")
    body = join_rows([str(k + 1) for k in range(n)], ["1"] * n, *sphere_columns(p, scale))
    write_atomic(path, ("\n".join(head) + "\n" + body).encode())
