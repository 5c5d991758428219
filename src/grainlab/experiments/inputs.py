"""A configuration turned into the objects of a run (contact law, grain sizes, shapes, the grains of a
sample), the checks of its inputs, and a sample prepared from it.

Each user-facing input is checked once, before anything runs or is written:

- each parameter on its own (type, range, choices): the schema (:data:`grainlab.experiments.config.SCHEMA`),
  when a configuration is resolved (:func:`~grainlab.experiments.config.resolve` for the command line and
  the TOML files, :func:`~grainlab.experiments.config.complete` for Python);
- what needs more than one value or a file: :func:`check_inputs`, by every run and every prepared sample;
- where a run or a sample is written (``--out``): :func:`check_out_file`, :func:`check_out_folder`.

The lab functions keep the checks of their own arguments (they are a Python API too); where a rule is
the same, the schema takes it from them (the porosity's range, the porosity measures, the compactions,
the loading paths).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from grainlab import __version__
from grainlab.engine import measure
from grainlab.engine.law import ContactLaw
from grainlab.experiments import checkpoint, config
from grainlab.io import results
from grainlab.lab import grading as psd
from grainlab.lab import packing, preparation


def law_of(cfg: dict) -> ContactLaw:
    return ContactLaw(emod=cfg["emod"], kn_ks=cfg["kn_ks"], mu=cfg["mu"], mu_r=cfg["mu_r"])


def radii_of(cfg: dict) -> np.ndarray:
    """Sphere radii, or volume-equivalent radii of the polyhedra (rescaled later to the paper's box), of
    the grading ``psd`` (:mod:`grainlab.lab.grading`)."""
    return 0.5 * psd.diameters(cfg["psd"], cfg["n"], np.random.default_rng(cfg["seed"]))


TOYOURA_SHAPES = ("toyoura-g1", "toyoura-g2")  # the paper's Groups 1 and 2 (grainlab.shapes.toyoura)


def is_polyhedral(cfg: dict) -> bool:
    return cfg["shapes"] != "spheres"


def shape_table(cfg: dict):
    """The shape table of ``cfg["shapes"]`` at ``cfg["rounding"]`` (None for spheres)."""
    if not is_polyhedral(cfg):
        return None
    from grainlab.shapes import shapefile, toyoura
    from grainlab.shapes.table import ShapeTable

    spec = cfg["shapes"]
    if spec in TOYOURA_SHAPES:
        shapes = toyoura.group(int(spec[-1]), rounding=cfg["rounding"])
    else:
        shapes = [shapefile.load(f).with_rounding(cfg["rounding"]) for f in spec.split(",")]
    return ShapeTable.of(shapes)


def grains_of(cfg: dict):
    """What the sample is made of: sphere radii, or :class:`grainlab.lab.packing.Grains` with the shapes in
    equal numbers (Section 2.4), assigned at random (seeded)."""
    size = radii_of(cfg)
    table = shape_table(cfg)
    if table is None:
        return size
    rng = np.random.default_rng([cfg["seed"], 1])
    shape = rng.permutation(np.arange(size.shape[0]) % table.n).astype(np.int32)
    return packing.Grains(size, shape, table)


def grading_file(cfg: dict) -> str | None:
    """The grading file of ``cfg`` (to pin and hash), or None for a built-in grading."""
    return cfg["psd"] if psd.is_file(cfg["psd"]) else None


DENSEST_SPHERES = 1.0 - math.pi / math.sqrt(18.0)  # porosity of the face-centred cubic packing (Kepler)


def check_inputs(cfg: dict) -> dict:
    """The resolved, validated ``cfg``, with the checks that need more than one value or a file: no
    rolling resistance and readable shape files for polyhedra, a porosity spheres can have, an axial
    strain of the path's sign, a readable grading that fits the box. Done before anything is written."""
    cfg = config.complete(cfg)  # each parameter on its own: the schema
    if is_polyhedral(cfg):
        _check_polyhedra(cfg)
    else:
        _check_sphere_porosity(cfg["porosity"])
    _check_axial_strain(cfg["axial_strain"], cfg["path"])
    _check_grading(cfg)
    return cfg


def _check_polyhedra(cfg: dict) -> None:
    """mu_r with polyhedra, and the shape files (made absolute in ``cfg``)."""
    if cfg["mu_r"] != 0.0:
        raise ValueError(f"mu_r = {cfg['mu_r']!r}: the polyhedra have no rolling resistance (Section 2.2); "
                         "must be 0")
    shape_table(cfg)  # the shape files are read and checked before anything runs
    if cfg["shapes"] not in TOYOURA_SHAPES:  # a resumed run reads the same files from any folder
        cfg["shapes"] = ",".join(str(Path(f).resolve()) for f in cfg["shapes"].split(","))


def _check_sphere_porosity(porosity: float) -> None:
    if porosity <= DENSEST_SPHERES:
        raise ValueError(f"porosity = {porosity!r}: spheres cannot pack below {DENSEST_SPHERES:.4f} (the "
                         "densest packing, face-centred cubic); allowed (0.2595, 1)")


def _check_axial_strain(target: float, path: str) -> None:
    compression = path.endswith("compression")
    if target == 0.0 or (target > 0) != compression:
        want = "> 0 (compression shortens the sample)" if compression else "< 0 (extension lengthens it)"
        raise ValueError(f"--axial-strain = {target!r}: must be {want} for --path {path}")


def _check_grading(cfg: dict) -> None:
    """The grading ``psd``, and the grains it gives for n and the porosity in the paper's box (a grading
    file made absolute in ``cfg``)."""
    psd.check_spec(cfg["psd"])
    psd.check_fits(cfg["psd"], 2.0 * radii_of(cfg), cfg["porosity"], preparation.PAPER_BOX)
    if grading_file(cfg):
        cfg["psd"] = str(Path(cfg["psd"]).resolve())  # a resumed run reads the same file from any folder


def check_writable(folder: Path, option: str, value: str) -> None:
    """``folder`` (created if missing) takes new files; ``ValueError`` naming ``option`` otherwise."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"{option} {value!r}: not writable ({e.strerror})") from None


def check_out_file(path: Path) -> None:
    """``--out`` of a sample: a file in a folder that exists and takes new files."""
    if not path.parent.is_dir():
        raise ValueError(f"--out {str(path)!r}: folder {str(path.parent)!r} does not exist")
    check_writable(path.parent, "--out", str(path))


def check_out_folder(out: Path) -> None:
    """``--out`` of a run: a folder (created if missing) that takes new files."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r}: exists and is not a folder")
    check_writable(out, "--out", str(out))


