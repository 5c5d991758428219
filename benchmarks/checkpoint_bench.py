"""Cost of checkpoints on the paper's sample size: write and read times, file size, and the share of a
run's time they take at the default interval. One JSON line on stdout.

    python benchmarks/checkpoint_bench.py [--n 7500] [--repeat 5] [--interval 120]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from grainlab import __version__
from grainlab.experiments import checkpoint
from grainlab.engine import measure
from grainlab.studies.bench import bench_simulation
from grainlab.lab.triaxial import Triaxial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=7500)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--interval", type=float, default=120.0, help="checkpoint interval, s (the default of runs)")
    args = ap.parse_args()
    sim = bench_simulation(args.n)
    sim.run(200)  # the packing's contacts load the walls
    tx = Triaxial(sim, "drained-compression", float(measure.box_stress(sim.walls).mean()))
    tx.run(2e-4)  # loading under way: history, servo state, recorded rows
    steps = 500
    t = time.perf_counter()
    sim.advance(steps, tx.drive())
    step_s = (time.perf_counter() - t) / steps
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        checkpoint.write(folder, tx, {})  # first write: page cache, imports
        writes, reads = [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            checkpoint.write(folder, tx, {"peak": 0.0})
            writes.append(time.perf_counter() - t)
            t = time.perf_counter()
            again, _ = checkpoint.read(folder / checkpoint.NAME)
            reads.append(time.perf_counter() - t)
        size = (folder / checkpoint.NAME).stat().st_size
    assert np.array_equal(again.sim.particles.pos, sim.particles.pos)
    write_s, read_s = float(np.median(writes)), float(np.median(reads))
    print(json.dumps({"bench": "checkpoint", "grainlab": __version__, "n": args.n, "threads": numba.get_num_threads(),
                      "pairs": int(sim.contacts.n_pairs), "file_bytes": size, "bytes_per_sphere": size / args.n,
                      "write_s": write_s, "read_s": read_s, "step_s": step_s,
                      "write_in_steps": write_s / step_s, "interval_s": args.interval,
                      "overhead_fraction": write_s / args.interval, "repeat": args.repeat}))


if __name__ == "__main__":
    main()
