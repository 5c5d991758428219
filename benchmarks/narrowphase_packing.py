"""Cost of the warm narrow phase on a real packing: core_query on the touching pairs of a polyhedral sample.

The sample (``--sample``, a grainlab sample file, or ``bench:N`` for the N-grain packing of ``grainlab bench
--shape polyhedron``) is loaded and run for ``--steps`` DEM steps; then the
pairs that the next step's ``interaction.polyhedron_forces`` would query (gap lower bound not positive,
bounding spheres overlapping) are taken with their cached normals and support hints — exactly the queries of
that step — and timed in a compiled single-thread loop, per class:

* ``penetrating``: the cores overlap (d_s < 0: the common case with the paper's relative rounding 1e-4);
* ``separated``: the cores are apart (the rounded bodies may still touch).

Each class is timed with ``core_query_cached`` from the pairs' cached facets (``from_cached_facet``: the
queries its fast path answered), and ``without_facet`` with ``core_query`` on the same queries (the warm path
alone), with the largest difference of their depths and normals.

``--baseline PATH`` times another version of the narrow phase (a single file, e.g. the old gjk.py) on the same
queries in the same process, and compares the answers. ``--counts N`` re-runs up to N queries per class in
a child process with Numba's JIT disabled, the module's functions wrapped by counters: support calls (two
per support of D) and climbs that moved, GJK and EPA runs, EPA face planes, buffers allocated (np.empty),
certified-path attempts. ``--kernel`` also times interaction.polyhedron_forces itself on the packing's
state, and the whole DEM step, with the current narrow phase and (given ``--baseline``) with a copy of
grainlab.engine.interaction built on the baseline. Timings are CPU time of the timing thread (the shared cores'
other loads do not count), best of ``--repeat``, the variants interleaved. Output: JSON to ``--out`` (or
stdout).

Numba's cache does not follow imports: grainlab.engine.interaction's cached kernels keep the narrow phase they
were compiled with, and loading them makes that old code answer even direct calls of core_query in the
same process (same symbol names). So this refuses to run while those cache entries are older than
the narrow phase (delete them: src/grainlab/engine/__pycache__/interaction.polyhedron_*).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _module(path):
    """The module of a gjk.py file: grainlab's own by its name (never loaded twice under another name, which
    would mix entries into its Numba cache), any other copy under a stable private name."""
    import grainlab.engine.narrowphase as own

    if Path(path).resolve() == Path(own.__file__).resolve():
        return own
    name = f"_gjk_{Path(path).stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"  # stable: Numba's cache
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _loop(core_query, cached=None):
    """A compiled loop of core_query over the queries; with ``cached`` (a core_query_cached), that one from
    each pair's cached facet (hint columns 2–9)."""
    from numba import njit

    if cached is not None:
        @njit(cache=False)
        def query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, h, tol):
            facet = (h[2], h[3], h[4], h[5], h[6], h[7], h[8], h[9])
            return cached(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, h[0], h[1], facet,
                          tol)
    else:
        @njit(cache=False)
        def query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, h, tol):
            return core_query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, h[0], h[1], tol)

    @njit(cache=False)
    def run(verts, vstart, nstart, nbr, pos, quat, size, shape, qi, qj, g, hint, tol, out):
        for k in range(qi.shape[0]):
            i = qi[k]
            j = qj[k]
            r = query(verts, vstart, nstart, nbr, pos, quat, i, size[i], shape[i], j, size[j], shape[j],
                      g[k, 0], g[k, 1], g[k, 2], hint[k], tol * min(size[i], size[j]))
            out[k, 0] = r[0]
            out[k, 1] = r[1]
            out[k, 2] = r[2]
            out[k, 3] = r[3]
            out[k, 4] = r[4]
            out[k, 5] = r[5]
            out[k, 6] = r[6]
            out[k, 7] = r[7]
            out[k, 8] = r[8]
            out[k, 9] = r[9]
            out[k, 10] = r[10]
            out[k, 11] = r[11]
            out[k, 12] = r[12]
            out[k, 13] = r[13]
        return 0

    return run


