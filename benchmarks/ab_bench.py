"""A/B of the engine step against another grainlab source tree, in one process (issue 19).

The other tree's package is copied under the name ``grainlab_ab`` (its absolute imports renamed), so both
versions step the same benchmark packing (:func:`grainlab.studies.bench.bench_packing`) in alternating
rounds, under the same machine state: this VM's speed drifts 2–4× over minutes, so only ratios measured
this way are compared. After every round both assemblies have taken the same steps, and their positions
and velocities are compared bit for bit (the refactor changed no arithmetic).

    python benchmarks/ab_bench.py --against /path/to/old/src --n 7500 --rounds 10 --steps 200 \
        --out benchmarks/results/ab-issue19.json
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import grainlab
from grainlab.studies import bench


def load_copy(src: Path, where: Path):
    """The grainlab package of source tree ``src`` imported as ``grainlab_ab`` from a copy in ``where``."""
    pkg = src / "grainlab" if (src / "grainlab").is_dir() else src
    dst = where / "grainlab_ab"
    shutil.copytree(pkg, dst, ignore=shutil.ignore_patterns("__pycache__"))
    for f in dst.rglob("*.py"):
        text = f.read_text()
        f.write_text(re.sub(r"\b(from|import) grainlab\b(?!_)", r"\1 grainlab_ab", text))
    sys.path.insert(0, str(where))
    return importlib.import_module("grainlab_ab")


def _polyhedra(pkg):
    for name in ("engine.state", "state"):
        try:
            return importlib.import_module(f"{pkg.__name__}.{name}").polyhedra
        except ModuleNotFoundError:
            continue
    raise ModuleNotFoundError(f"{pkg.__name__}: no polyhedra builder")


def simulation(pkg, n: int, seed: int, shape: str):
    """The benchmark assembly of ``bench_simulation``, built with package ``pkg``'s own classes."""
    pos, radius, lo, hi, extra = bench.bench_packing(n, seed, shape=shape)
    if shape == "polyhedron":
        law = bench.POLY_LAW
        table = bench._toyoura_table()
        parts = _polyhedra(pkg)(pos, radius, extra["shape"], table, quat=extra["quat"])
        return pkg.Simulation(parts, pkg.box(lo, hi, mu=law.mu, mu_r=0.0),
                              pkg.ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=law.mu, mu_r=0.0), shapes=table)
    law = bench.PAPER_LAW
    return pkg.Simulation(pkg.spheres(pos, radius), pkg.box(lo, hi, mu=law.mu, mu_r=law.mu_r),
                          pkg.ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=law.mu, mu_r=law.mu_r))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", required=True, type=Path, help="the other tree's src folder (or its package)")
    ap.add_argument("--n", type=int, default=7500)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=200, help="steps per round and version")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--shape", choices=bench.SHAPES, default="sphere")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    numba.set_num_threads(a.threads)
    with tempfile.TemporaryDirectory() as tmp:
        other = load_copy(a.against, Path(tmp))
        sims = {"this": simulation(grainlab, a.n, a.seed, a.shape), "other": simulation(other, a.n, a.seed, a.shape)}
        compile_s = {}
        for name, sim in sims.items():
            t0 = time.perf_counter()
            sim.run(20)  # compiles (or loads) the kernels
            compile_s[name] = time.perf_counter() - t0
        times = {name: [] for name in sims}
        identical = True
        for _ in range(a.rounds):
            for name, sim in sims.items():
                t0 = time.perf_counter()
                sim.run(a.steps)
                times[name].append((time.perf_counter() - t0) / a.steps)
            p, q = sims["this"].particles, sims["other"].particles
            identical &= bool(np.array_equal(p.pos, q.pos) and np.array_equal(p.vel, q.vel))
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {"n": a.n, "shape": a.shape, "threads": a.threads, "rounds": a.rounds, "steps": a.steps,
           "this_version": grainlab.__version__, "other_tree": str(a.against),
           "median_ms_per_step": {k: 1e3 * v for k, v in med.items()},
           "best_ms_per_step": {k: 1e3 * min(v) for k, v in times.items()},
           "this_over_other": med["this"] / med["other"],
           "first_run_s": compile_s, "bit_identical_state": identical,
           "rounds_ms": {k: [1e3 * t for t in v] for k, v in times.items()}}
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")
    return out


if __name__ == "__main__":
    main()