def prepare(cfg: dict, store=None):
    """Method 1 (isotropic) or 2 (deposition) of Section 2.4 at the configured porosity and p0, scaled to
    the paper's 200 × 200 × 300 mm box. ``store``: a :class:`grainlab.experiments.checkpoint.TuningStore`."""
    options = ({"compaction": cfg["compaction"]} if cfg["method"] == "isotropic"
               else {"weight_ratio": cfg.get("deposition_weight", preparation.DEPOSITION_WEIGHT)})  # older run.json: none
    method = preparation.prepare_isotropic if cfg["method"] == "isotropic" else preparation.prepare_deposition
    if is_polyhedral(cfg):
        options["mu_r_max"] = 0.0  # no rolling resistance to tune (Section 2.2)
    sim, prep = method(grains_of(cfg), cfg["porosity"], cfg["p0"], law_of(cfg), seed=cfg["seed"],
                       tol=cfg["porosity_tol"], stress_tol=cfg["stress_tol"], unbalanced_tol=cfg["unbalanced_tol"],
                       store=store, target_measure=cfg["porosity_measure"], **options)
    preparation.scale_to_box(sim)
    return sim, prep


def state_of(sim) -> dict:
    v = measure.box_volume(sim.walls)
    n = measure.porosity(sim.particles, v)
    extra = {"narrow_phase_failures": sim.narrow_failures} if sim.rigid else {}
    return {**extra, "porosity": n, "void_ratio": n / (1.0 - n), "local_porosity": measure.local_porosity(sim),
            "coordination": measure.coordination(sim), "mechanical_coordination": measure.mechanical_coordination(sim),
            "fabric_A": measure.fabric_anisotropy(measure.fabric_tensor(sim)),
            "p_kPa": float(measure.box_stress(sim.walls).mean()) / 1e3}


def sample_key(cfg: dict) -> dict:
    """What a prepared sample depends on (what a :class:`checkpoint.TuningStore` must match): the
    inputs, the grading file's content and the grainlab version."""
    key = {k: v for k, v in cfg.items() if k != "checkpoint_every"}
    key["grainlab"] = __version__
    if grading_file(cfg):
        key["psd_sha256"] = results.file_sha256(cfg["psd"])
    return key


def save_prepared(cfg: dict, path) -> dict:
    """Prepare a sample and write it to ``path`` (NPZ); returns its metadata."""
    cfg = check_inputs(cfg)
    path = Path(path)
    check_out_file(path)
    t0 = time.perf_counter()
    store = checkpoint.TuningStore(path.with_name(f".{path.name}.preparation.npz"), key=sample_key(cfg))
    sim, prep = prepare(cfg, store)
    meta = {"grainlab": __version__, "config": cfg, "state": state_of(sim), "mu_compaction": prep.mu_compaction,
            "mu_r_compaction": prep.mu_r_compaction, "compactions": [list(t) for t in prep.tries], "settled": [list(t) for t in prep.settled],
            "steps": prep.steps, "replayed_compactions": store.replayed,
            "wall_clock_s": time.perf_counter() - t0}
    results.save_sample(path, preparation.sample_arrays(sim), meta)
    store.path.unlink(missing_ok=True)
    return meta