def _check_cache():
    import grainlab.engine.interaction as inter
    import grainlab.engine.narrowphase as gjk

    src = max(f.stat().st_mtime for f in Path(gjk.__file__).parent.glob("*.py"))
    cache = Path(inter.__file__).parent / "__pycache__"
    stale = [str(f) for pat in ("interaction.polyhedron_*.nb*", "timeloop.*.nb*") for f in cache.glob(pat)
             if f.stat().st_mtime < src]
    if stale:
        raise SystemExit("stale Numba cache (compiled before the last change of gjk.py; the old narrow phase "
                         "would run): delete " + " ".join(stale))


def _simulation(sample):
    """A fresh simulation of ``sample``: a grainlab sample file, or ``bench:N`` for the N-grain polyhedral
    packing of ``grainlab bench --shape polyhedron`` (built and cached on first use)."""
    if str(sample).startswith("bench:"):
        from grainlab.studies.bench import bench_simulation

        return bench_simulation(int(str(sample)[6:]), shape="polyhedron")
    from grainlab import experiments
    from grainlab.io import results
    from grainlab.lab import preparation

    arrays, meta = results.load_sample(sample)
    return preparation.sample_simulation(arrays, experiments.law_of(meta["config"]))


def packing_queries(sample, steps):
    """The queries of the next DEM step of ``sample`` after ``steps`` steps: a dict of arrays."""
    _check_cache()
    sim = _simulation(sample)
    sim.run(steps)
    return queries_of(sim)


def queries_of(sim):
    """The queries the next step of ``sim`` makes: the rows that the skip tests of polyhedron_forces
    (conservative advancement, then bounding spheres) let through, with their warm-start caches."""
    from grainlab.engine.simulation import NARROW_TOL

    p, c, sh = sim.particles, sim.contacts, sim.shapes
    pi, pj = c.pi.astype(np.int64), c.pj.astype(np.int64)
    dv = p.vel[pj] - p.vel[pi]
    wi = np.linalg.norm(p.omega[pi], axis=1)
    wj = np.linalg.norm(p.omega[pj], axis=1)
    motion = (np.linalg.norm(dv, axis=1) + wi * p.radius[pi] + wj * p.radius[pj]) * sim.dt
    gap = np.where(c.gap > 0.0, c.gap - motion, c.gap)
    d = np.linalg.norm(p.pos[pj] - p.pos[pi], axis=1)
    q = (gap <= 0.0) & (d < p.radius[pi] + p.radius[pj])
    return dict(verts=sh.verts, vstart=sh.vstart, nstart=sh.nstart, nbr=sh.nbr, pos=p.pos.copy(),
                quat=p.quat.copy(), size=p.size.copy(), shape=p.shape.astype(np.int64), qi=pi[q], qj=pj[q],
                g=c.nrm[q].copy(), hint=c.hint[q].astype(np.int64), tol=NARROW_TOL, rounding=sh.rounding,
                n_pairs=int(c.n_pairs))


def _args(Q, sel=None):
    s = slice(None) if sel is None else sel
    return (Q["verts"], Q["vstart"], Q["nstart"], Q["nbr"], Q["pos"], Q["quat"], Q["size"], Q["shape"],
            Q["qi"][s], Q["qj"][s], Q["g"][s], Q["hint"][s], Q["tol"])


def _loops(modules, Q, without_facet=False):
    """The compiled query loop of each module: from the cached facets where the module and the hints have them
    (and, with ``without_facet``, the first module's again without them, appended)."""
    runs = [_loop(m.core_query, getattr(m, "core_query_cached", None) if Q["hint"].shape[1] >= 10 else None)
            for m in modules]
    return runs + ([_loop(modules[0].core_query)] if without_facet else [])


def time_modules(runs, Q, repeat, sel):
    """µs per query of each compiled loop (:func:`_loops`) on the queries ``sel`` (best of ``repeat``
    interleaved passes, CPU time of this thread), and the answers [m, 14]."""
    m = len(Q["qi"][sel])
    args = _args(Q, sel)
    outs = [np.empty((m, 14)) for _ in runs]
    for run, out in zip(runs, outs):
        run(*args, out)
    best = [np.inf] * len(runs)
    for _ in range(repeat):
        for k, run in enumerate(runs):
            t0 = time.thread_time()
            run(*args, outs[k])
            best[k] = min(best[k], time.thread_time() - t0)
    return [b / max(m, 1) * 1e6 for b in best], outs


