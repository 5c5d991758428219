"""Packings in and out: a grainlab sample from a packing written by another code, and a sample or a run
written for it (``grainlab import``, ``grainlab export``; the formats are :mod:`grainlab.io.formats`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grainlab import __version__
from grainlab.engine.walls import box as box_walls
from grainlab.experiments import checkpoint
from grainlab.io import formats, packing, polyhedra, results
from grainlab.lab import preparation


def _check_exchange(fmt: str, units: str, axis: str, out: Path) -> None:
    if fmt not in formats.FORMATS:
        raise ValueError(f"--format = {fmt!r}: must be one of {', '.join(formats.FORMATS)}")
    if units not in packing.UNITS:
        raise ValueError(f"--units = {units!r}: must be one of {', '.join(packing.UNITS)}")
    if axis not in ("x", "y", "z"):
        raise ValueError(f"--axis = {axis!r}: must be x, y or z")
    if not out.parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: folder {str(out.parent)!r} does not exist")


def import_packing(file, fmt: str, out, units: str = "m", axis: str = "z", box=None, density: float = 2650.0,
                   overlap_tol: float = 0.05) -> dict:
    """A grainlab sample (``out``, the file ``grainlab triaxial --sample`` takes) from a packing written by
    another code (:mod:`grainlab.io.formats`). ``units``: the file's length unit; ``axis``: its axial direction
    (made z); ``box``: (lo, hi) in the file's units and axes, or None for the file's box if it has one, else
    the spheres' bounding box. Returns the sample's metadata."""
    _check_exchange(fmt, units, axis, Path(out))
    from grainlab.validate import check_number

    density = check_number("--density", density, 0.0, None, lo_open=True)
    overlap_tol = check_number("--overlap-tol", overlap_tol, 0.0, 1.0)
    out = Path(out)
    if fmt == "polyhedra":
        return _import_polyhedra(file, out, units, axis, box, overlap_tol)
    scale = packing.UNITS[units]
    try:
        raw = formats.READERS[fmt](file, scale)
    except packing.FormatError:
        raise
    except (ValueError, IndexError, TypeError, AttributeError, KeyError, OSError) as e:  # a damaged file
        raise packing.FormatError(f"{str(file)!r}: not a readable {fmt} file ({type(e).__name__}: {e})") from None
    if box is not None:
        raw.box = tuple(np.array([packing.to_metres(repr(float(v)), scale) for v in b]) for b in box)
        where = "given"
    elif raw.box is not None:
        where = "file"
    else:
        raw.box = (np.min(raw.pos - raw.radius[:, None], axis=0), np.max(raw.pos + raw.radius[:, None], axis=0))
        where = "bounding box of the spheres"
    p = packing.to_grainlab(raw, axis)
    packing.check(file, p, p.box, overlap_tol)
    rho = p.density if p.density is not None else np.full(p.n, density)
    if np.any(~(rho > 0)):
        b = int(np.argmax(~(rho > 0)))
        raise packing.FormatError(f"{str(file)!r}: row {int(p.rows[b])}: density {float(rho[b])!r}: must be > 0")
    walls = box_walls(*p.box)
    arrays = dict(zip(results.SAMPLE_ARRAYS, (p.pos, p.radius, rho, walls.point, walls.normal)))
    meta = {"grainlab": __version__, "imported": {"file": str(Path(file).resolve()), "sha256": results.file_sha256(file),
                                                  "format": fmt, "units": units, "axis": axis, "box": where,
                                                  "overlap_tol": overlap_tol}, "n": p.n}
    results.save_sample(out, arrays, meta)
    return meta


def export_packing(source, fmt: str, out, units: str = "m", axis: str = "z") -> dict:
    """Write a sample file or the last state of a run folder (its checkpoint) in format ``fmt``."""
    _check_exchange(fmt, units, axis, Path(out))
    source, out = Path(source), Path(out)
    if source.is_dir():
        latest = checkpoint.read_latest(source)
        if latest is None:
            raise ValueError(f"run {str(source)!r}: has no checkpoint to export")
        sim = latest[0].sim
        arrays = preparation.sample_arrays(sim)
        names = sim.shapes.names if sim.rigid else None
    else:
        arrays, _ = results.load_sample(source)
        names = [str(s) for s in arrays["shape_names"]] if "shape_names" in arrays else None
    polyhedral = "quat" in arrays
    if polyhedral and fmt != "polyhedra":
        raise ValueError(f"--format {fmt}: {str(source)!r} holds {arrays['size'].shape[0]} polyhedra, which a sphere "
                         f"format cannot carry (only their bounding spheres would remain); use --format polyhedra")
    if fmt == "polyhedra" and not polyhedral:
        raise ValueError(f"--format polyhedra: {str(source)!r} holds spheres, not polyhedra; use a sphere format "
                         f"({', '.join(formats.SPHERE_FORMATS)})")
    if polyhedral:
        stored = polyhedra.Polyhedra(arrays["pos"], arrays["size"], arrays["quat"], arrays["shape"],
                                     arrays["density"], _templates(arrays, names), preparation.sample_box(arrays))
        p = packing.from_grainlab(stored, axis)
        formats.write(out, fmt, p, packing.UNITS[units])
        return {"out": str(out), "format": fmt, "n": p.n, "shapes": len(p.shapes), "units": units, "axis": axis}
    stored = packing.Packing(arrays["pos"], arrays["radius"], arrays["density"], preparation.sample_box(arrays))
    p = packing.from_grainlab(stored, axis)
    formats.write(out, fmt, p, packing.UNITS[units])
    return {"out": str(out), "format": fmt, "n": p.n, "units": units, "axis": axis}


def _templates(arrays: dict, names=None) -> list:
    """The templates of a polyhedral sample as :class:`grainlab.shapes.polyhedron.Polyhedron` objects that
    keep the stored vertices and triangles bit for bit (descriptors and mass properties re-derived)."""
    import dataclasses

    from grainlab.shapes.polyhedron import polyhedron

    vs, ts, rr = arrays["shape_vstart"], arrays["shape_tstart"], arrays["shape_rounding"]
    out = []
    for k in range(rr.shape[0]):
        name = names[k] if names is not None and len(names) == rr.shape[0] and names[k] else f"shape-{k}"
        verts = np.array(arrays["shape_verts"][vs[k]:vs[k + 1]], dtype=np.float64)
        tris = np.array(arrays["shape_tris"][ts[k]:ts[k + 1]], dtype=np.int32) - np.int32(vs[k])
        fresh = polyhedron(verts, float(rr[k]), name=name, convex_hull=False)
        out.append(dataclasses.replace(fresh, verts=verts, tris=tris))
    return out


def _import_polyhedra(file, out: Path, units: str, axis: str, box, overlap_tol: float) -> dict:
    """import_packing for format ``polyhedra``: a polyhedral sample file (results.POLYHEDRON_ARRAYS)."""
    from grainlab.shapes.table import ShapeTable

    try:
        raw = polyhedra.read_polyhedra(file, units)
    except packing.FormatError:
        raise
    except (ValueError, IndexError, TypeError, AttributeError, KeyError, OSError) as e:  # a damaged file
        raise packing.FormatError(f"{str(file)!r}: not a readable polyhedra file ({type(e).__name__}: {e})") from None
    where = "file"
    if box is not None:
        scale = packing.UNITS[units]
        raw.box = tuple(np.array([packing.to_metres(repr(float(v)), scale) for v in b]) for b in box)
        where = "given"
    p = packing.to_grainlab(raw, axis)
    polyhedra.check_polyhedra(file, p, p.box, overlap_tol)
    table = ShapeTable.of(p.shapes)
    walls = box_walls(*p.box)
    arrays = dict(zip(results.SAMPLE_ARRAYS, (p.pos, p.size * table.bound[p.shape], p.density, walls.point,
                                              walls.normal)))
    arrays.update(quat=p.quat, size=p.size, shape=np.asarray(p.shape, dtype=np.int32), shape_verts=table.verts,
                  shape_vstart=table.vstart, shape_tris=table.tris, shape_tstart=table.tstart,
                  shape_rounding=table.rounding,
                  shape_names=np.array(table.names or [f"shape-{k}" for k in range(table.n)]))
    meta = {"grainlab": __version__, "imported": {"file": str(Path(file).resolve()), "sha256": results.file_sha256(file),
                                                  "format": "polyhedra", "units": units, "axis": axis, "box": where,
                                                  "overlap_tol": overlap_tol, "shapes": table.names}, "n": p.n}
    results.save_sample(out, arrays, meta)
    return meta
