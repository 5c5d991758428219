"""Format ``yade``: YADE ``export.text`` / ``export.textExt`` files, ``#format x_y_z_r`` (or
``x_y_z_r_matId``, ...); grainlab writes the box in a ``# box`` comment, which YADE skips."""

from __future__ import annotations

from decimal import Decimal

from grainlab.io.packing import (UNITS, Packing, bounds, box_comment, format_error, join_rows, read_box_comment,
                                 read_columns, read_lines, sphere_columns)
from grainlab.io.results import write_atomic


def read_yade(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = read_lines(path)
    fmt, row = "x_y_z_r", None
    for k, line in enumerate(lines, start=1):
        if line.startswith("#format"):
            fmt, row = (line.split()[1] if len(line.split()) > 1 else ""), k
            break
    known = {"x_y_z_r": 0, "x_y_z_r_matId": 0, "x_y_z_r_attrs": 0, "id_x_y_z_r_matId": 1}
    if fmt not in known:
        raise format_error(path, row, f"YADE format {fmt!r} is not one of {', '.join(known)}")
    s = known[fmt]
    a, rows = read_columns(path, lines, {"x": s, "y": s + 1, "z": s + 2, "r": s + 3}, scale=scale)
    return Packing(a[:, :3], a[:, 3], box=read_box_comment(path, lines, scale), rows=rows)


def write_yade(path, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """``p`` (SI) as a YADE text file (``#format x_y_z_r``), lengths in the unit ``scale`` (m per unit)."""
    head = "#format x_y_z_r\n# grainlab export\n" + box_comment(*bounds(p), scale)
    text = head + join_rows(*sphere_columns(p, scale))
    write_atomic(path, text.encode())
