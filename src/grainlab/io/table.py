"""Format ``table``: columns x y z r (CSV or whitespace; an optional header naming them; ``#`` comments),
the box in a ``# box`` comment."""

from __future__ import annotations

import re
from decimal import Decimal

from grainlab.io.packing import (UNITS, Packing, bounds, box_comment, format_error, join_rows, read_box_comment,
                                 read_columns, read_lines, sphere_columns, split_fields)
from grainlab.io.results import write_atomic


def read_table(path, scale: Decimal = UNITS["m"]) -> Packing:
    lines = read_lines(path)
    names = {"x": 0, "y": 1, "z": 2, "r": 3}
    start = 0
    for k, line in enumerate(lines):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = [f.lower() for f in split_fields(text)]
        if not re.match(r"^[-+.\d]", fields[0]):  # a header
            alias = {"radius": "r", "rad": "r"}
            fields = [alias.get(f, f) for f in fields]
            missing = [c for c in ("x", "y", "z", "r") if c not in fields]
            if missing:
                raise format_error(path, k + 1, f"header {line.strip()!r} lacks column {', '.join(missing)} "
                                                "(x, y, z, r)")
            names = {c: fields.index(c) for c in ("x", "y", "z", "r")}
            start = k + 1
        break
    a, rows = read_columns(path, lines, names, start, scale)
    return Packing(a[:, :3], a[:, 3], box=read_box_comment(path, lines, scale), rows=rows)


def write_table(path, p: Packing, scale: Decimal = UNITS["m"]) -> None:
    """``p`` (SI) as a CSV table, lengths in the unit ``scale`` (m per unit)."""
    text = box_comment(*bounds(p), scale) + "x,y,z,r\n" + join_rows(*sphere_columns(p, scale)).replace(" ", ",")
    write_atomic(path, text.encode())
