"""Experiment drivers: prepare a sample, run a triaxial test into a result folder.

A result folder holds ``history.csv`` (one row per strain increment, columns of
:data:`grainlab.triaxial.COLUMNS`) and ``summary.json``, written last, with ``"status"`` one of
``complete``, ``interrupted`` (Ctrl-C) or ``failed`` (with the reason).
"""

from __future__ import annotations

import math
import platform
import time
from pathlib import Path

import numba
import numpy as np
from tqdm import tqdm

from . import __version__, measure, packing, preparation, psd, report, results
from .law import ContactLaw
from .simulation import SimulationError
from .triaxial import COLUMNS, Triaxial


def law_of(cfg: dict) -> ContactLaw:
    return ContactLaw(emod=cfg["emod"], kn_ks=cfg["kn_ks"], mu=cfg["mu"], mu_r=cfg["mu_r"])


def radii_of(cfg: dict) -> np.ndarray:
    """Sphere radii (rescaled later to the paper's box): sampled from the ``psd`` grading file, or
    uniform in diameter between d and size_ratio·d."""
    rng = np.random.default_rng(cfg["seed"])
    if cfg.get("psd"):
        d, passing = psd.read_grading(cfg["psd"])
        return 0.5 * psd.sample_diameters(d, passing, cfg["n"], rng)
    return packing.uniform_radii(cfg["n"], 1e-3, cfg["size_ratio"], rng)


def prepare(cfg: dict):
    """Method 1 (isotropic) or 2 (deposition) of Section 2.4 at the configured porosity and p0, scaled to
    the paper's 200 × 200 × 300 mm box."""
    method = preparation.prepare_isotropic if cfg["method"] == "isotropic" else preparation.prepare_deposition
    sim, prep = method(radii_of(cfg), cfg["porosity"], cfg["p0"], law_of(cfg), seed=cfg["seed"],
                       tol=cfg["porosity_tol"], stress_tol=cfg["stress_tol"], unbalanced_tol=cfg["unbalanced_tol"])
    preparation.scale_to_box(sim)
    return sim, prep


def state_of(sim) -> dict:
    v = measure.box_volume(sim.walls)
    n = measure.porosity(sim.particles, v)
    return {"porosity": n, "void_ratio": n / (1.0 - n), "coordination": measure.coordination(sim),
            "fabric_A": measure.fabric_anisotropy(measure.fabric_tensor(sim)),
            "p_kPa": float(measure.box_stress(sim.walls).mean()) / 1e3}


def save_prepared(cfg: dict, path) -> dict:
    """Prepare a sample and write it to ``path`` (NPZ); returns its metadata."""
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"--out {str(path)!r}: folder {str(path.parent)!r} does not exist")
    t0 = time.perf_counter()
    sim, prep = prepare(cfg)
    meta = {"grainlab": __version__, "config": cfg, "state": state_of(sim), "mu_compaction": prep.mu_compaction,
            "mu_r_compaction": prep.mu_r_compaction, "compactions": [list(t) for t in prep.tries], "steps": prep.steps, "wall_clock_s": time.perf_counter() - t0}
    results.save_sample(path, preparation.sample_arrays(sim), meta)
    return meta


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ValueError(f"--out {str(out)!r}: folder is not empty; use --overwrite to replace its results")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"--out {str(out)!r}: not writable ({e.strerror})") from None
    for name in ("summary.json", "history.csv"):
        (out / name).unlink(missing_ok=True)
    for old in list(out.glob("*.png")) + list(out.glob("*.vtk")):
        old.unlink()


