"""Experiment drivers: prepare a sample, run a triaxial test into a result folder, resume it.

A result folder holds, from the start, ``run.json`` (what is needed to rerun it exactly: resolved
config, sample, versions, threads) and ``config.toml`` (the resolved parameters, for ``--config``);
along the run ``history.csv`` (one row per strain increment, columns of
:data:`grainlab.lab.triaxial.COLUMNS`) and checkpoints (:mod:`grainlab.experiments.checkpoint`); and at the end
``summary.json``, written last, with ``"status"`` one of ``complete``, ``interrupted`` (SIGINT or
SIGTERM: resumable with :func:`resume`) or ``failed`` (with the reason; the last good checkpoint and
all recorded rows are kept).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import platform
import signal
import threading
import time
from pathlib import Path

import numba
import numpy as np
from tqdm import tqdm

from grainlab import __version__
from grainlab.experiments import checkpoint, config, report
from grainlab.io import results
from grainlab.engine import measure
from grainlab.lab import packing, preparation, grading as psd
from grainlab.engine.law import ContactLaw
from grainlab.engine.simulation import SimulationError
from grainlab.lab.triaxial import COLUMNS, Triaxial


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
    """The resolved, validated ``cfg``, with the checks that need more than one value or a file: a
    porosity spheres can have, an axial strain of the path's sign, a readable grading file. Done before
    anything is written."""
    cfg = config.complete(cfg)
    if is_polyhedral(cfg):
        if cfg["mu_r"] != 0.0:
            raise ValueError(f"mu_r = {cfg['mu_r']!r}: the polyhedra have no rolling resistance (Section 2.2); "
                             "must be 0")
        shape_table(cfg)  # the shape files are read and checked before anything runs
        if cfg["shapes"] not in TOYOURA_SHAPES:  # a resumed run reads the same files from any folder
            cfg["shapes"] = ",".join(str(Path(f).resolve()) for f in cfg["shapes"].split(","))
    elif cfg["porosity"] <= DENSEST_SPHERES:
        raise ValueError(f"porosity = {cfg['porosity']!r}: spheres cannot pack below {DENSEST_SPHERES:.4f} (the "
                         "densest packing, face-centred cubic); allowed (0.2595, 1)")
    target = cfg["axial_strain"]
    compression = cfg["path"].endswith("compression")
    if target == 0.0 or (target > 0) != compression:
        want = "> 0 (compression shortens the sample)" if compression else "< 0 (extension lengthens it)"
        raise ValueError(f"--axial-strain = {target!r}: must be {want} for --path {cfg['path']}")
    psd.check_spec(cfg["psd"])
    psd.check_fits(cfg["psd"], 2.0 * radii_of(cfg), cfg["porosity"], preparation.PAPER_BOX)
    if grading_file(cfg):
        cfg["psd"] = str(Path(cfg["psd"]).resolve())  # a resumed run reads the same file from any folder
    return cfg


def prepare(cfg: dict, store=None):
    """Method 1 (isotropic) or 2 (deposition) of Section 2.4 at the configured porosity and p0, scaled to
    the paper's 200 × 200 × 300 mm box. ``store``: a :class:`grainlab.experiments.checkpoint.TuningStore`."""
    options = {"compaction": cfg["compaction"]} if cfg["method"] == "isotropic" else {}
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


def save_prepared(cfg: dict, path) -> dict:
    """Prepare a sample and write it to ``path`` (NPZ); returns its metadata."""
    cfg = check_inputs(cfg)
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"--out {str(path)!r}: folder {str(path.parent)!r} does not exist")
    _check_writable(path.parent, "--out", str(path))
    t0 = time.perf_counter()
    store = checkpoint.TuningStore(path.with_name(f".{path.name}.preparation.npz"), key=_sample_key(cfg))
    sim, prep = prepare(cfg, store)
    meta = {"grainlab": __version__, "config": cfg, "state": state_of(sim), "mu_compaction": prep.mu_compaction,
            "mu_r_compaction": prep.mu_r_compaction, "compactions": [list(t) for t in prep.tries], "steps": prep.steps, "replayed_compactions": store.replayed,
            "wall_clock_s": time.perf_counter() - t0}
    results.save_sample(path, preparation.sample_arrays(sim), meta)
    store.path.unlink(missing_ok=True)
    return meta