# -- the pair kernel and the step, before / after ----------------------------------------------------------------

def _interaction_with(gjk_path, tmp):
    """A copy of grainlab.engine.interaction whose kernels call the gjk module at ``gjk_path``."""
    import grainlab.engine.interaction as inter

    base = _module(gjk_path)
    src = Path(inter.__file__).read_text()
    src = src.replace("from .law import", "from grainlab.engine.law import")
    src = src.replace("from grainlab.engine.narrowphase import core_query, support",
                      f"from {base.__name__} import core_query, support")
    path = Path(tmp) / f"_interaction_{base.__name__}.py"
    path.write_text(src)
    return _module(str(path))


def pair_kernel_call(mod, sim, gap=None, walls=True):
    """One call of ``mod.polyhedron_forces`` on ``sim``'s state, on copies of everything it writes (so that
    every call does the same next step): (CPU seconds of this thread, the overlaps it wrote). ``gap``: the
    gap bounds to start from instead of the store's; ``walls=False``: no wall rows."""
    from grainlab.engine.simulation import NARROW_TOL

    p, c, law, sh, w = sim.particles, sim.contacts, sim.law, sim.shapes, sim.walls
    nrm, hint, fs = c.nrm.copy(), c.hint.copy(), c.fs.copy()
    g = (c.gap if gap is None else gap).copy()
    ws = c.wall_start if walls else np.zeros_like(c.wall_start)
    f, tj, cc, ov, cn = c.f.copy(), c.tj.copy(), c.c.copy(), c.ov.copy(), c.cn.copy()
    wfs, whint = c.wfs.copy(), c.whint.copy()
    force, torque = p.force.copy(), p.torque.copy()
    t0 = time.thread_time()
    mod.polyhedron_forces(p.pos, p.vel, p.omega, p.quat, p.radius, p.size, p.shape, p.mass, sim.gravity, sh.verts,
                          sh.vstart, sh.nstart, sh.nbr, sh.rounding, c.pj, c.row_start, fs, c.mom.copy(), f, tj, cc,
                          nrm, hint, g, ov, cn, ws, c.ww, wfs, c.wmom.copy(), c.wf.copy(), c.wc.copy(), c.wkn.copy(),
                          whint, c.wov.copy(), w.point, w.normal, w.vel, w.mu, law.emod, law.kn_ks, law.mu, sim.dt,
                          sim.max_overlap, NARROW_TOL, force, torque)
    return time.thread_time() - t0, ov


def kernel_times(sample, steps, repeat, baseline=None, tmp="/tmp"):
    """ms per call of interaction.polyhedron_forces (pairs and walls) on the packing's state (the warm-start caches and
    the shear history restored before each call, so that every call does the same next step), one thread,
    and ms per DEM step over 20 steps (all kernels; each variant from the same start); with ``baseline``,
    also the same with grainlab.engine.interaction built on that gjk.py."""
    import numba

    import grainlab.engine.simulation as simulation
    from grainlab.engine import interaction

    numba.set_num_threads(1)
    sim = _simulation(sample)
    sim.run(steps)
    c = sim.contacts
    mods = {"current": interaction}
    if baseline:
        mods["baseline"] = _interaction_with(baseline, tmp)

    def call(mod):
        return pair_kernel_call(mod, sim)

    for mod in mods.values():
        call(mod)
    best = {k: np.inf for k in mods}
    ovs = {}
    for _ in range(repeat):
        for k, mod in mods.items():
            t, ovs[k] = call(mod)
            best[k] = min(best[k], t)
    res = {f"{k}_pair_kernel_ms": round(v * 1e3, 3) for k, v in best.items()}
    res["rows"] = int(c.n_pairs)
    res["touching"] = int((c.ov > 0).sum())
    if baseline:
        res["max_overlap_diff_m"] = float(np.max(np.abs(ovs["current"] - ovs["baseline"])))
    own = simulation.interaction
    for k, mod in mods.items():
        simulation.interaction = mod
        try:
            s2 = _simulation(sample)
            s2.run(steps)
            t0 = time.thread_time()
            s2.run(20)
            res[f"{k}_step_ms"] = round((time.thread_time() - t0) / 20 * 1e3, 3)
        finally:
            simulation.interaction = own
    return res


