"""Cost of the core narrow phase (grainlab.engine.narrowphase.core_query) per query, cold and warm.

Three templates like the paper's Group 1 (Table 1): random convex hulls of 128, 78 and 203 points on
ellipsoids of aspect ratio 2.3, 1.59 and 1.85 (L1 : L2 : L3 = AR : 1 : 0.8), scaled to a volume-equivalent
radius of 1. For each of the six template pairs, ``--configs`` random configurations (random orientations,
random direction between the centres, size ratio up to 1.5) are placed at the typical DEM states:

* ``separated``: cores 1e-2 × the size apart (GJK only);
* ``penetrating``: cores overlapping by about 1e-3 × the size (GJK + EPA), body j having come in along
  a random direction (the contact then lies generically inside a facet of D: vertex–face or edge–edge);
* ``penetrating_vertex_contact``: the same depth, body j pushed in along the closest-point normal of a
  far-away start, which makes a vertex–vertex contact (a vertex of D): EPA's worst case.

With the paper's relative rounding of 1e-4 (Section 3.2), an overlap of 1e-3 of the size means
penetrating cores: that is the common case of a packing, not the exception.

Each configuration is then moved as in one DEM step (centres by 1e-4 × size, orientations by 1e-4 rad):
``cold`` queries it from scratch (zero guess, no hints), ``warm`` from the previous step's normal and
support hints, as the interaction loop does. The timing loop is a compiled (Numba) loop over the
configurations, single thread, best of ``--repeat`` passes in CPU time of the timing thread (the shared
cores' other loads do not count; passes of several kernels are interleaved). Compile time is measured in
fresh processes: with an empty Numba cache (true compile) and with the cache filled (cache load), plus the
same-process first call. Output: JSON to ``--out`` (default benchmarks/results/narrowphase.json), also
printed.

``--baseline PATH`` times another (single-file) version of the narrow phase (e.g. an old one, from
``git show ebd468e:src/grainlab/shapes/gjk.py``) on the same configurations in the same run; ``--packing
SAMPLE`` adds the queries of a real polyhedral packing, their counts (supports, EPA runs, allocations), and
the pair kernel and the DEM step, before / after (benchmarks/narrowphase_packing.py).

Warm penetrating queries mostly take the certified facet path (see the narrowphase docstring); vertex–vertex
contacts (``penetrating_vertex_contact``: the origin within the depth of a vertex of D) cannot be certified
by a facet and fall back to EPA.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections import namedtuple
from pathlib import Path

import numpy as np

Template = namedtuple("Template", "verts tris rounding volume inertia name")
SHAPES = (("P1", 128, 2.3), ("P2", 78, 1.59), ("P3", 203, 1.85))
SEP = 1e-2
OVERLAP = 1e-3
STEP_MOVE = 1e-4
TOL = 1e-10
STATES = ("separated", "penetrating", "penetrating_vertex_contact")


def _table(seed=2021):
    from scipy.spatial import ConvexHull

    from grainlab.shapes.table import ShapeTable, hull

    rng = np.random.default_rng(seed)
    out = []
    for name, n, ar in SHAPES:
        p = rng.normal(size=(n, 3))
        p /= np.linalg.norm(p, axis=1)[:, None]
        p *= (ar, 1.0, 0.8)
        v, t = hull(p)
        v = v - v.mean(axis=0)
        r_eq = (3 * ConvexHull(v).volume / (4 * np.pi)) ** (1 / 3)
        v = v / r_eq
        assert v.shape[0] == n
        out.append(Template(v, t, 0.05, 4.18879, np.ones(3), name))
    return ShapeTable.of(out)


def _kernel(core_query=None):
    from numba import njit

    if core_query is None:
        from grainlab.engine.narrowphase import core_query

    @njit(cache=False)
    def run(verts, vstart, nstart, nbr, pos, quat, size, shape, g, hint, out_dist, out_iters, out_status):
        """One query per configuration c: bodies 2c (i) and 2c + 1 (j)."""
        m = g.shape[0]
        for c in range(m):
            i = 2 * c
            j = i + 1
            si = size[i]
            sj = size[j]
            r = core_query(verts, vstart, nstart, nbr, pos, quat, i, si, shape[i], j, sj, shape[j],
                           g[c, 0], g[c, 1], g[c, 2], hint[c, 0], hint[c, 1], TOL * min(si, sj))
            out_status[c] = r[0]
            out_dist[c] = r[1]
            out_iters[c] = r[13]
            hint[c, 2] = r[11]
            hint[c, 3] = r[12]
            g[c, 3] = r[2]
            g[c, 4] = r[3]
            g[c, 5] = r[4]
        return 0

    return run


def _rand_quat(rng, m):
    q = rng.normal(size=(m, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


def _qmul(a, b):
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def _query_all(tab, run, pos, quat, size, shape):
    m = pos.shape[0] // 2
    g = np.zeros((m, 6))
    hint = -np.ones((m, 4), np.int64)
    d = np.empty(m)
    run(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, size, shape, g, hint, d, np.empty(m, np.int64),
        np.empty(m, np.int64))
    return d, g[:, 3:6].copy()


def _configs(tab, run, ka, kb, m, target, rng, placement):
    """m configurations of templates (ka, kb) at core signed distance ≈ target × min size.

    placement "approach": body j comes from far away along a random direction u until the cores touch
    (bisection on the signed distance, convex along the line), then moves on along u until the target —
    the way contacts form in a packing: the first touch is generically inside a facet of D (vertex–face or
    edge–edge). placement "normal": body j is moved along the closest-point normal of the far-away start,
    which makes the contact at a vertex of D (vertex–vertex): EPA's worst case, where all the facets around
    that vertex lie within the depth."""
    size = np.empty(2 * m)
    size[0::2] = 1.0
    size[1::2] = rng.uniform(1.0 / 1.5, 1.5, m)
    shape = np.empty(2 * m, np.int64)
    shape[0::2], shape[1::2] = ka, kb
    quat = _rand_quat(rng, 2 * m)
    u = rng.normal(size=(m, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    pos = np.zeros((2 * m, 3))
    pos[0::2] = rng.uniform(-1, 1, (m, 3))
    L = np.minimum(size[0::2], size[1::2])
    far = 12.0 * L
    if placement == "normal":
        pos[1::2] = pos[0::2] + far[:, None] * u
        for _ in range(2):  # along the normal: exact for a separation; for an overlap, re-placed once
            d, n = _query_all(tab, run, pos, quat, size, shape)
            pos[1::2] += (target * L - d)[:, None] * n
    else:
        lo, hi = np.zeros(m), far.copy()  # signed distance < 0 at s = lo (centres together), > 0 at hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            pos[1::2] = pos[0::2] + mid[:, None] * u
            d, _ = _query_all(tab, run, pos, quat, size, shape)
            lo, hi = np.where(d > 0, lo, mid), np.where(d > 0, mid, hi)
        s = hi.copy()
        if target > 0:
            pos[1::2] = pos[0::2] + s[:, None] * u  # touching: move out along the normal, exactly
            d, n = _query_all(tab, run, pos, quat, size, shape)
            pos[1::2] += (target * L - d)[:, None] * n
        else:
            step = -target * L
            for _ in range(3):  # on along u, the depth ≈ linear in the step
                pos[1::2] = pos[0::2] + (s - step)[:, None] * u
                d, _ = _query_all(tab, run, pos, quat, size, shape)
                step = step * np.clip(target * L / np.minimum(d, -1e-300), 0.2, 5.0)
            pos[1::2] = pos[0::2] + (s - step)[:, None] * u
    # one DEM step later
    pos2 = pos + rng.normal(size=pos.shape) * STEP_MOVE * np.repeat(L, 2)[:, None]
    rv = rng.normal(size=(2 * m, 3)) * STEP_MOVE
    ang = np.linalg.norm(rv, axis=1)
    dq = np.concatenate([np.cos(ang / 2)[:, None], np.sin(ang / 2)[:, None] * rv / ang[:, None]], axis=1)
    quat2 = _qmul(dq, quat)
    return size, shape, pos, quat, pos2, quat2, L


def _time(tab, runs, pos, quat, size, shape, g0, h0, repeat):
    """Best of ``repeat`` passes of each kernel of ``runs`` (interleaved, so that a load on the shared cores
    hits them alike), in CPU time of this thread: [(µs per query, dist, iters, status)] per kernel."""
    m = g0.shape[0]
    best = [np.inf] * len(runs)
    outs = [None] * len(runs)
    for _ in range(repeat):
        for k, run in enumerate(runs):
            g = g0.copy()
            hint = h0.copy()
            d = np.empty(m)
            it = np.empty(m, np.int64)
            st = np.empty(m, np.int64)
            t0 = time.thread_time()
            run(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, size, shape, g, hint, d, it, st)
            best[k] = min(best[k], time.thread_time() - t0)
            outs[k] = (d, it, st)
    return [(best[k] / m * 1e6, *outs[k]) for k in range(len(runs))]


def _compile_times():
    """First-call time of core_query in fresh processes: empty cache (compile) and filled cache (load)."""
    code = ("import time, numpy as np\n"
            "from grainlab.engine.narrowphase import core_query\n"
            "from grainlab.shapes.table import adjacency\n"
            "v = np.array([[1.,1,1],[1,-1,-1],[-1,1,-1],[-1,-1,1]])\n"
            "ns, nb = adjacency(np.array([[0,1,2],[0,3,1],[0,2,3],[1,3,2]]), 4)\n"
            "vs = np.array([0, 4]); pos = np.array([[0.,0,0],[3,0,0]]); q = np.array([[1.,0,0,0],[1,0,0,0]])\n"
            "t = time.perf_counter()\n"
            "core_query(v, vs, ns, nb, pos, q, 0, 1.0, 0, 1, 1.0, 0, 0., 0., 0., -1, -1, 1e-10)\n"
            "print(time.perf_counter() - t)\n")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        for label in ("compile_s_empty_cache", "load_s_filled_cache"):
            r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            out[label] = round(float(r.stdout.strip().splitlines()[-1]), 3)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=2000, help="configurations per template pair and state")
    ap.add_argument("--repeat", type=int, default=5, help="timed passes (best kept)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "narrowphase.json"))
    ap.add_argument("--baseline", default=None,
                    help="another (single-file) version of the narrow phase, timed on the same configurations")
    ap.add_argument("--packing", default=None,
                    help="a polyhedral grainlab sample: also time the queries of a real packing "
                         "(benchmarks/narrowphase_packing.py)")
    ap.add_argument("--packing-steps", type=int, default=50)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    from grainlab.engine.narrowphase import EPA_MAX_ITER, GJK_MAX_ITER, core_query  # noqa: F401

    import_s = time.perf_counter() - t0
    tab = _table()
    run = _kernel()
    runs = [run]
    sys.path.insert(0, str(Path(__file__).parent))
    if args.baseline:
        from narrowphase_packing import _module

        runs.append(_kernel(_module(args.baseline).core_query))
    t0 = time.perf_counter()
    m0 = 1
    run(tab.verts, tab.vstart, tab.nstart, tab.nbr, np.array([[0.0, 0, 0], [5, 0, 0]]),
        np.array([[1.0, 0, 0, 0], [1, 0, 0, 0]]), np.ones(2), np.zeros(2, np.int64), np.zeros((m0, 6)),
        -np.ones((m0, 4), np.int64), np.empty(m0), np.empty(m0, np.int64), np.empty(m0, np.int64))
    first_call_s = time.perf_counter() - t0

    rng = np.random.default_rng(args.seed)
    rows = []
    for a in range(3):
        for b in range(a, 3):
            for state, target, placement in (("separated", SEP, "approach"), ("penetrating", -OVERLAP, "approach"),
                                             ("penetrating_vertex_contact", -OVERLAP, "normal")):
                size, shape, pos, quat, pos2, quat2, L = _configs(tab, run, a, b, args.configs, target, rng,
                                                                  placement)
                m = args.configs
                # this step's answer (the warm start for the next one)
                g = np.zeros((m, 6))
                h = -np.ones((m, 4), np.int64)
                run(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, size, shape, g, h, np.empty(m),
                    np.empty(m, np.int64), np.empty(m, np.int64))
                g_warm = np.zeros((m, 6))
                g_warm[:, :3] = g[:, 3:6]
                h_warm = -np.ones((m, 4), np.int64)
                h_warm[:, :2] = h[:, 2:4]
                cold = _time(tab, runs, pos2, quat2, size, shape, np.zeros((m, 6)), -np.ones((m, 4), np.int64),
                             args.repeat)
                warm = _time(tab, runs, pos2, quat2, size, shape, g_warm, h_warm, args.repeat)
                us_cold, d_cold, it_cold, st_cold = cold[0]
                us_warm, d_warm, it_warm, st_warm = warm[0]
                rows.append({
                    "pair": f"{SHAPES[a][0]}({SHAPES[a][1]})-{SHAPES[b][0]}({SHAPES[b][1]})",
                    "state": state,
                    "placement": placement,
                    "configs": m,
                    "dist_over_size_median": float(np.median(d_cold / L)),
                    "us_per_query_cold": round(us_cold, 3),
                    "us_per_query_warm": round(us_warm, 3),
                    "iters_mean_cold": round(float(it_cold.mean()), 2),
                    "iters_mean_warm": round(float(it_warm.mean()), 2),
                    "failures_cold": int((st_cold < 0).sum()),
                    "failures_warm": int((st_warm < 0).sum()),
                    "max_warm_cold_dist_diff_over_size": float(np.max(np.abs(d_warm - d_cold) / L)),
                })
                if args.baseline:
                    rows[-1].update({
                        "baseline_us_per_query_cold": round(cold[1][0], 3),
                        "baseline_us_per_query_warm": round(warm[1][0], 3),
                        "baseline_iters_mean_cold": round(float(cold[1][2].mean()), 2),
                        "baseline_iters_mean_warm": round(float(warm[1][2].mean()), 2),
                        "max_baseline_dist_diff_over_size": float(max(np.max(np.abs(cold[1][1] - d_cold) / L),
                                                                      np.max(np.abs(warm[1][1] - d_warm) / L))),
                    })
                print(json.dumps(rows[-1]), file=sys.stderr)

    def mean(state, key):
        return round(float(np.mean([r[key] for r in rows if r["state"] == state])), 3)

    result = {
        "benchmark": "narrowphase",
        "what": "µs per core_query (GJK / EPA on the cores), one thread, compiled loop; cold = zero guess and "
                "no hints, warm = previous step's normal and support hints, after a 1e-4 step",
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count()},
        "caps": {"gjk_max_iter": GJK_MAX_ITER, "epa_max_iter": EPA_MAX_ITER},
        "shapes": [{"name": n, "vertices": v, "aspect_ratio": ar} for n, v, ar in SHAPES],
        "separation_over_size": SEP,
        "overlap_over_size": OVERLAP,
        "compile": {"same_process_first_call_s": round(first_call_s, 3), "import_s": round(import_s, 3),
                    **_compile_times()},
        "timing": "CPU time of the timing thread (time.thread_time), best of --repeat interleaved passes",
        "summary_us_per_query": {f"{st}_{cw}": mean(st, f"us_per_query_{cw}") for st in STATES
                                 for cw in ("cold", "warm")},
        "rows": rows,
    }
    if args.baseline:
        result["baseline"] = {
            "module": str(args.baseline),
            "summary_us_per_query": {f"{st}_{cw}": mean(st, f"baseline_us_per_query_{cw}") for st in STATES
                                     for cw in ("cold", "warm")},
        }
    if args.packing:
        from narrowphase_packing import main as packing_main

        pargs = ["--sample", str(args.packing), "--steps", str(args.packing_steps), "--counts", "1000", "--kernel",
                 "--repeat", str(max(args.repeat, 20))]
        if args.baseline:
            pargs += ["--baseline", str(args.baseline)]
        result["packing"] = packing_main(pargs, quiet=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
