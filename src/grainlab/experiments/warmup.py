"""Compile the kernels of a body kind ahead of the first real run (``grainlab compile``): a tiny sample of
that kind is prepared (by compaction, then by deposition) and loaded in a drained and an undrained test
through the same functions as any run, so that the kernels reach Numba's cache with the signatures real runs use. Useful once after an
install, before a sweep starts many workers at once, or in the background while other work runs."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from grainlab.experiments import config
from grainlab.experiments.driver import run_triaxial
from grainlab.experiments.inputs import save_prepared

# the smallest samples the presets accept, loose enough that the first compaction is kept; a few hundred
# steps of loading go through every kernel of the loop
TINY = {
    "spheres": {"preset": "paper-spheres", "n": 100, "psd": "uniform-1.7", "porosity": 0.47, "porosity_tol": 0.05},
    "polyhedra": {"preset": "paper-polyhedra-set1", "n": 50, "porosity": 0.47, "porosity_tol": 0.05},
}
LOADING = {"p0": 100e3, "seed": 1, "inertial_number": 1e-2, "axial_strain": 5e-4, "record_every": 2.5e-4}
KINDS = tuple(TINY)
METHODS = ("isotropic", "deposition")  # the preparations (Section 2.4) whose own kernels are compiled


def compile_kernels(kinds=KINDS, methods=METHODS) -> dict:
    """Run the tiny tests of each body kind in ``kinds``; returns the wall seconds of each (compile and
    the short run; a kind already in the cache takes a few seconds). The loading is compiled on an
    isotropic sample in any case; ``methods`` without "deposition" leaves out the deposition's own kernels
    (its random cloud and settling: for polyhedra most of the warm-up's own work, 20 s of 27 s)."""
    unknown = [k for k in kinds if k not in TINY]
    if unknown:
        raise ValueError(f"kind = {unknown[0]!r}: must be one of {', '.join(KINDS)}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise ValueError(f"method = {(unknown or [''])[0]!r}: must be one of {', '.join(METHODS)}")
    seconds = {}
    with tempfile.TemporaryDirectory(prefix="grainlab-compile-") as tmp:
        for kind in kinds:
            t0 = time.perf_counter()
            sample = Path(tmp) / f"{kind}.npz"
            save_prepared(config.complete({**TINY[kind], **LOADING}), sample)
            for path in ("drained-compression", "undrained-compression"):
                cfg = config.complete({**TINY[kind], **LOADING, "path": path})
                run_triaxial(cfg, Path(tmp) / f"{kind}-{path}", sample=sample, progress=False)
            if "deposition" in methods:  # the other preparation (Section 2.4): gravity deposition from a random cloud
                save_prepared(config.complete({**TINY[kind], **LOADING, "method": "deposition"}),
                              Path(tmp) / f"{kind}-deposited.npz")
            seconds[kind] = round(time.perf_counter() - t0, 2)
    return seconds