# -- counts (child process, JIT disabled) --------------------------------------------------------------------

COUNTED = ("support", "_gjk", "_epa", "_face_plane", "_contact_face", "_certified_facet", "_landmark")
# in the package, EPA's face planes are its module's _plane (the certified path's are not counted)
RENAMED = {"_face_plane": ("epa", "_plane")}


def _places(gjk, n):
    """(module, global name) of each place the function counted as ``n`` is looked up: the module itself (one
    file), or every module of the package that imports it."""
    mods = [gjk] + [m for k, m in sorted(sys.modules.items()) if k.startswith(gjk.__name__ + ".")]
    if len(mods) == 1:
        return [(gjk, n)] if hasattr(gjk, n) else []
    if n in RENAMED:
        sub, name = RENAMED[n]
        return [(m, name) for m in mods if m.__name__.endswith("." + sub)]
    return [(m, n) for m in mods if m is not gjk and hasattr(m, n)]


def _counted(gjk, names):
    """Wrap module functions by counters (JIT disabled: they are plain Python and look each other up by
    module global)."""
    counts = {n: 0 for n in names}
    counts["climbs_moved"] = 0
    counts["np_empty"] = 0
    for n in names:
        f = getattr(*_places(gjk, n)[0])
        if n == "support":
            def wrap(*a, _f=f):
                counts["support"] += 1
                verts, nstart, nbr, v0, v1, dx, dy, dz, hint = a
                v = hint if (v0 <= hint < v1) else v0
                r = _f(*a)
                counts["climbs_moved"] += r != v
                return r
        else:
            def wrap(*a, _f=f, _n=n):
                counts[_n] += 1
                return _f(*a)
        for m, name in _places(gjk, n):
            setattr(m, name, wrap)

    class _NP:
        def __getattr__(self, k):
            return getattr(np, k)

        @staticmethod
        def empty(*a, **k):
            counts["np_empty"] += 1
            return np.empty(*a, **k)

    for m, _ in _places(gjk, "np"):
        m.np = _NP()
    return counts


def _child(path, qfile, sel_n, out_file):
    os.environ["NUMBA_DISABLE_JIT"] = "1"
    gjk = _module(path)
    names = [n for n in COUNTED if _places(gjk, n)]
    Q = dict(np.load(qfile, allow_pickle=False))
    res = {}
    orig = {(m, name): getattr(m, name) for n in names + ["np"] for m, name in _places(gjk, n)}
    for cls in ("penetrating", "separated"):
        sel = np.nonzero(Q["cls_" + cls])[0][:sel_n]
        for (m, name), f in orig.items():
            setattr(m, name, f)
        counts = _counted(gjk, names)
        iters = []
        for k in sel:
            i, j = int(Q["qi"][k]), int(Q["qj"][k])
            r = gjk.core_query(Q["verts"], Q["vstart"], Q["nstart"], Q["nbr"], Q["pos"], Q["quat"], i,
                               float(Q["size"][i]), int(Q["shape"][i]), j, float(Q["size"][j]), int(Q["shape"][j]),
                               float(Q["g"][k, 0]), float(Q["g"][k, 1]), float(Q["g"][k, 2]), int(Q["hint"][k, 0]),
                               int(Q["hint"][k, 1]), float(Q["tol"]) * min(Q["size"][i], Q["size"][j]))
            iters.append(r[13])
        m = max(len(sel), 1)
        res[cls] = {"queries": int(len(sel)), **{f"{k}_per_query": round(v / m, 3) for k, v in counts.items()},
                    "iters_mean": round(float(np.mean(iters)), 3) if iters else None}
    Path(out_file).write_text(json.dumps(res))


def counts_of(path, Q, cls, n, tmp):
    qfile = Path(tmp) / "queries.npz"
    np.savez(qfile, **{k: v for k, v in Q.items() if isinstance(v, np.ndarray)}, tol=Q["tol"],
             **{"cls_" + k: v for k, v in cls.items()})
    out = Path(tmp) / "counts.json"
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import narrowphase_packing as m; "
            f"m._child({str(path)!r}, {str(qfile)!r}, {n}, {str(out)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, NUMBA_DISABLE_JIT="1"))
    return json.loads(out.read_text())


