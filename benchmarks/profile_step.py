"""Where a step's time goes: per kernel, parallel regions, bytes moved, and this machine's limits.

    python benchmarks/profile_step.py [--n 7500] [--threads 1,2] [--shape sphere|polyhedron] [--out FILE.json]

On the benchmark packing of ``grainlab bench`` (built and cached on first use) it steps the simulation
and times, inside the real sequence of a step, the interaction kernel, the wall totals, the integrator
and the rest (walls moving), each called from Python, and the whole step in the compiled loop, as the best of ``--rounds`` rounds of ``--steps`` steps (this
2-vCPU VM's speed drifts by up to 2× over minutes: the best round is the figure that repeats; the
median is reported beside it). It also measures:

- the fixed cost of one parallel region (an empty ``prange`` over the threads);
- the compulsory bytes of a step: every array a kernel reads or writes counted once per access
  (what a step must move at least) and the memory bandwidth of this machine (a parallel triad on
  256 MB, and on a 4 MB working set that stays in cache), hence a memory-bound floor for the step;
- the neighbour-list rebuild: its cost and its frequency in a drained triaxial test at I = 1e-4;
- the measurements done at a recorded row of the triaxial loop and the loop's own Python per step.

Output: one JSON object (stdout, or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from grainlab.studies import bench
from grainlab.engine import interaction
from grainlab.engine.simulation import NARROW_TOL
from grainlab.engine.integrator import advance, advance_rigid

FLOPS_PER_PAIR = 256  # floating-point operations of one row of interaction._sphere_block, counted by hand
DIV_SQRT_PER_PAIR = 8  # of which divisions and square roots (4 + 4; 2 more when a row slips)


@njit(parallel=True, cache=True)
def _empty_region(x):
    for t in prange(x.shape[0]):
        x[t] += 1.0


@njit(parallel=True, cache=True)
def _triad(a, b, c, s):
    for k in prange(a.shape[0]):
        a[k] = b[k] + s * c[k]


def bandwidth_gb_s(n_doubles: int, reps: int) -> float:
    a, b, c = np.zeros(n_doubles), np.ones(n_doubles), np.ones(n_doubles)
    _triad(a, b, c, 0.5)
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        _triad(a, b, c, 0.5)
        best = min(best, time.perf_counter() - t0)
    return 3 * 8 * n_doubles / best / 1e9


def region_cost_us() -> float:
    x = np.zeros(numba.get_num_threads())
    _empty_region(x)
    best = math.inf
    for _ in range(20):
        t0 = time.perf_counter()
        for _ in range(200):
            _empty_region(x)
        best = min(best, (time.perf_counter() - t0) / 200)
    return best * 1e6


def step_bytes(sim) -> dict:
    """Compulsory bytes of one step, per kernel: arrays read + arrays written, each counted once."""
    p, c, w = sim.particles, sim.contacts, sim.walls
    nb = lambda *arrs: int(sum(a.nbytes for a in arrs))  # noqa: E731
    if sim.rigid:
        inter = (nb(p.pos, p.vel, p.omega, p.quat, p.radius, p.size, p.shape, p.mass, c.pj, c.row_start, c.fs,
                    c.nrm, c.hint, c.gap, c.wfs, c.whint, c.ww, c.wall_start)
                 + nb(c.fs, c.f, c.tj, c.c, c.nrm, c.hint, c.gap, c.ov, c.cn, c.wfs, c.wf, c.wc, c.wkn, c.whint,
                      c.wov, p.force, p.torque) + nb(sim.shapes.verts, sim.shapes.nbr))
        integ = nb(p.force, p.torque, c.back_start, c.back, c.f, c.tj, p.pos, p.vel, p.angmom, p.quat, p.mass,
                   p.inertia, p.mass_scale, sim._ref_pos) + nb(p.pos, p.vel, p.omega, p.angmom, p.quat, p.force,
                                                                    p.torque)
    else:
        inter = (nb(p.pos, p.vel, p.omega, p.radius, p.mass, c.pi, c.pj, c.row_start, c.fs, c.mom, c.wp, c.ww,
                    c.wall_start, c.wfs, c.wmom)
                 + nb(c.fs, c.mom, c.f, c.tj, c.wfs, c.wmom, c.wf, c.wc, c.wkn, p.force, p.torque))
        integ = (nb(p.force, p.torque, c.back_start, c.back, c.f, c.tj, p.pos, p.vel, p.omega, p.mass, p.inertia,
                    p.mass_scale, sim._ref_pos) + nb(p.pos, p.vel, p.omega, p.force, p.torque))
    walls = nb(c.ww, c.wf, c.wkn) + nb(w.force, w.stiffness)
    return {"interaction": inter, "wall_totals": walls, "integrator": integ, "total": inter + walls + integ}


def kernel_times(sim, steps: int, rounds: int) -> dict:
    """µs per step of each part of the step, best and median of ``rounds`` rounds, in the real sequence."""
    p, w, c = sim.particles, sim.walls, sim.contacts
    pc = time.perf_counter
    parts = ("interaction", "wall_totals", "integrator", "rest", "step")
    rows = []
    for _ in range(rounds):
        tt = dict.fromkeys(parts, 0.0)
        for _ in range(steps):
            t0 = pc()
            if sim.rigid:
                sh = sim.shapes
                interaction.polyhedron_forces(
                    p.pos, p.vel, p.omega, p.quat, p.radius, p.size, p.shape, p.mass, sim.gravity, sh.verts, sh.vstart,
                    sh.nstart, sh.nbr, sh.rounding, c.pj, c.row_start, c.fs, c.mom, c.f, c.tj, c.c, c.nrm, c.hint, c.gap,
                    c.ov, c.cn, c.wall_start, c.ww, c.wfs, c.wmom, c.wf, c.wc, c.wkn, c.whint, c.wov, w.point, w.normal,
                    w.vel, w.mu, sim.law.emod, sim.law.kn_ks, sim.law.mu, sim.dt, sim.max_overlap, NARROW_TOL, p.force,
                    p.torque)
            else:
                interaction.sphere_forces(
                    p.pos, p.vel, p.omega, p.radius, p.mass, sim.gravity, c.pi, c.pj, c.row_start, c.fs, c.mom, c.f,
                    c.tj, c.wall_start, c.wp, c.ww, c.wfs, c.wmom, c.wf, c.wc, c.wkn, w.point, w.normal, w.vel, w.mu,
                    w.mu_r, sim.law.emod, sim.law.kn_ks, sim.law.mu, sim.law.mu_r, sim.dt, sim.max_overlap, p.force,
                    p.torque, sim._scratch)
            t1 = pc()
            interaction.wall_totals(c.ww, c.wf, c.wkn, w.force, w.stiffness)
            t2 = pc()
            lim = 0.25 * sim.skin**2
            if sim.rigid:
                moved, _ = advance_rigid(p.pos, p.vel, p.omega, p.angmom, p.quat, p.force, p.torque, p.mass,
                                         p.inertia, p.mass_scale, c.back_start, c.back, c.f, c.tj, sim.damping, sim.dt,
                                         sim._ref_pos, lim)
            else:
                moved, _ = advance(p.pos, p.vel, p.omega, p.force, p.torque, p.mass, p.inertia, p.mass_scale,
                                   c.back_start, c.back, c.f, c.tj, sim.damping, sim.dt, sim._ref_pos, lim)
            t3 = pc()
            w.advance(sim.dt)
            sim.step_count += 1
            sim.time += sim.dt
            t4 = pc()
            if moved:  # keep the lists valid (outside the timed parts)
                sim.rebuild()
            for k, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                tt[k] += v
        t0 = pc()
        sim.advance(steps)  # the same work in the compiled loop, for the whole-step figure
        tt["step"] = pc() - t0
        rows.append({k: v / steps * 1e6 for k, v in tt.items()})
    out = {}
    for k in parts:
        vals = [r[k] for r in rows]
        out[k] = {"best_us": round(min(vals), 2), "median_us": round(statistics.median(vals), 2)}
    best = rows[int(np.argmin([r["step"] for r in rows]))]
    # what the compiled loop saves over calling the kernels one by one from Python (their dispatch)
    out["dispatch_saved_us"] = round(best["interaction"] + best["wall_totals"] + best["integrator"] + best["rest"]
                                     - best["step"], 2)
    return out


def rebuild_profile(sim, repeat: int = 5) -> dict:
    """Cost of one neighbour-list rebuild (lists, history carry, reverse rows, walls) in ms."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        sim.contacts.rebuild(sim.particles.pos, sim.particles.radius, sim.skin, sim.walls.point, sim.walls.normal)
        best = min(best, time.perf_counter() - t0)
    return {"rebuild_ms": round(best * 1e3, 3)}


