"""Checkpoints: the complete state of a run in one safe file, from which it resumes bit for bit.

A checkpoint holds the simulation (particles, walls, the contact store with its history, the time-step
mode, the neighbour-list reference positions and pending rebuilds), the loading controller (triaxial
kinematics, servo integral state, recorded rows, next record) and the driver's own state (the JSON
``driver`` dict: peak, elapsed time, summary so far). A triaxial test draws no random numbers once its
sample exists; the seed that made the sample is in the resolved configuration.

Every attribute of these objects is stored: arrays as they are, floats in one float64 array (exact),
integers, booleans and strings in the JSON header. An attribute of any other type is an error here, so
that a new attribute can never be silently left out of a checkpoint.

Files are NPZ (:func:`grainlab.results.save_npz`: format tag, version, SHA-256, never unpickled). A
new checkpoint is written under a temporary name; then the last one becomes ``checkpoint-previous.npz``
and the new one takes its name, so a crash at any moment leaves at least one complete checkpoint.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import results
from .contacts import ContactStore
from .law import ContactLaw
from .servo import StressServo
from .simulation import Simulation
from .state import Particles
from .triaxial import COLUMNS, History, Triaxial
from .walls import Walls

FORMAT = "grainlab-checkpoint"
VERSION = 1
NAME = "checkpoint.npz"
PREVIOUS = "checkpoint-previous.npz"

# attributes that reference another stored object (re-linked on restore) or are derived caches
_LINKS = {"Simulation": ("particles", "walls", "contacts", "_law"), "Triaxial": ("sim", "history", "servo"),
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


def snapshot(tx: Triaxial, driver: dict) -> tuple[dict, dict]:
    """Arrays and JSON metadata of a triaxial run between two steps."""
    sim = tx.sim
    arrays, floats, plain = {}, {}, {}
    parts = [(sim, "sim"), (sim.particles, "particles"), (sim.walls, "walls"), (sim.contacts, "contacts"),
             (sim.law, "law"), (tx, "triaxial")]
    if tx.servo is not None:
        parts.append((tx.servo, "servo"))
    for obj, prefix in parts:
        _capture(obj, prefix, arrays, floats, plain)
    arrays["history"] = np.array(tx.history.rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    arrays["floats"] = np.array(list(floats.values()), dtype=np.float64)
    meta = {"float_names": list(floats), "plain": plain, "driver": driver, "step": sim.step_count,
            "servo": tx.servo is not None}
    return arrays, meta


def restore(arrays: dict, meta: dict) -> tuple[Triaxial, dict]:
    """The triaxial run (with its simulation) and the driver state of a snapshot."""
    floats = dict(zip(meta["float_names"], arrays["floats"].tolist()))
    plain = meta["plain"]
    args = (arrays, floats, plain)
    sim = _restore(Simulation, "sim", *args)
    sim.particles = _restore(Particles, "particles", *args)
    sim.walls = _restore(Walls, "walls", *args)
    sim.contacts = _restore(ContactStore, "contacts", *args)
    sim._law = _restore(ContactLaw, "law", *args)
    tx = _restore(Triaxial, "triaxial", *args)
    tx.sim = sim
    tx.history = History([tuple(r) for r in arrays["history"].tolist()])
    tx.servo = None
    if meta["servo"]:
        tx.servo = _restore(StressServo, "servo", *args)
        tx.servo.walls = sim.walls
    return tx, meta["driver"]


def write(folder, tx: Triaxial, driver: dict) -> Path:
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


def read(path) -> tuple[Triaxial, dict]:
    """Restore the run stored in one checkpoint file; ``ValueError`` naming the file if it is unusable."""
    arrays, meta = results.load_npz(path, FORMAT, VERSION, "checkpoint")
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