def _sample_key(cfg: dict) -> dict:
    """What a prepared sample depends on (what a :class:`checkpoint.TuningStore` must match): the
    inputs, the grading file's content and the grainlab version."""
    key = {k: v for k, v in cfg.items() if k != "checkpoint_every"}
    key["grainlab"] = __version__
    if grading_file(cfg):
        key["psd_sha256"] = results.file_sha256(cfg["psd"])
    return key


def _check_writable(folder: Path, option: str, value: str) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"{option} {value!r}: not writable ({e.strerror})") from None


LOCK = ".lock"  # held (flock) by the process that runs in a result folder; released when it ends or dies


@contextlib.contextmanager
def _locked(out: Path):
    f = open(out / LOCK, "a")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise ValueError(f"run {str(out)!r}: in use by another grainlab process") from None
    try:
        yield
    finally:
        f.close()


def _check_out(out: Path, overwrite: bool) -> None:
    """``out`` (already created and locked) may receive a new run: empty, or ``overwrite``; old results removed."""
    if any(p.name != LOCK for p in out.iterdir()) and not overwrite:
        hint = ""
        if (out / "run.json").is_file() and _status(out) not in ("complete", "failed"):
            hint = f", or continue the run there with: grainlab resume {out}"
        raise ValueError(f"--out {str(out)!r}: folder is not empty; use --overwrite to replace its results{hint}")
    for name in ("summary.json", "history.csv", "run.json", "config.toml", checkpoint.NAME, checkpoint.PREVIOUS,
                 PREPARATION):
        (out / name).unlink(missing_ok=True)
    for old in [*out.glob("*.png"), *out.glob("*.vtk"), *out.glob(".*.tmp"), *out.glob(".*.new")]:
        old.unlink()


RUN_FORMAT = "grainlab-run"
RUN_VERSION = 1
PREPARATION = "preparation.npz"  # the compactions a preparation has finished (a checkpoint.TuningStore)


def environment() -> dict:
    """What a bit-identical rerun needs besides the inputs: versions, thread count, machine."""
    return {"grainlab": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "threads": numba.get_num_threads(), "platform": platform.platform(),
            "machine": platform.machine()}


def _pinned(path) -> dict:
    return {"file": str(Path(path).resolve()), "sha256": results.file_sha256(path)}


def run_triaxial(cfg: dict, out, sample=None, overwrite: bool = False, progress: bool | None = None,
                 lab=None) -> dict:
    """Prepare (or read ``sample``), consolidate at p0, load along ``cfg['path']``; write the result folder:
    run.json and config.toml first, history.csv and checkpoints along the run, plots (PNG, with the
    ``lab`` CSV curves overlaid), sample.png, VTK files of the bodies at the start, the peak and the
    end, and summary.json last. ``cfg`` is validated by :func:`check_inputs`."""
    cfg = check_inputs(cfg)
    out = Path(out)
    lab_curves = report.read_lab(lab) if lab is not None else None
    if sample is not None:
        sample = (results.load_sample(sample), _pinned(sample))
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r}: exists and is not a folder")
    _check_writable(out, "--out", str(out))
    with _locked(out):
        _check_out(out, overwrite)
        run = {"format": RUN_FORMAT, "version": RUN_VERSION, "config": cfg, "environment": environment(),
               "sample": None if sample is None else sample[1], "lab": None if lab is None else str(Path(lab).resolve()),
               "psd": _pinned(cfg["psd"]) if grading_file(cfg) else None}
        results.write_json(out / "run.json", run)
        results.write_atomic(out / "config.toml", config.to_toml(cfg).encode())
        return _Driver(out, run, lab_curves, progress).go(sample=None if sample is None else sample[0])