def main(argv=None, quiet=False):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", default="/tmp/poly1000.npz")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--baseline", default=None,
                    help="path of another (single-file) narrow phase to time on the same queries")
    ap.add_argument("--counts", type=int, default=0, help="queries per class for the counted (no-JIT) run")
    ap.add_argument("--kernel", action="store_true",
                    help="also time interaction.polyhedron_forces and the DEM step (and the baseline's)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    import tempfile

    import grainlab.engine.narrowphase as gjk

    Q = packing_queries(args.sample, args.steps)
    m = len(Q["qi"])
    L = np.minimum(Q["size"][Q["qi"]], Q["size"][Q["qj"]])
    _, (out,) = time_modules(_loops([gjk], Q), Q, 1, slice(None))
    dist = out[:, 1]
    rs = (Q["size"][Q["qi"]] * Q["rounding"][Q["shape"][Q["qi"]]]
          + Q["size"][Q["qj"]] * Q["rounding"][Q["shape"][Q["qj"]]])
    cls = {"penetrating": dist < 0.0, "separated": dist >= 0.0}
    res = {"benchmark": "narrowphase_packing", "sample": str(args.sample), "steps": args.steps, "queries": m,
           "pairs": Q["n_pairs"], "touching": int((rs - dist > 0).sum()),
           "core_depth_over_size_median": float(np.median(-dist[cls["penetrating"]] / L[cls["penetrating"]])),
           "timing": "CPU time of the timing thread, best of --repeat interleaved passes, one thread",
           "classes": {}}
    if args.baseline:
        res["baseline"] = str(args.baseline)
    mods = [gjk] + ([_module(args.baseline)] if args.baseline else [])
    runs = _loops(mods, Q, without_facet=True)
    for name, mask in cls.items():
        sel = np.nonzero(mask)[0]
        us, outs = time_modules(runs, Q, args.repeat, sel)
        o, on = outs[0], outs[-1]
        row = {"queries": int(len(sel)), "us_per_query": round(us[0], 3),
               "iters_mean": round(float(o[:, 13].mean()), 3) if len(sel) else None,
               "from_cached_facet": int((o[:, 13] == 1).sum()), "failures": int((o[:, 0] < 0).sum()),
               "without_facet_us_per_query": round(us[-1], 3),
               "without_facet_iters_mean": round(float(on[:, 13].mean()), 3) if len(sel) else None}
        if len(sel):
            row["without_facet_max_dist_diff_over_size"] = float(np.max(np.abs(o[:, 1] - on[:, 1]) / L[sel]))
            cosang = np.clip(np.einsum("ij,ij->i", o[:, 2:5], on[:, 2:5]), -1, 1)
            row["without_facet_max_normal_angle_diff_rad"] = float(np.max(np.arccos(cosang)))
        if args.baseline and len(sel):
            ob = outs[1]
            row["baseline_us_per_query"] = round(us[1], 3)
            row["baseline_iters_mean"] = round(float(ob[:, 13].mean()), 3)
            row["baseline_failures"] = int((ob[:, 0] < 0).sum())
            row["speedup"] = round(us[1] / us[0], 2)
            row["max_dist_diff_over_size"] = float(np.max(np.abs(o[:, 1] - ob[:, 1]) / L[sel]))
            cosang = np.clip(np.einsum("ij,ij->i", o[:, 2:5], ob[:, 2:5]), -1, 1)
            row["max_normal_angle_diff_rad"] = float(np.max(np.arccos(cosang)))
        res["classes"][name] = row
    if args.kernel:
        with tempfile.TemporaryDirectory() as tmp:
            res["pair_kernel_and_step"] = kernel_times(args.sample, args.steps, args.repeat, args.baseline, tmp)
    if args.counts:
        with tempfile.TemporaryDirectory() as tmp:
            res["counts"] = counts_of(gjk.__file__, Q, cls, args.counts, tmp)
            if args.baseline:
                res["baseline_counts"] = counts_of(args.baseline, Q, cls, args.counts, tmp)
    txt = json.dumps(res, indent=1)
    if args.out:
        Path(args.out).write_text(txt + "\n")
    if not quiet:
        print(txt)
    return res


if __name__ == "__main__":
    main()