def run_triaxial(cfg: dict, out, sample=None, overwrite: bool = False, progress: bool | None = None,
                 lab=None) -> dict:
    """Prepare (or read ``sample``), consolidate at p0, load along ``cfg['path']``; write the result folder:
    history.csv, plots (PNG, with the ``lab`` CSV curves overlaid), sample.png, VTK files of the bodies
    at the start, the peak and the end, and summary.json last."""
    out = Path(out)
    lab_curves = report.read_lab(lab) if lab is not None else None
    target = cfg["axial_strain"]
    compression = cfg["path"].endswith("compression")
    if target == 0.0 or (target > 0) != compression:
        want = "> 0 (compression shortens the sample)" if compression else "< 0 (extension lengthens it)"
        raise ValueError(f"--axial-strain = {target!r}: must be {want} for --path {cfg['path']}")
    _check_out(out, overwrite)
    t0 = time.perf_counter()
    summary = {"status": "running", "grainlab": __version__, "inputs": dict(cfg),
               "environment": {"python": platform.python_version(), "numpy": np.__version__,
                               "numba": numba.__version__, "threads": numba.get_num_threads()}}
    if sample is not None:
        arrays, meta = results.load_sample(sample)
        sim = preparation.sample_simulation(arrays, law_of(cfg))
        summary["sample"] = {"file": str(sample), "meta": meta}
    else:
        sim, prep = prepare(cfg)
        summary["preparation"] = {"mu_compaction": prep.mu_compaction, "mu_r_compaction": prep.mu_r_compaction,
                                  "compactions": len(prep.tries),
                                  "steps": prep.steps}
    sim.damping = cfg["damping"]
    packing.equilibrate(sim, cfg["p0"], cfg["stress_tol"], cfg["unbalanced_tol"])
    summary["initial"] = {**state_of(sim), "n_bodies": sim.particles.n, "dt": sim.dt,
                          "local_porosity": measure.local_porosity(sim)}
    report.write_vtk(out / "initial.vtk", sim)
    report.render_sample(out / "sample.png", sim)
    tx = Triaxial(sim, cfg["path"], cfg["p0"], inertial_number=cfg["inertial_number"], density=cfg["density"],
                  record_every=cfg["record_every"])
    summary["strain_rate_per_s"] = tx.strain_rate
    steps0 = sim.step_count
    bar = tqdm(total=abs(target), desc=cfg["path"], unit="strain", disable=None if progress is None else not progress,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| εa {postfix} [{elapsed}<{remaining}]")

    peak = [0.0]

    def on_row(tx, row):
        results.write_csv(out / "history.csv", COLUMNS, tx.history.rows)
        if abs(row[2]) > peak[0]:
            peak[0] = abs(row[2])
            report.write_vtk(out / "peak.vtk", sim)
        bar.update(abs(row[0]) - bar.n)
        bar.set_postfix_str(f"{row[0]:.4f}, q {row[2]:.1f} kPa")

    try:
        tx.run(target, callback=on_row)
        summary["status"] = "complete"
    except KeyboardInterrupt:
        summary["status"] = "interrupted"
    except SimulationError as e:
        summary["status"] = "failed"
        summary["reason"] = str(e)
    finally:
        bar.close()
        results.write_csv(out / "history.csv", COLUMNS, tx.history.rows)
        report.write_vtk(out / "final.vtk", sim)
        summary["plots"] = report.plot_history(out, tx.history.rows, tx.drained, lab_curves)
        if lab_curves is not None:
            summary["lab"] = {"file": str(lab), "rms": report.lab_rms(tx.history.rows, lab_curves)}
        summary["final_local_porosity"] = measure.local_porosity(sim)
        summary.update(_outcome(tx, sim, steps0, time.perf_counter() - t0))
        results.write_json(out / "summary.json", summary)  # last: its presence means the folder is final
    return summary


def _outcome(tx, sim, steps0, seconds) -> dict:
    h = tx.history
    eps, q, ev = h.column("axial_strain"), h.column("q_kPa"), h.column("volumetric_strain")
    k = int(np.argmax(np.abs(q))) if len(h) else 0
    dil = -np.diff(ev) / np.diff(eps) if len(h) > 1 else np.array([math.nan])
    return {"peak": {"q_kPa": float(q[k]) if len(h) else math.nan, "axial_strain": float(eps[k]) if len(h) else math.nan},
            "final": dict(zip(COLUMNS, h.rows[-1])) if len(h) else {},
            "max_dilatancy": float(np.nanmax(dil)) if dil.size else math.nan,
            "steps": sim.step_count - steps0, "wall_clock_s": seconds, "rows": len(h)}
