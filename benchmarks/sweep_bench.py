"""Sweep throughput: the same runs one after another in one process, and as a sweep on a Dask LocalCluster.

    python benchmarks/sweep_bench.py [--runs 6] [--n 400] [--axial-strain 0.01] [--out results/sweep.json]

The runs are drained compressions of ``--n`` spheres (uniform-1.7 grading, porosity 0.44, 400 kPa),
differing by their sample seed. Three ways are timed, in this order, on a warm Numba cache:

- ``serial-1thread``: one process, one run after another, 1 Numba thread each;
- ``serial-all-threads``: the same with every core's thread for each run (what one would do without a sweep);
- ``sweep``: ``grainlab.studies.sweep`` on a LocalCluster of one worker process per core, 1 thread per run; end to
  end (cluster start, worker start-up and the Numba cache read in each worker, every run), with the
  cluster's start reported apart.

Runs per hour = runs / wall time × 3600; ``mean_run_s`` is a run's own wall time (its summary's), alone
and beside the other workers' runs. The result is one JSON object (stdout and ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numba

from grainlab import __version__, experiments
from grainlab.studies import sweep


def _configs(runs, n, strain):
    return [experiments.check_inputs({"preset": "paper-spheres", "n": n, "psd": "uniform-1.7", "porosity": 0.44,
                                      "axial_strain": strain, "record_every": strain / 5, "seed": s})
            for s in range(1, runs + 1)]


def _serial(cfgs, root: Path, threads: int) -> float:
    numba.set_num_threads(threads)
    t0 = time.perf_counter()
    for k, cfg in enumerate(cfgs):
        s = experiments.run_triaxial(cfg, root / f"run{k}", progress=False)
        assert s["status"] == "complete", s.get("reason")
    return time.perf_counter() - t0


def _sweep(cfgs, root: Path, workers: int) -> tuple[float, float]:
    import logging

    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    started = time.perf_counter() - t0
    try:
        jobs = [sweep.make_job(c, root, varied={"seed": c["seed"]}) for c in cfgs]
        with sweep.Sweeper(root, client=client, progress=False) as sw:
            rows = sw.run(jobs, name="bench")
        assert all(r["status"] == "complete" for r in rows), [r["error"] for r in rows]
        return time.perf_counter() - t0, started, sum(r["run_wall_clock_s"] for r in rows) / len(rows)
    finally:
        client.close()
        cluster.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--axial-strain", type=float, default=0.01)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "sweep.json"))
    args = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    cfgs = _configs(args.runs, args.n, args.axial_strain)
    root = Path(tempfile.mkdtemp(prefix="grainlab-sweep-bench-"))
    try:
        experiments.run_triaxial(cfgs[0], root / "warm-up", progress=False)  # compile or read the cache first
        times = {"serial-1thread": _serial(cfgs, root / "s1", 1),
                 "serial-all-threads": _serial(cfgs, root / "sall", numba.config.NUMBA_NUM_THREADS)}
        times["sweep"], cluster_start, run_in_sweep = _sweep(cfgs, root / "sweep", cores)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    result = {"benchmark": "sweep", "grainlab": __version__, "runs": args.runs, "n": args.n,
              "axial_strain": args.axial_strain, "cores": cores, "workers": cores, "machine": platform.platform(),
              "python": sys.version.split()[0], "wall_s": times, "cluster_start_s": cluster_start,
              "mean_run_s": {"serial-1thread": times["serial-1thread"] / args.runs, "sweep": run_in_sweep},
              "runs_per_hour": {k: args.runs / v * 3600 for k, v in times.items()},
              "sweep_speedup": {k: times[k] / times["sweep"] for k in ("serial-1thread", "serial-all-threads")}}
    text = json.dumps(result, indent=1)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