def resume(out, progress: bool | None = None, checkpoint_every: float | None = None) -> dict:
    """Continue the run in folder ``out`` from its last checkpoint (from the start if it has none, or
    from the previous checkpoint if the last is damaged); the result is the one an uninterrupted run
    gives, to the last digit. ``ValueError`` if the folder is not a resumable run."""
    out = Path(out)
    run = read_run(out)
    with _locked(out):
        status = _status(out)
        if status == "complete":
            raise ValueError(f"run {str(out)!r}: already complete; nothing to resume")
        if status == "failed":
            reason = json.loads((out / "summary.json").read_text()).get("reason", "")
            raise ValueError(f"run {str(out)!r}: failed ({reason}); resuming would repeat the failure, fix the "
                             "cause and start a new run")
        started = run["environment"].get("grainlab")
        if started != __version__:
            raise ValueError(f"run {str(out)!r}: started with grainlab {started}, this is grainlab {__version__}; "
                             f"finish it with grainlab {started} or start a new run")
        if checkpoint_every is not None:
            run["config"]["checkpoint_every"] = config.SCHEMA["checkpoint_every"].check(checkpoint_every,
                                                                                        "command line")
        lab_curves = report.read_lab(run["lab"]) if run["lab"] is not None else None
        latest = checkpoint.read_latest(out)
        sample = None
        if latest is None:  # stopped before the loading: start again with the same inputs, replaying the
            for what in ("sample", "psd"):  # compactions the preparation had finished
                pin = run[what]
                if pin is not None and (not Path(pin["file"]).is_file() or results.file_sha256(pin["file"]) != pin["sha256"]):
                    raise ValueError(f"run {str(out)!r}: has no checkpoint, and its {what} file {pin['file']!r} is "
                                     "missing or has changed since the run started; start a new run")
            if run["sample"] is not None:
                sample = results.load_sample(run["sample"]["file"])
        else:
            tx, state, path = latest
            missing = {"summary", "peak", "elapsed_s", "steps0", "checkpoints", "resumes"} - set(state)
            if missing:
                raise ValueError(f"checkpoint {str(path)!r}: incomplete driver state (no {', '.join(sorted(missing))})")
            if path.name == checkpoint.PREVIOUS:  # the last one is damaged: the previous one becomes the last
                os.replace(path, out / checkpoint.NAME)
        (out / "summary.json").unlink(missing_ok=True)  # running again: the folder must not look finished
        driver = _Driver(out, run, lab_curves, progress)
        if latest is None:
            return driver.go(sample=sample)
        driver.state = state
        env = environment()
        entry = {"from_step": tx.sim.step_count, "checkpoint": path.name, "environment": env}
        changed = [k for k in ("numpy", "numba", "python", "machine") if env[k] != run["environment"].get(k)]
        if changed:
            entry["warning"] = (f"{', '.join(changed)} differ from the start of the run: the last digits may differ "
                                "from an uninterrupted run")
        state["resumes"].append(entry)
        return driver.go(tx=tx)


def read_run(out: Path) -> dict:
    """The run record (``run.json``) of result folder ``out``, checked; ``ValueError`` if it is not a run."""
    path = out / "run.json"
    if not out.is_dir():
        raise ValueError(f"run {str(out)!r}: no such folder")
    if not path.is_file():
        raise ValueError(f"run {str(out)!r}: not a grainlab run folder (no run.json)")
    try:
        run = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"run {str(out)!r}: run.json is not readable ({e})") from None
    if not isinstance(run, dict) or run.get("format") != RUN_FORMAT or run.get("version") != RUN_VERSION:
        raise ValueError(f"run {str(out)!r}: run.json is not a version-{RUN_VERSION} grainlab run record")
    shapes = {"config": (dict,), "environment": (dict,), "sample": (dict, type(None)), "lab": (str, type(None)),
              "psd": (dict, type(None))}
    for key, kinds in shapes.items():
        if not isinstance(run.get(key, ...), kinds):
            raise ValueError(f"run {str(out)!r}: run.json has no valid {key!r} entry")
    for key in ("sample", "psd"):
        if run[key] is not None and not all(isinstance(run[key].get(k), str) for k in ("file", "sha256")):
            raise ValueError(f"run {str(out)!r}: run.json has no valid {key!r} entry")
    run["config"] = config.complete(run["config"])
    return run


def _status(out: Path):
    path = out / "summary.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text()).get("status")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return None


class _Stop(Exception):
    """A signal asked the run to stop at the next check point (after a checkpoint is written)."""


