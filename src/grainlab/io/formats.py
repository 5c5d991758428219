"""The exchange formats of packings, by name: each one's reader and writer, and :func:`write`.

| format          | file                                                                                   |
|---|---|
| `table`         | columns x y z r (CSV or whitespace; optional header naming them; `#` comments)          |
| `yade`          | YADE ``export.text`` / ``export.textExt``: ``#format x_y_z_r`` (or ``x_y_z_r_matId``)  |
| `liggghts-data` | LIGGGHTS/LAMMPS data file, ``atom_style granular`` (sphere): id type diameter density x y z |
| `liggghts-dump` | LIGGGHTS/LAMMPS dump (``dump custom``): ``ITEM: ATOMS`` with x y z and radius or diameter; the last frame |
| `vtk`           | legacy VTK (ASCII or binary) POLYDATA or UNSTRUCTURED_GRID with point data ``radius`` (or ``diameter``); ``.vtu`` through meshio |
| `polyhedra`     | grainlab's exchange file of rounded convex polyhedra: one self-contained JSON file, shapes and bodies |

Each format's reader and writer are in the module of its name: :mod:`grainlab.io.table`,
:mod:`grainlab.io.yade`, :mod:`grainlab.io.liggghts` (both LIGGGHTS formats), :mod:`grainlab.io.vtk` and
:mod:`grainlab.io.polyhedra` (which specifies its file). Sphere files are read into a
:class:`grainlab.io.packing.Packing`, which keeps, for each body, the line of the file it came from, so
that every error names the file, the row and the problem; :mod:`grainlab.io.packing` says how lengths
are converted between units. A polyhedra file names its own unit, so its reader,
:func:`grainlab.io.polyhedra.read_polyhedra`, takes the unit's name rather than a scale, and is not in
:data:`READERS`.
"""

from __future__ import annotations

from decimal import Decimal

from grainlab.io import liggghts, polyhedra, table, vtk, yade
from grainlab.io.packing import UNITS, Packing

SPHERE_FORMATS = ("table", "yade", "liggghts-data", "liggghts-dump", "vtk")
FORMATS = SPHERE_FORMATS + ("polyhedra",)  # polyhedra: rounded convex polyhedra, shapes included

# sphere format → reader(path, scale) → Packing (lengths in metres; scale: the file's metres per unit)
READERS = {"table": table.read_table, "yade": yade.read_yade, "liggghts-data": liggghts.read_liggghts_data,
           "liggghts-dump": liggghts.read_liggghts_dump, "vtk": vtk.read_vtk}
# format → writer(path, packing, scale): a Packing (Polyhedra for "polyhedra") in SI, lengths written in the unit
WRITERS = {"table": table.write_table, "yade": yade.write_yade, "liggghts-data": liggghts.write_liggghts_data,
           "liggghts-dump": liggghts.write_liggghts_dump, "vtk": vtk.write_vtk, "polyhedra": polyhedra.write_polyhedra}


def write(path, fmt: str, p: Packing | polyhedra.Polyhedra, scale: Decimal = UNITS["m"]) -> None:
    """Write ``p`` (SI) in format ``fmt``, lengths in the unit ``scale`` (m per unit); the box and the
    density go where the format has a place for them. Format ``polyhedra`` takes
    :class:`grainlab.io.polyhedra.Polyhedra`, the others :class:`grainlab.io.packing.Packing`."""
    if (fmt == "polyhedra") != isinstance(p, polyhedra.Polyhedra):
        raise ValueError(f"--format = {fmt!r}: polyhedra are written in format 'polyhedra' only, and only "
                         "polyhedra are")
    if fmt not in WRITERS:
        raise ValueError(f"--format = {fmt!r}: must be one of {', '.join(FORMATS)}")
    WRITERS[fmt](path, p, scale)
