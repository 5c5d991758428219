"""Reports of a run: PNG plots of the history, a rendered image of the sample, VTK files for ParaView,
and the comparison with laboratory curves.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from grainlab.io.results import read_csv_rows, write_atomic
from grainlab.io.vtk import vtk_points, vtk_polyhedra
from grainlab.lab.triaxial import COLUMNS


def write_vtk(path, sim) -> None:
    """Legacy binary VTK unstructured grid of the bodies. Spheres: points, one vertex cell each, and point
    data radius, diameter, id and velocity (SI); open in ParaView and glyph spheres scaled by
    ``diameter``. Polyhedra: one polyhedron cell per body (its core hull, in place), with cell data id,
    shape, size (volume-equivalent radius) and velocity."""
    p = sim.particles
    if sim.rigid:
        points, body, tris, body_tri = world_hulls(sim)
        data = {"id": p.id, "shape": p.shape, "size": p.size, "velocity": p.vel}
        write_atomic(path, vtk_polyhedra(points, body, tris, body_tri, data))
        return
    data = {"radius": p.radius, "diameter": 2.0 * p.radius, "id": p.id, "velocity": p.vel}
    write_atomic(path, vtk_points(p.pos, data, "UNSTRUCTURED_GRID"))


def world_hulls(sim):
    """Core hulls of every polyhedron in the world frame: points [V, 3], their body [V], triangles [T, 3]
    (global point ids) and their body [T]."""
    from grainlab.engine.quaternion import rotation_matrices

    p, s = sim.particles, sim.shapes
    nv = np.diff(s.vstart)[p.shape]
    nt = np.diff(s.tstart)[p.shape]
    body = np.repeat(np.arange(p.n), nv)
    first = np.concatenate([[0], np.cumsum(nv)[:-1]])
    local = np.arange(body.shape[0]) - first[body]
    v = s.verts[s.vstart[p.shape][body] + local]
    q = rotation_matrices(p.quat)
    points = p.pos[body] + p.size[body][:, None] * np.einsum("nij,nj->ni", q[body], v)
    body_tri = np.repeat(np.arange(p.n), nt)
    tfirst = np.concatenate([[0], np.cumsum(nt)[:-1]])
    tri = s.tris[s.tstart[p.shape][body_tri] + np.arange(body_tri.shape[0]) - tfirst[body_tri]]
    tris = tri - s.vstart[p.shape][body_tri][:, None] + first[body_tri][:, None]
    return points, body, tris, body_tri


def pyplot():
    """matplotlib.pyplot on the Agg canvas (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png_bytes(fig, dpi: int = 120) -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    pyplot().close(fig)
    return buf.getvalue()


def save_png(fig, path) -> None:
    """The figure as a PNG file, written atomically; the figure is closed."""
    write_atomic(path, png_bytes(fig))


def render_sample(path, sim, view_axis: int = 1) -> None:
    """Image of the sample seen along ``view_axis`` (default y), as Fig. 5: spheres coloured by diameter,
    polyhedra (their projected outlines) coloured by shape; painter's order, nearest last."""
    plt = pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon

    p = sim.particles
    axes = [a for a in range(3) if a != view_axis]
    order = np.argsort(-p.pos[:, view_axis])
    fig, ax = plt.subplots(figsize=(5, 6.5))
    if sim.rigid:
        from scipy.spatial import ConvexHull

        points, body, _, _ = world_hulls(sim)
        start = np.searchsorted(body, np.arange(p.n + 1))
        patches = []
        for k in order:
            xy = points[start[k]:start[k + 1]][:, axes]
            patches.append(Polygon(xy[ConvexHull(xy).vertices], closed=True))
        names = sim.shapes.names or [f"shape {k}" for k in range(sim.shapes.n)]
        cmap = plt.get_cmap("tab10", max(sim.shapes.n, 1))
        pc = PatchCollection(patches, cmap=cmap, edgecolor="k", linewidth=0.2)
        pc.set_array(p.shape[order].astype(float))
        pc.set_clim(-0.5, sim.shapes.n - 0.5)
        ax.add_collection(pc)
        bar = fig.colorbar(pc, ax=ax, ticks=range(sim.shapes.n), shrink=0.5)
        bar.ax.set_yticklabels(names)
    else:
        circles = [Circle((p.pos[k, axes[0]], p.pos[k, axes[1]]), p.radius[k]) for k in order]
        pc = PatchCollection(circles, cmap="viridis", edgecolor="k", linewidth=0.2)
        pc.set_array(2e3 * p.radius[order])
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, label="diameter (mm)")
    ax.set_xlim(p.pos[:, axes[0]].min() - p.radius.max(), p.pos[:, axes[0]].max() + p.radius.max())
    ax.set_ylim(p.pos[:, axes[1]].min() - p.radius.max(), p.pos[:, axes[1]].max() + p.radius.max())
    ax.set_aspect("equal")
    from matplotlib.ticker import FuncFormatter

    in_mm = FuncFormatter(lambda v, _: f"{1e3 * v:g}")  # positions stay in m; the axes read in mm
    ax.xaxis.set_major_formatter(in_mm)
    ax.yaxis.set_major_formatter(in_mm)
    ax.set_xlabel(f"{'xyz'[axes[0]]} (mm)")
    ax.set_ylabel(f"{'xyz'[axes[1]]} (mm)")
    fig.tight_layout()
    save_png(fig, path)


