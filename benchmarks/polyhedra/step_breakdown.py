"""Where a polyhedral step's pair kernel spends its time, by outcome of the rows, on the bench packing.

    python benchmarks/polyhedra/step_breakdown.py [--n 1000] [--steps 50] [--repeat 15] [--out FILE.json]

One thread, CPU time of the timing thread, best of ``--repeat``. On the ``grainlab bench --shape polyhedron``
packing of N grains after ``--steps`` steps, ``interaction.polyhedron_forces`` is called on the same state
(caches and history restored before each call):

- ``pair_kernel_us``: as the step calls it;
- ``without_walls_us``: no wall rows (their cost: the difference);
- ``culled_only_us``: every pair row skipped by its gap bound (the loop, gravity and the sums: what a
  culled row costs), no walls;
- ``touching_only_us``: the rows apart skipped, the touching ones queried and through the law.

and the narrow phase alone (``core_query_cached`` in a compiled loop, benchmarks/narrowphase_packing.py) on
the queries of that step, by class: penetrating answered from the cached facet, penetrating by the warm
path (facet missing or not certified again), separated cores. The law and the row's bookkeeping are
what the touching rows cost beyond their queries. Costs per row in ns. Output: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import narrowphase_packing as npk  # noqa: E402


def _kernel(sim, repeat, gap=None, walls=True):
    """µs of the pair kernel on sim's state, best of ``repeat`` (narrowphase_packing.pair_kernel_call)."""
    from grainlab.engine import interaction

    npk.pair_kernel_call(interaction, sim, gap, walls)  # loaded and warm
    return min(npk.pair_kernel_call(interaction, sim, gap, walls)[0] for _ in range(repeat)) * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    import grainlab.engine.narrowphase as gjk
    from grainlab.studies.bench import bench_simulation

    sim = bench_simulation(a.n, shape="polyhedron")
    sim.run(a.steps)
    c = sim.contacts
    touching = c.ov > 0.0
    res = {"benchmark": "polyhedra_step_breakdown", "n": a.n, "steps_before": a.steps, "threads": 1,
           "timing": "CPU time of the timing thread, best of --repeat", "rows": int(c.n_pairs),
           "touching_rows": int(touching.sum()), "wall_rows": int(c.ww.shape[0])}
    res["pair_kernel_us"] = _kernel(sim, a.repeat)
    res["without_walls_us"] = _kernel(sim, a.repeat, walls=False)
    res["culled_only_us"] = _kernel(sim, a.repeat, gap=np.full_like(c.gap, np.inf), walls=False)
    res["touching_only_us"] = _kernel(sim, a.repeat, gap=np.where(touching, c.gap, np.inf), walls=False)

    npk._check_cache()
    Q = npk.queries_of(sim)
    runs = npk._loops([gjk], Q)
    _, (out,) = npk.time_modules(runs, Q, 1, slice(None))
    classes = {"penetrating_cached_facet": (out[:, 1] < 0) & (out[:, 13] == 1),
               "penetrating_warm_path": (out[:, 1] < 0) & (out[:, 13] != 1),
               "separated": out[:, 1] >= 0}
    res["queries"] = {}
    total = 0.0
    for name, mask in classes.items():
        sel = np.nonzero(mask)[0]
        us, _ = npk.time_modules(runs, Q, a.repeat, sel)
        res["queries"][name] = {"count": int(len(sel)), "ns_per_query": round(us[0] * 1e3, 1)}
        total += us[0] * len(sel)
    res["queries_us"] = total
    per = lambda us, k: round(us * 1e3 / max(k, 1), 1)  # noqa: E731
    t = res["touching_rows"]
    res["ns_per_row"] = {
        "culled": per(res["culled_only_us"], res["rows"]),
        "wall": per(res["pair_kernel_us"] - res["without_walls_us"], res["wall_rows"]),
        "touching_all_in": per(res["touching_only_us"] - res["culled_only_us"] * (res["rows"] - t) / res["rows"], t),
        "touching_beyond_query": per(res["touching_only_us"] - res["culled_only_us"] * (res["rows"] - t) / res["rows"]
                                     - total, t)}
    txt = json.dumps(res, indent=1)
    if a.out:
        Path(a.out).write_text(txt + "\n")
    print(txt)
    return res


if __name__ == "__main__":
    main()
