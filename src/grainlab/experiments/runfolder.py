"""The result folder of a run: its lock, what may be written into it, its run record (``run.json``: what
is needed to rerun it exactly) and the checks that a folder can be resumed.

A folder holds, from the start, ``run.json`` (resolved config, pinned sample and grading files,
versions, threads) and ``config.toml`` (the resolved parameters, for ``--config``); the rest is written
by :mod:`grainlab.experiments.driver`.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import platform
from pathlib import Path

import numba
import numpy as np

from grainlab import __version__
from grainlab.experiments import checkpoint, config
from grainlab.experiments.inputs import grading_file
from grainlab.io import results

LOCK = ".lock"  # held (flock) by the process that runs in a result folder; released when it ends or dies
RUN_FORMAT = "grainlab-run"
RUN_VERSION = 1
PREPARATION = "preparation.npz"  # the compactions a preparation has finished (a checkpoint.TuningStore)


@contextlib.contextmanager
def locked(out: Path):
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


def status(out: Path):
    """The ``status`` of the folder's summary.json; None if it has none (running, killed) or it is damaged."""
    path = out / "summary.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text()).get("status")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return None


def check_out(out: Path, overwrite: bool) -> None:
    """``out`` (already created and locked) may receive a new run: empty, or ``overwrite``; old results removed."""
    if any(p.name != LOCK for p in out.iterdir()) and not overwrite:
        hint = ""
        if (out / "run.json").is_file() and status(out) not in ("complete", "failed"):
            hint = f", or continue the run there with: grainlab resume {out}"
        raise ValueError(f"--out {str(out)!r}: folder is not empty; use --overwrite to replace its results{hint}")
    for name in ("summary.json", "history.csv", "run.json", "config.toml", checkpoint.NAME, checkpoint.PREVIOUS,
                 PREPARATION):
        (out / name).unlink(missing_ok=True)
    for old in [*out.glob("*.png"), *out.glob("*.vtk"), *out.glob(".*.tmp"), *out.glob(".*.new")]:
        old.unlink()


def environment() -> dict:
    """What a bit-identical rerun needs besides the inputs: versions, thread count, machine."""
    return {"grainlab": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "threads": numba.get_num_threads(), "platform": platform.platform(),
            "machine": platform.machine()}


def pinned(path) -> dict:
    """A file a run depends on, by absolute name and content (SHA-256)."""
    return {"file": str(Path(path).resolve()), "sha256": results.file_sha256(path)}


def write_run(out: Path, cfg: dict, sample_pin: dict | None, lab) -> dict:
    """Write the run record (run.json) and config.toml of a new run in ``out``; returns the record."""
    run = {"format": RUN_FORMAT, "version": RUN_VERSION, "config": cfg, "environment": environment(),
           "sample": sample_pin, "lab": None if lab is None else str(Path(lab).resolve()),
           "psd": pinned(cfg["psd"]) if grading_file(cfg) else None}
    results.write_json(out / "run.json", run)
    results.write_atomic(out / "config.toml", config.to_toml(cfg).encode())
    return run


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


def check_resumable(out: Path, run: dict) -> None:
    """``ValueError`` if the (locked) run in ``out`` is finished, failed, or was started by another version."""
    done = status(out)
    if done == "complete":
        raise ValueError(f"run {str(out)!r}: already complete; nothing to resume")
    if done == "failed":
        reason = json.loads((out / "summary.json").read_text()).get("reason", "")
        raise ValueError(f"run {str(out)!r}: failed ({reason}); resuming would repeat the failure, fix the "
                         "cause and start a new run")
    started = run["environment"].get("grainlab")
    if started != __version__:
        raise ValueError(f"run {str(out)!r}: started with grainlab {started}, this is grainlab {__version__}; "
                         f"finish it with grainlab {started} or start a new run")


def check_pins(out: Path, run: dict) -> None:
    """A run without a checkpoint starts again from its inputs: its sample and grading files must be
    those it started with."""
    for what in ("sample", "psd"):
        pin = run[what]
        if pin is not None and (not Path(pin["file"]).is_file() or results.file_sha256(pin["file"]) != pin["sha256"]):
            raise ValueError(f"run {str(out)!r}: has no checkpoint, and its {what} file {pin['file']!r} is "
                             "missing or has changed since the run started; start a new run")


DRIVER_STATE = {"summary", "peak", "elapsed_s", "steps0", "checkpoints", "resumes"}  # what a checkpoint carries


def check_driver_state(state: dict, path: Path) -> None:
    missing = DRIVER_STATE - set(state)
    if missing:
        raise ValueError(f"checkpoint {str(path)!r}: incomplete driver state (no {', '.join(sorted(missing))})")