class _Driver:
    """One triaxial run into a result folder; ``state`` is what its checkpoints carry besides the
    simulation: the summary so far, the peak, the elapsed time, the resumes."""

    def __init__(self, out: Path, run: dict, lab_curves, progress):
        self.out, self.run, self.cfg = out, run, run["config"]
        self.lab_curves, self.progress = lab_curves, progress
        self.state = {"summary": {"status": "running", "grainlab": __version__, "inputs": dict(self.cfg),
                                  "environment": run["environment"]},
                      "peak": 0.0, "elapsed_s": 0.0, "steps0": 0, "checkpoints": 0, "resumes": []}
        self.t0 = time.perf_counter()
        self.loading = False
        self.caught = None
        self.last_checkpoint = None

    # -- phases ------------------------------------------------------------------------------------
    def go(self, sample=None, tx: Triaxial | None = None) -> dict:
        """The run from the start (``sample``: stored arrays and metadata, or None to prepare one) or, with
        ``tx``, from a checkpoint; returns the summary, also written to summary.json."""
        with self._signals():
            if tx is None:
                tx = self._start(sample)
                if tx is None:
                    return self.state["summary"]
            return self._load(tx)

    def _start(self, sample) -> Triaxial | None:
        """Preparation (or the stored sample) and consolidation at p0; None if the run ended there."""
        cfg, summary = self.cfg, self.state["summary"]
        try:
            if sample is not None:
                arrays, meta = sample
                sim = preparation.sample_simulation(arrays, law_of(cfg))
                summary["sample"] = {**self.run["sample"], "meta": meta}
            else:
                store = checkpoint.TuningStore(self.out / PREPARATION, key=_sample_key(cfg))
                sim, prep = prepare(cfg, store)
                summary["preparation"] = {"mu_compaction": prep.mu_compaction,
                                          "mu_r_compaction": prep.mu_r_compaction,
                                          "compactions": len(prep.tries), "steps": prep.steps,
                                          "replayed": store.replayed}
                if store.damaged:
                    summary["preparation"]["store_damaged"] = store.damaged
            sim.damping = cfg["damping"]
            sim.safety = cfg["timestep_safety"]
            if cfg["wall_friction"] == "contact":
                sim.walls.mu[:], sim.walls.mu_r[:] = cfg["mu"], cfg["mu_r"]
            packing.equilibrate(sim, cfg["p0"], cfg["stress_tol"], cfg["unbalanced_tol"])
        except KeyboardInterrupt:
            self._finish_early("interrupted", f"stopped before the loading started; continue with: grainlab resume "
                                              f"{self.out}")
            return None
        except (SimulationError, RuntimeError) as e:
            self._finish_early("failed", f"before the loading: {e}")
            return None
        except ValueError as e:  # an input found impossible only by trying (an unreachable porosity)
            self._finish_early("failed", f"bad input: {e}")
            raise
        self.loading = True  # from here a signal stops the run at the next check, after a checkpoint
        summary["initial"] = {**state_of(sim), "n_bodies": sim.particles.n, "dt": sim.dt}  # n_c in state_of
        report.write_vtk(self.out / "initial.vtk", sim)
        report.render_sample(self.out / "sample.png", sim)
        tx = Triaxial(sim, cfg["path"], cfg["p0"], inertial_number=cfg["inertial_number"], density=cfg["density"],
                      record_every=cfg["record_every"], kinetic_limit=cfg["kinetic_limit"])
        summary["strain_rate_per_s"] = tx.strain_rate
        self.state["steps0"] = sim.step_count
        return tx

    def _load(self, tx: Triaxial) -> dict:
        """Load to the target strain, checkpointing on time and on SIGINT/SIGTERM; then finish."""
        sim, summary, out = tx.sim, self.state["summary"], self.out
        self.loading = True
        target = self.cfg["axial_strain"]
        if tx.history.rows:
            results.write_csv(out / "history.csv", COLUMNS, tx.history.rows)
        bar = tqdm(total=abs(target), initial=abs(tx.axial_strain()), desc=self.cfg["path"], unit="strain",
                   disable=None if self.progress is None else not self.progress,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| εa {postfix} [{elapsed}<{remaining}]")

        def on_row(tx, row):
            results.write_csv(out / "history.csv", COLUMNS, tx.history.rows)
            if abs(row[2]) > self.state["peak"]:
                self.state["peak"] = abs(row[2])
                report.write_vtk(out / "peak.vtk", sim)
            bar.update(abs(row[0]) - bar.n)
            bar.set_postfix_str(f"{row[0]:.4f}, q {row[2]:.1f} kPa")

        def on_check(tx):
            if self.caught is not None:
                self._checkpoint(tx)
                raise _Stop(signal.Signals(self.caught).name)
            if time.monotonic() - self.last_checkpoint >= self.cfg["checkpoint_every"]:
                self._checkpoint(tx)

        good = True
        try:
            self._checkpoint(tx)
            (out / PREPARATION).unlink(missing_ok=True)  # the loading checkpoint supersedes it
            if self.caught is not None:  # a signal came while the run was being set up
                raise _Stop(signal.Signals(self.caught).name)
            tx.run(target, callback=on_row, on_check=on_check)
            summary["status"] = "complete"
            self._checkpoint(tx)
        except _Stop as e:
            summary["status"] = "interrupted"
            summary["reason"] = f"stopped by {e} after a checkpoint; continue with: grainlab resume {out}"
        except KeyboardInterrupt:
            summary["status"] = "interrupted"
            summary["reason"] = f"interrupted; continue from the last checkpoint with: grainlab resume {out}"
        except SimulationError as e:
            summary["status"] = "failed"
            summary["reason"] = str(e)
            good = bool(np.isfinite(sim.particles.pos).all())
        finally:
            bar.close()
        if self.caught is not None:
            summary["signal"] = signal.Signals(self.caught).name
        return self._finish(tx, good)

    # -- checkpoints and signals -------------------------------------------------------------------
    def _checkpoint(self, tx: Triaxial) -> None:
        self.state["elapsed_s"] += time.perf_counter() - self.t0
        self.t0 = time.perf_counter()
        self.state["checkpoints"] += 1
        checkpoint.write(self.out, tx, self.state)
        self.state["summary"]["last_checkpoint"] = {"step": tx.sim.step_count, "axial_strain": tx.axial_strain(),
                                                    "rows": len(tx.history)}
        self.last_checkpoint = time.monotonic()

    @contextlib.contextmanager
    def _signals(self):
        """SIGINT and SIGTERM: during the preparation, stop at once; from the end of the preparation, stop
        at the next check after a checkpoint (a second signal stops at once)."""
        def handle(signum, frame):
            stop_later = self.loading and self.caught is None
            self.caught = self.caught or signum
            if not stop_later:
                raise KeyboardInterrupt

        old = {}
        if threading.current_thread() is threading.main_thread():
            old = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, signal.SIG_DFL if h is None else h)

    # -- the end -----------------------------------------------------------------------------------
    def _finish_early(self, status: str, reason: str) -> None:
        summary = self.state["summary"]
        if self.caught:
            summary["signal"] = signal.Signals(self.caught).name
        summary.update(status=status, reason=reason, rows=0, steps=0,
                       wall_clock_s=self.state["elapsed_s"] + time.perf_counter() - self.t0)
        results.write_json(self.out / "summary.json", summary)

    def _finish(self, tx: Triaxial, good: bool) -> dict:
        out, summary, sim = self.out, self.state["summary"], tx.sim
        results.write_csv(out / "history.csv", COLUMNS, tx.history.rows)
        if good:
            report.write_vtk(out / "final.vtk", sim)
            summary["final_local_porosity"] = measure.local_porosity(sim)
        summary["plots"] = report.plot_history(out, tx.history.rows, tx.drained, self.lab_curves)
        if self.lab_curves is not None:
            summary["lab"] = {"file": self.run["lab"], **report.lab_comparison(tx.history.rows, self.lab_curves)}
        summary["threading_layer"] = _threading_layer()
        summary["max_kinetic_ratio"] = tx.kinetic_ratio_max
        summary["checkpoints"] = self.state["checkpoints"]
        summary["resumes"] = self.state["resumes"]
        seconds = self.state["elapsed_s"] + time.perf_counter() - self.t0
        summary.update(_outcome(tx, sim, self.state["steps0"], seconds))
        results.write_json(out / "summary.json", summary)  # last: its presence means the folder is final
        return summary


def _threading_layer() -> str:
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run in this process
        return "none"


def _outcome(tx, sim, steps0, seconds) -> dict:
    h = tx.history
    peak = h.peaks()
    extra = {"narrow_phase_failures": sim.narrow_failures} if sim.rigid else {}
    return {**extra, "peak": peak, "final": dict(zip(COLUMNS, h.rows[-1])) if len(h) else {},
            "max_dilatancy": peak.pop("max_dilatancy"),
            "steps": sim.step_count - steps0, "wall_clock_s": seconds, "rows": len(h)}