def read_lab(path) -> dict:
    """Laboratory curves from CSV: a header with ``axial_strain`` and at least one of ``q_kPa``,
    ``volumetric_strain``, ``p_kPa``, ``excess_pore_pressure_kPa`` (grainlab's column names and units)."""
    path = Path(path)
    rows = read_csv_rows(path, "--lab")
    if not rows or "axial_strain" not in rows[0]:
        raise ValueError(f"--lab {str(path)!r}: needs a header with axial_strain and curves such as q_kPa")
    known = [c for c in ("q_kPa", "volumetric_strain", "p_kPa", "excess_pore_pressure_kPa") if c in rows[0]]
    if not known:
        raise ValueError(f"--lab {str(path)!r}: no curve column (q_kPa, volumetric_strain, p_kPa, "
                         "excess_pore_pressure_kPa)")
    out = {}
    for col in ["axial_strain"] + known:
        vals = []
        for k, r in enumerate(rows, start=2):
            try:
                v = float(r[col])
            except (TypeError, ValueError):
                raise ValueError(f"--lab {str(path)!r}: row {k}, column {col}: {r[col]!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"--lab {str(path)!r}: row {k}, column {col}: {r[col]!r} is not finite")
            vals.append(v)
        out[col] = np.array(vals)
    return out


def read_history(folder) -> dict | None:
    """A run folder's history.csv as {column: array} (empty cells NaN), or None if it has no rows."""
    path = Path(folder) / "history.csv"
    rows = read_csv_rows(path, "history") if path.is_file() else []
    if not rows:
        return None
    try:
        return {c: np.array([float(r[c]) if r[c] else np.nan for r in rows]) for c in rows[0]}
    except (TypeError, ValueError):
        raise ValueError(f"history {str(path)!r}: a value is not a number") from None


def history_rows(history: dict) -> list:
    """The rows (lists in :data:`COLUMNS` order) of a history read by :func:`read_history`."""
    return np.column_stack([history[c] for c in COLUMNS]).tolist()


LAB_CURVES = ("q_kPa", "volumetric_strain", "p_kPa", "excess_pore_pressure_kPa")


def lab_comparison(history_rows, lab: dict) -> dict:
    """The simulated against the lab curves over the strains both cover, per curve the lab has:

    - ``rms``: RMS difference at the lab's strains;
    - ``end``: at the largest axial strain (in magnitude) both cover, the model and lab values and
      ``error`` = model − lab;
    - ``peak`` (q only): each curve's largest |q| and its axial strain, ``error`` = model − lab (kPa) and
      ``relative_error`` = error / |lab peak|;
    - ``smallest`` (p′ only): each curve's smallest p′ over the shared strains, and ``error``.

    The model is read at the lab's strains by linear interpolation; lab points outside the simulated
    range are left out. The model's peak is searched over the lab's strain range widened by 0.1 % of it
    (a run stops one step past its target strain). Curves without a shared strain are omitted."""
    sim = np.array(history_rows, dtype=float)
    eps = sim[:, COLUMNS.index("axial_strain")]
    order = np.argsort(eps)
    out = {}
    for col in LAB_CURVES:
        if col not in lab:
            continue
        keep = (lab["axial_strain"] >= eps.min()) & (lab["axial_strain"] <= eps.max())
        if not keep.any():
            continue
        lab_eps, lab_val = lab["axial_strain"][keep], lab[col][keep]
        model_all = sim[:, COLUMNS.index(col)]
        model = np.interp(lab_eps, eps[order], model_all[order])
        e = int(np.argmax(np.abs(lab_eps)))
        entry = {"rms": float(np.sqrt(np.mean((model - lab_val) ** 2))),
                 "end": {"axial_strain": float(lab_eps[e]), "model": float(model[e]), "lab": float(lab_val[e]),
                         "error": float(model[e] - lab_val[e])}}
        if col == "q_kPa":  # a run stops one step past its target: 0.1 % of the lab's range is shared too
            slack = 1e-3 * (lab_eps.max() - lab_eps.min())
            shared = (eps >= lab_eps.min() - slack) & (eps <= lab_eps.max() + slack)
            k = int(np.argmax(np.where(shared, np.abs(model_all), -np.inf)))
            j = int(np.argmax(np.abs(lab_val)))
            err = float(model_all[k] - lab_val[j])
            entry["peak"] = {"model": float(model_all[k]), "model_axial_strain": float(eps[k]),
                             "lab": float(lab_val[j]), "lab_axial_strain": float(lab_eps[j]), "error": err,
                             "relative_error": err / abs(float(lab_val[j])) if lab_val[j] != 0.0 else float("nan")}
        if col == "p_kPa":
            lo, hi = float(model.min()), float(lab_val.min())
            entry["smallest"] = {"model": lo, "lab": hi, "error": lo - hi}
        out[col] = entry
    return out


PHI_FLOOR = 0.1  # peak φ′ of a test over the rows with p′ above this share of p0 (studies: validate, paper)


def with_drained_p(lab: dict, sigma3_kPa: float) -> dict:
    """Lab curves with ``p_kPa`` filled where the file has none, for a drained test at constant σ3:
    p′ = σ3 + q/3."""
    return {**lab, "p_kPa": lab["p_kPa"] if "p_kPa" in lab else sigma3_kPa + lab["q_kPa"] / 3.0}


def peak_friction_angle(q, p, floor: float = 0.0) -> float | None:
    """The largest mobilised φ′ (degrees) along q and p′: sin φ′ = |q| / (2p′ + q/3), compression or
    extension, over the rows where p′ > ``floor`` (a liquefied sample's ratio of vanishing stresses is
    noise); None if there is none."""
    q, p = np.asarray(q, dtype=float), np.asarray(p, dtype=float)
    keep = p > floor
    if not keep.any():
        return None
    return float(np.degrees(np.arcsin(np.clip(np.abs(q[keep]) / (2.0 * p[keep] + q[keep] / 3.0), 0.0, 1.0))).max())


PLOTS = {  # file: (x column, y column, x label, y label)
    "q_axial_strain.png": ("axial_strain", "q_kPa", "axial strain εa (-)", "deviator q (kPa)"),
    "volumetric_axial_strain.png": ("axial_strain", "volumetric_strain", "axial strain εa (-)",
                                    "volumetric strain εv (-, contraction > 0)"),
    "stress_path.png": ("p_kPa", "q_kPa", "mean stress p (kPa)", "deviator q (kPa)"),
    "void_ratio_log_p.png": ("p_kPa", "void_ratio", "mean stress p (kPa, log)", "void ratio e (-)"),
    "fabric_axial_strain.png": ("axial_strain", ("coordination", "fabric_A"), "axial strain εa (-)", "Z, A (-)"),
    "excess_pore_pressure.png": ("axial_strain", "excess_pore_pressure_kPa", "axial strain εa (-)", "Δu (kPa)"),
}


def plot_history(out_dir, history_rows, drained: bool, lab: dict | None = None) -> list[str]:
    """Write the PNG plots of a run into ``out_dir``; the lab curves, when given, are overlaid."""
    plt = pyplot()
    data = np.array(history_rows, dtype=float)
    col = {name: data[:, k] for k, name in enumerate(COLUMNS)}
    written = []
    for name, (x, y, xl, yl) in PLOTS.items():
        if name == "excess_pore_pressure.png" and drained:
            continue
        fig, ax = plt.subplots(figsize=(5, 4))
        for yy in (y if isinstance(y, tuple) else (y,)):
            ax.plot(col[x], col[yy], "-", label=f"grainlab {yy}")
            if lab is not None and x in lab and yy in lab:
                ax.plot(lab[x], lab[yy], "x", label=f"lab {yy}", markevery=max(1, len(lab[x]) // 60))
        if name == "void_ratio_log_p.png":
            ax.set_xscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_png(fig, Path(out_dir) / name)
        written.append(name)
    return written
