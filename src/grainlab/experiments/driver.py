"""Experiment drivers: run a triaxial test into a result folder (:func:`run_triaxial`), resume it (:func:`resume`).

A result folder holds, from the start, ``run.json`` and ``config.toml`` (:mod:`grainlab.experiments.runfolder`);
along the run ``history.csv`` (one row per strain increment, columns of
:data:`grainlab.lab.triaxial.COLUMNS`) and checkpoints (:mod:`grainlab.experiments.checkpoint`); and at the end
``summary.json``, written last, with ``"status"`` one of ``complete``, ``interrupted`` (SIGINT or
SIGTERM: resumable with :func:`resume`) or ``failed`` (with the reason; the last good checkpoint and
all recorded rows are kept).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numba
import numpy as np
from tqdm import tqdm

from grainlab import __version__
from grainlab.engine import measure
from grainlab.engine.simulation import SimulationError
from grainlab.experiments import checkpoint, config, report
from grainlab.experiments.inputs import check_inputs, check_out_folder, law_of, prepare, sample_key, state_of
from grainlab.experiments.interrupts import Interrupts
from grainlab.experiments.runfolder import (PREPARATION, check_driver_state, check_out, check_pins, check_resumable,
                                            environment, locked, pinned, read_run, write_run)
from grainlab.io import results
from grainlab.lab import packing, preparation
from grainlab.lab.triaxial import COLUMNS, Triaxial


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
        sample = (results.load_sample(sample), pinned(sample))
    check_out_folder(out)
    interrupts = Interrupts()
    with interrupts.catching(), locked(out):  # caught before run.json exists: a run that has one stops cleanly
        check_out(out, overwrite)
        run = write_run(out, cfg, None if sample is None else sample[1], lab)
        return _Driver(out, run, lab_curves, progress, interrupts).go(sample=None if sample is None else sample[0])


def resume(out, progress: bool | None = None, checkpoint_every: float | None = None) -> dict:
    """Continue the run in folder ``out`` from its last checkpoint (from the start if it has none, or
    from the previous checkpoint if the last is damaged); the result is the one an uninterrupted run
    gives, to the last digit. ``ValueError`` if the folder is not a resumable run."""
    out = Path(out)
    run = read_run(out)
    interrupts = Interrupts()
    with interrupts.catching(), locked(out):
        check_resumable(out, run)
        if checkpoint_every is not None:
            run["config"]["checkpoint_every"] = config.SCHEMA["checkpoint_every"].check(checkpoint_every,
                                                                                        "command line")
        lab_curves = report.read_lab(run["lab"]) if run["lab"] is not None else None
        latest = checkpoint.read_latest(out)
        if latest is None:  # stopped before the loading: start again with the same inputs, replaying the
            check_pins(out, run)  # compactions the preparation had finished
            sample = None if run["sample"] is None else results.load_sample(run["sample"]["file"])
            (out / "summary.json").unlink(missing_ok=True)  # running again: the folder must not look finished
            return _Driver(out, run, lab_curves, progress, interrupts).go(sample=sample)
        tx, state, path = latest
        check_driver_state(state, path)
        if path.name == checkpoint.PREVIOUS:  # the last one is damaged: the previous one becomes the last
            os.replace(path, out / checkpoint.NAME)
        (out / "summary.json").unlink(missing_ok=True)
        driver = _Driver(out, run, lab_curves, progress, interrupts)
        driver.state = state
        state["resumes"].append(_resume_entry(run, tx, path.name))
        return driver.go(tx=tx)


def porosity_reached(cfg: dict, initial: dict) -> float | None:
    """The porosity the test starts at (the measure ``cfg`` targets), if it is outside the tolerance of the
    porosity asked; None if within."""
    n = initial["local_porosity" if cfg.get("porosity_measure") == "local" else "porosity"]
    return None if abs(n - cfg["porosity"]) <= cfg["porosity_tol"] else n


def porosity_warning(cfg: dict, initial: dict) -> str | None:
    """Why the test does not start at the porosity asked, or None: the preparation holds it with the
    test's friction, then the sample is consolidated at p0 once more with the loading's settings (damping,
    wall friction), and a loose packing can settle there."""
    n = porosity_reached(cfg, initial)
    if n is None:
        return None
    return (f"porosity = {cfg['porosity']:g} ± {cfg['porosity_tol']:g} was reached in the preparation with the test's "
            f"friction (mu {cfg['mu']:g}, mu_r {cfg['mu_r']:g}), but consolidated at p0 with the loading's damping "
            f"{cfg['damping']:g} and wall_friction = {cfg['wall_friction']} the sample settled to {n:.4f} "
            f"(e0 {n / (1.0 - n):.3f}); the test starts there")


def _resume_entry(run: dict, tx: Triaxial, checkpoint_name: str) -> dict:
    env = environment()
    entry = {"from_step": tx.sim.step_count, "checkpoint": checkpoint_name, "environment": env}
    changed = [k for k in ("numpy", "numba", "python", "machine") if env[k] != run["environment"].get(k)]
    if changed:
        entry["warning"] = (f"{', '.join(changed)} differ from the start of the run: the last digits may differ "
                            "from an uninterrupted run")
    return entry


class _Stop(Exception):
    """A signal asked the run to stop at the next check point (after a checkpoint is written)."""


class _Driver:
    """One triaxial run into a result folder; ``state`` is what its checkpoints carry besides the
    simulation: the summary so far, the peak, the elapsed time, the resumes. SIGINT and SIGTERM
    (``interrupts``, caught by the caller): during the preparation they stop the run at once; from the
    end of the preparation, at the next check after a checkpoint (a second signal stops at once)."""

    def __init__(self, out: Path, run: dict, lab_curves, progress, interrupts: Interrupts):
        self.out, self.run, self.cfg = out, run, run["config"]
        self.lab_curves, self.progress, self.interrupts = lab_curves, progress, interrupts
        self.state = {"summary": {"status": "running", "grainlab": __version__, "inputs": dict(self.cfg),
                                  "environment": run["environment"]},
                      "peak": 0.0, "elapsed_s": 0.0, "steps0": 0, "checkpoints": 0, "resumes": []}
        self.t0 = time.perf_counter()
        self.last_checkpoint = None

    # -- phases ------------------------------------------------------------------------------------
    def go(self, sample=None, tx: Triaxial | None = None) -> dict:
        """The run from the start (``sample``: stored arrays and metadata, or None to prepare one) or, with
        ``tx``, from a checkpoint; returns the summary, also written to summary.json."""
        if tx is None:
            tx = self._start(sample)
            if tx is None:
                return self.state["summary"]
        return self._load(tx)

    def _start(self, sample) -> Triaxial | None:
        """Preparation (or the stored sample) and consolidation at p0; None if the run ended there."""
        try:
            sim = self.interrupts.interruptible(self._prepared, sample)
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
        self.interrupts.later = True  # from here a signal stops the run at the next check, after a checkpoint
        return self._triaxial(sim)

    def _prepared(self, sample):
        """The sample (stored, or prepared), consolidated at p0 with the loading's settings."""
        cfg, summary = self.cfg, self.state["summary"]
        if sample is not None:
            arrays, meta = sample
            sim = preparation.sample_simulation(arrays, law_of(cfg))
            summary["sample"] = {**self.run["sample"], "meta": meta}
        else:
            store = checkpoint.TuningStore(self.out / PREPARATION, key=sample_key(cfg))
            sim, prep = prepare(cfg, store)
            summary["preparation"] = {"mu_compaction": prep.mu_compaction, "mu_r_compaction": prep.mu_r_compaction,
                                      "compactions": len(prep.tries), "steps": prep.steps, "replayed": store.replayed,
                                      "settled": [list(t) for t in prep.settled]}
            if store.damaged:
                summary["preparation"]["store_damaged"] = store.damaged
        sim.damping = cfg["damping"]
        sim.safety = cfg["timestep_safety"]
        if cfg["wall_friction"] == "contact":
            sim.walls.mu[:], sim.walls.mu_r[:] = cfg["mu"], cfg["mu_r"]
        packing.equilibrate(sim, cfg["p0"], cfg["stress_tol"], cfg["unbalanced_tol"])
        return sim

    def _triaxial(self, sim) -> Triaxial:
        """The test on the consolidated sample, with its initial state and pictures recorded."""
        cfg, summary = self.cfg, self.state["summary"]
        summary["initial"] = {**state_of(sim), "n_bodies": sim.particles.n, "dt": sim.dt}  # n_c in state_of
        warning = porosity_warning(cfg, summary["initial"]) if "preparation" in summary else None
        if warning:
            summary["initial"]["porosity_warning"] = warning
            print(f"grainlab: warning: {warning}", file=sys.stderr)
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
        self.interrupts.later = True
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
            if self.interrupts.caught is not None:
                self._checkpoint(tx)
                raise _Stop(self.interrupts.name)
            if time.monotonic() - self.last_checkpoint >= self.cfg["checkpoint_every"]:
                self._checkpoint(tx)

        good = True
        try:
            self.interrupts.interruptible(self._loading, tx, target, on_row, on_check)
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
        if self.interrupts.caught is not None:
            summary["signal"] = self.interrupts.name
        return self._finish(tx, good)

    def _loading(self, tx: Triaxial, target: float, on_row, on_check) -> None:
        self._checkpoint(tx)
        (self.out / PREPARATION).unlink(missing_ok=True)  # the loading checkpoint supersedes it
        if self.interrupts.caught is not None:  # a signal came while the run was being set up
            raise _Stop(self.interrupts.name)
        tx.run(target, callback=on_row, on_check=on_check)
        self.state["summary"]["status"] = "complete"
        self._checkpoint(tx)

    # -- checkpoints -------------------------------------------------------------------------------
    def _checkpoint(self, tx: Triaxial) -> None:
        self.state["elapsed_s"] += time.perf_counter() - self.t0
        self.t0 = time.perf_counter()
        self.state["checkpoints"] += 1
        checkpoint.write(self.out, tx, self.state)
        self.state["summary"]["last_checkpoint"] = {"step": tx.sim.step_count, "axial_strain": tx.axial_strain(),
                                                    "rows": len(tx.history)}
        self.last_checkpoint = time.monotonic()

    # -- the end -----------------------------------------------------------------------------------
    def _finish_early(self, status: str, reason: str) -> None:
        summary = self.state["summary"]
        if self.interrupts.caught:
            summary["signal"] = self.interrupts.name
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
