"""Checkpoints: the complete state of a run in one safe file, from which it resumes bit for bit.

A checkpoint holds the simulation (particles, walls, the contact store with its history, the time-step
mode, the neighbour-list reference positions and pending rebuilds), the loading controller (triaxial
kinematics, servo integral state, recorded rows, next record) and the driver's own state (the JSON
``driver`` dict: peak, elapsed time, summary so far). A triaxial test draws no random numbers once its
sample exists; the seed that made the sample is in the resolved configuration.

Every attribute of these objects is stored: arrays as they are, floats in one float64 array (exact),
integers, booleans and strings in the JSON header. An attribute of any other type is an error here, so
that a new attribute can never be silently left out of a checkpoint.

Files are NPZ (:func:`grainlab.io.results.save_npz`: format tag, version, SHA-256, never unpickled). A
new checkpoint is written under a temporary name; then the last one becomes ``checkpoint-previous.npz``
and the new one takes its name, so a crash at any moment leaves at least one complete checkpoint.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from grainlab.io import results
from grainlab.engine.contacts import HINT_COLS, ContactStore
from grainlab.engine.law import ContactLaw
from grainlab.engine.servo import StressServo
from grainlab.shapes.table import ShapeTable
from grainlab.engine.simulation import Simulation, block_scratch
from grainlab.engine.state import Particles
from grainlab.lab.triaxial import COLUMNS, History, Triaxial
from grainlab.engine.walls import Walls

FORMAT = "grainlab-checkpoint"
VERSION = 2  # 2: contact store with first- and second-body rows (grainlab 0.4)
NAME = "checkpoint.npz"
PREVIOUS = "checkpoint-previous.npz"

# attributes that reference another stored object (re-linked on restore) or are derived caches
_LINKS = {"Simulation": ("particles", "walls", "contacts", "_law", "shapes", "_scratch", "_factors", "_factors_of"),
          "Triaxial": ("sim", "history", "servo"),
          "StressServo": ("walls",), "Walls": ("_box_index",)}
_PLAIN = (bool, int, str, type(None))


def _capture(obj, prefix: str, arrays: dict, floats: dict, plain: dict) -> None:
    skip = _LINKS.get(type(obj).__name__, ())
    for name, value in vars(obj).items():
        if name in skip:
            continue
        key = f"{prefix}.{name}"
        if isinstance(value, np.ndarray):
            arrays[key] = value
        elif isinstance(value, (float, np.floating)):
            floats[key] = float(value)
        elif isinstance(value, (np.integer, np.bool_)):
            plain[key] = value.item()
        elif isinstance(value, _PLAIN) or (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            plain[key] = value
        else:
            raise TypeError(f"checkpoint: {type(obj).__name__}.{name} of type {type(value).__name__} has no stored form")


def _restore(cls, prefix: str, arrays: dict, floats: dict, plain: dict):
    obj = cls.__new__(cls)
    head = prefix + "."
    for store in (arrays, floats, plain):
        for key, value in store.items():
            if key.startswith(head):
                object.__setattr__(obj, key[len(head):], value)  # frozen dataclasses (ContactLaw) included
    return obj


def _sim_parts(sim: Simulation) -> list:
    return [(sim, "sim"), (sim.particles, "particles"), (sim.walls, "walls"), (sim.contacts, "contacts"),
            (sim.law, "law"), (sim.shapes, "shapes")]


def snapshot(run, driver: dict) -> tuple[dict, dict]:
    """Arrays and JSON metadata of ``run`` between two steps: a :class:`Triaxial` test (with its
    simulation) or a bare :class:`Simulation` (a preparation)."""
    tx = run if isinstance(run, Triaxial) else None
    sim = run.sim if tx is not None else run
    parts = _sim_parts(sim)
    if tx is not None:
        parts.append((tx, "triaxial"))
        if tx.servo is not None:
            parts.append((tx.servo, "servo"))
    arrays, floats, plain = {}, {}, {}
    for obj, prefix in parts:
        _capture(obj, prefix, arrays, floats, plain)
    if tx is not None:
        arrays["history"] = np.array(tx.history.rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    arrays["floats"] = np.array(list(floats.values()), dtype=np.float64)
    meta = {"kind": "simulation" if tx is None else "triaxial", "float_names": list(floats), "plain": plain,
            "driver": driver, "step": sim.step_count, "servo": tx is not None and tx.servo is not None}
    return arrays, meta


def _widen_hints(c: ContactStore) -> None:
    """A checkpoint of before the facet cache (grainlab 0.5) holds 2 hint columns: the facet columns are
    added empty (−1), which the next query fills."""
    if c.hint is not None and c.hint.ndim == 2 and c.hint.shape[1] < HINT_COLS:
        pad = np.full((c.hint.shape[0], HINT_COLS - c.hint.shape[1]), -1, np.int64)
        c.hint = np.ascontiguousarray(np.hstack([c.hint.astype(np.int64), pad]))


def restore(arrays: dict, meta: dict):
    """The run of a snapshot (a :class:`Triaxial` with its simulation, or a :class:`Simulation`) and the
    driver state."""
    floats = dict(zip(meta["float_names"], arrays["floats"].tolist()))
    args = (arrays, floats, meta["plain"])
    sim = _restore(Simulation, "sim", *args)
    sim.particles = _restore(Particles, "particles", *args)
    sim.walls = _restore(Walls, "walls", *args)
    sim.contacts = _restore(ContactStore, "contacts", *args)
    _widen_hints(sim.contacts)
    sim._law = _restore(ContactLaw, "law", *args)
    sim.shapes = _restore(ShapeTable, "shapes", *args)
    sim._scratch = block_scratch()  # sized for this machine's thread pool
    if meta["kind"] == "simulation":
        return sim, meta["driver"]
    tx = _restore(Triaxial, "triaxial", *args)
    tx.sim = sim
    tx.history = History([tuple(r) for r in arrays["history"].tolist()])
    tx.servo = None
    if meta["servo"]:
        tx.servo = _restore(StressServo, "servo", *args)
        tx.servo.walls = sim.walls
    return tx, meta["driver"]


def write(folder, tx, driver: dict) -> Path:
    """Checkpoint the run into ``folder``; the previous checkpoint is kept until the new one is complete."""
    folder = Path(folder)
    arrays, meta = snapshot(tx, driver)
    tmp = folder / f".{NAME}.new"
    results.save_npz(tmp, FORMAT, VERSION, arrays, meta, compress=False)
    last = folder / NAME
    if last.exists():
        os.replace(last, folder / PREVIOUS)
    os.replace(tmp, last)
    return last


def read(path, kind: str = "triaxial"):
    """Restore the run (of ``kind``, triaxial or simulation) stored in one checkpoint file, and its driver
    state; ``ValueError`` naming the file if it is unusable."""
    arrays, meta = results.load_npz(path, FORMAT, VERSION, "checkpoint")
    if meta.get("kind") != kind:
        raise ValueError(f"checkpoint {str(path)!r}: holds a {meta.get('kind')!r} state, not a {kind!r} one")
    try:
        return restore(arrays, meta)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"checkpoint {str(path)!r}: incomplete grainlab checkpoint ({type(e).__name__}: {e})") from None


def read_latest(folder) -> tuple[Triaxial, dict, Path] | None:
    """The most recent usable checkpoint of a run folder (the previous one if the last is damaged), or None
    if the folder has none. ``ValueError`` if checkpoints exist but none is usable."""
    folder = Path(folder)
    errors = []
    for name in (NAME, PREVIOUS):
        path = folder / name
        if path.exists():
            try:
                return (*read(path), path)
            except ValueError as e:
                errors.append(str(e))
    if errors:
        raise ValueError("; ".join(errors))
    return None


class TuningStore:
    """The compactions a preparation has finished (:func:`grainlab.lab.preparation._tune`), kept in a file
    so that a later attempt with the same inputs replays them instead of redoing them: the friction
    knob, the porosity and the steps of each, and the state of the best one so far. ``key`` (the
    resolved config) must match for a file to be used. Rewritten atomically after each compaction; a
    damaged or foreign file only means the compactions are redone (they are seeded)."""

    def __init__(self, path, key: dict):
        self.path = Path(path)
        self.key = json.loads(json.dumps(key))  # as it reads back from the file
        self.tries, self.best, self.damaged, self.replayed = {}, None, None, 0
        if self.path.exists():
            try:
                sim, driver = read(self.path, kind="simulation")
                if driver["key"] != self.key:
                    raise ValueError(f"checkpoint {str(self.path)!r}: made with other inputs")
                self.tries = {float(t): tuple(v) for t, v in driver["tries"]}
                self.best = (float(driver["best"]), sim)
            except (ValueError, KeyError, TypeError) as e:
                self.damaged = str(e)

    def get(self, t: float):
        """(simulation or None, porosity, steps, settled) of a finished compaction at knob ``t``, or None;
        ``settled``: (porosity, steps) once the test's friction was restored, or None if not measured."""
        if t not in self.tries:
            return None
        self.replayed += 1
        sim = self.best[1] if self.best is not None and self.best[0] == t else None
        porosity, steps, *settled = self.tries[t]
        return sim, porosity, steps, (tuple(settled[0]) if settled else None)

    def put(self, t: float, sim: Simulation, porosity: float, steps: int, best: float, settled=None) -> None:
        """Record a finished compaction (and, with ``settled``, the (porosity, steps) of its settling with the
        test's friction); ``best`` is the knob of the best one so far (whose compaction state is stored)."""
        self.tries[t] = (porosity, steps) if settled is None else (porosity, steps, list(settled))
        if best == t:
            self.best = (t, sim)
        driver = {"key": self.key, "tries": [[k, list(v)] for k, v in self.tries.items()], "best": self.best[0]}
        arrays, meta = snapshot(self.best[1], driver)
        results.save_npz(self.path, FORMAT, VERSION, arrays, meta, compress=False)