def triaxial_profile(n: int, steps: int) -> dict:
    """A drained compression at I = 1e-4 on the benchmark packing: rebuilds per step, the cost of a
    recorded row, and the loop's cost per step against that of the plain compiled loop (no drive, no
    rows, no checks) measured right after on the same sample."""
    from grainlab.lab.triaxial import Triaxial

    sim = bench.bench_simulation(n)
    sim.run(20)
    tx = Triaxial(sim, "drained-compression", sigma3=400e3, inertial_number=1e-4)
    r0, s0 = sim.rebuilds, sim.step_count
    t0 = time.perf_counter()
    tx.run(1e-9 + steps * tx.strain_rate * sim.dt)  # about `steps` steps
    loop_s = time.perf_counter() - t0
    done = sim.step_count - s0
    t0 = time.perf_counter()
    for _ in range(50):
        tx.record()
    record_ms = (time.perf_counter() - t0) / 50 * 1e3
    tx.history.rows = tx.history.rows[:-50]
    t0 = time.perf_counter()
    sim.advance(done)
    plain_s = time.perf_counter() - t0
    steps_per_row = tx.record_every / (tx.strain_rate * sim.dt)
    return {"steps": done, "rebuilds": sim.rebuilds - r0, "wall_rebuilds_pending": bool(sim._needs_wall_rebuild),
            "loop_ms_per_step": round(loop_s / max(done, 1) * 1e3, 4), "record_ms": round(record_ms, 3),
            "steps_per_recorded_row": round(steps_per_row), "record_share": record_ms / 1e3 / steps_per_row
            / max(loop_s / max(done, 1), 1e-12), "plain_loop_ms_per_step": round(plain_s / max(done, 1) * 1e3, 4)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=7500)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--shape", default="sphere", choices=bench.SHAPES)
    ap.add_argument("--steps", type=int, default=50, help="steps per timed round")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--triaxial-steps", type=int, default=4000)
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    res = {"n": a.n, "shape": a.shape, "numba": numba.__version__, "threading_layer": None, "by_threads": {}}
    sim = bench.bench_simulation(a.n, shape=a.shape)
    sim.run(20)
    c = sim.contacts
    touching = int((c.ov > 0).sum()) if sim.rigid else int(
        (np.linalg.norm(sim.particles.pos[c.pj] - sim.particles.pos[c.pi], axis=1)
         < sim.particles.radius[c.pi] + sim.particles.radius[c.pj]).sum())
    res.update(pair_rows=int(c.n_pairs), touching_pairs=touching, wall_rows=int(c.wp.shape[0]),
               parallel_regions_per_step=2, serial_passes_per_step=1, bytes_per_step=step_bytes(sim))
    res["bandwidth_gb_s"] = {"dram_256MB": round(bandwidth_gb_s(32 * 2**20 // 3, 5), 1),
                             "cache_4MB": round(bandwidth_gb_s(2**19 // 3, 50), 1)}
    for t in (int(x) for x in a.threads.split(",")):
        numba.set_num_threads(t)
        times = kernel_times(sim, a.steps, a.rounds)
        res["by_threads"][t] = {"kernels": times, "parallel_region_us": round(region_cost_us(), 2)}
    res["threading_layer"] = numba.threading_layer()
    res["rebuild"] = rebuild_profile(sim)
    if not sim.rigid:
        step_s = res["by_threads"][max(res["by_threads"])]["kernels"]["step"]["best_us"] / 1e6
        res["floors"] = {
            "memory_bound_us_at_cache_bw": round(res["bytes_per_step"]["total"] / (res["bandwidth_gb_s"]["cache_4MB"]
                                                                                  * 1e3), 1),
            "flops_per_pair_row": FLOPS_PER_PAIR, "div_sqrt_per_pair_row": DIV_SQRT_PER_PAIR,
            "achieved_gflop_s_in_interaction": round(res["pair_rows"] * FLOPS_PER_PAIR / (
                res["by_threads"][max(res["by_threads"])]["kernels"]["interaction"]["best_us"] * 1e3), 2),
            "step_s": step_s}
        res["triaxial"] = triaxial_profile(a.n, a.triaxial_steps)
    text = json.dumps(res, indent=1)
    if a.out:
        Path(a.out).write_text(text + "\n")
    print(text)
    return res


if __name__ == "__main__":
    sys.exit(main() and 0)
