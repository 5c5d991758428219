"""Engine benchmark: a dense, confined, polydisperse packing stepped between fixed walls.

Spheres: size ratio 1.7, isotropic compaction to 400 kPa with μ = 0.1 (porosity ≈ 0.40), then the
paper's law (Table 3: Emod 450 MPa, Kn/Ks 3, μ 0.6, μr 0.38). Polyhedra (``shape="polyhedron"``): the
three Toyoura shapes of Group 1 in equal numbers, volume-equivalent sizes uniform over a ratio of 1.7,
random orientations, the same compaction, then Set 1's law (Table 5: Emod 300 MPa, Kn/Ks 2, μ 0.8). A
polyhedron run also times the sphere packing of the same N in the same process and reports the ratio.
Packings are built once per shape, N and seed and cached as NPZ. One JSON line per N is printed.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from pathlib import Path

import numba
import numpy as np

from grainlab.lab import packing
from grainlab.engine.law import ContactLaw
from grainlab.engine.measure import active_pairs, active_wall_contacts, box_volume, porosity
from grainlab.engine.simulation import Simulation
from grainlab.engine.state import polyhedra, spatial_order, spheres
from grainlab.engine.walls import box, box_corners

PAPER_LAW = ContactLaw(emod=450e6, kn_ks=3.0, mu=0.6, mu_r=0.38)
PREP_LAW = ContactLaw(emod=450e6, kn_ks=3.0, mu=0.1, mu_r=0.0)
POLY_LAW = ContactLaw(emod=300e6, kn_ks=2.0, mu=0.8, mu_r=0.0)  # Table 5, Set 1
POLY_PREP_LAW = ContactLaw(emod=300e6, kn_ks=2.0, mu=0.1, mu_r=0.0)
SIZES = (1000, 7500, 30000, 100000)
TILE_FROM = 200_000  # at and above this N (spheres) the packing is a mirror tiling of a smaller one
SHAPES = ("sphere", "polyhedron")


def _toyoura_table():
    from grainlab.shapes import toyoura
    from grainlab.shapes.table import ShapeTable

    return ShapeTable.of(toyoura.group(1))


def cache_dir() -> Path:
    return Path(os.environ.get("GRAINLAB_CACHE", Path.home() / ".cache" / "grainlab")) / "bench"


def bench_packing(n: int, seed: int = 1, r_min: float = 1e-3, p0: float = 400e3, shape: str = "sphere"):
    """(pos [n, 3], radius [n], lo [3], hi [3], extra) of the benchmark packing, built or read from the
    cache; ``extra`` holds the polyhedra's size, shape and quat (empty for spheres). ``radius`` is the
    sphere radius, or the polyhedron's volume-equivalent radius."""
    poly = shape == "polyhedron"
    path = cache_dir() / (f"packing-poly-n{n}-seed{seed}.npz" if poly else f"packing-n{n}-seed{seed}.npz")
    keys = ("shape", "quat") if poly else ()
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                out = z["pos"], z["radius"], z["lo"], z["hi"], {k: z[k] for k in keys}
            if out[0].shape == (n, 3) and out[1].shape == (n,):
                return out
        except (OSError, ValueError, KeyError, EOFError) as e:  # unreadable cache: rebuild it
            sys.stderr.write(f"grainlab: rebuilding unreadable cached packing {path}: {e}\n")
    if not poly and n >= TILE_FROM:
        out = tiled_packing(n, seed, r_min, p0)
        _save_packing(path, *out)
        return out
    rng = np.random.default_rng(seed)
    radius = packing.uniform_radii(n, r_min, 1.7, rng)
    grains = radius
    if poly:
        table = _toyoura_table()
        grains = packing.Grains(radius, rng.permutation(np.arange(n) % table.n).astype(np.int32), table)
    parts, lo, hi = packing.lattice_cloud(grains, rng=rng)
    sim = packing.compact(parts, lo, hi, POLY_PREP_LAW if poly else PREP_LAW, p0, unbalanced_tol=0.1,
                          stress_tol=0.02, progress=None, shapes=packing.table_of(grains))
    lo, hi = box_corners(sim.walls)
    extra = {"shape": parts.shape, "quat": parts.quat} if poly else {}
    _save_packing(path, parts.pos, parts.size, lo, hi, extra)
    return parts.pos.copy(), parts.size.copy(), lo, hi, extra


def _save_packing(path, pos, radius, lo, hi, extra) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, pos=pos, radius=radius, lo=lo, hi=hi, **extra)
    os.replace(tmp, path)


def tiled_packing(n: int, seed: int = 1, r_min: float = 1e-3, p0: float = 400e3, min_base: int = 4000):
    """The packing of n = m³·n0 spheres (m ≥ 2 tiles per axis, n0 ≥ ``min_base``) made of the n0-sphere benchmark
    packing and its mirror images: tile (i, j, k) is the packing reflected across the planes of every
    odd index. Across a seam each sphere faces its own mirror image, so the seam carries the contacts
    the wall carried (a sphere pressed by δ on the wall overlaps its image by 2δ, with the pair
    stiffness Emod·π·R/2 of Eq. 3: the same force). Building 1 000 000 spheres directly would take
    hours here; this takes the 8 000-sphere packing (≈ 15 s) and seconds more. Z-ordered."""
    m = max(2, round((n / 8000) ** (1.0 / 3.0)))
    n0, rest = divmod(n, m**3)
    if rest or n0 < min_base:
        raise ValueError(f"--n = {n}: a tiled benchmark packing needs N = m³·n0 with m = {m} and n0 ≥ {min_base} "
                         f"(for example 1000000 = 5³·8000)")
    pos0, r0, lo0, hi0, _ = bench_packing(n0, seed, r_min, p0)
    span = hi0 - lo0
    blocks = []
    for idx in np.ndindex(m, m, m):
        q = pos0 - lo0
        odd = np.array(idx) % 2 == 1
        q[:, odd] = span[odd] - q[:, odd]
        blocks.append(lo0 + np.array(idx) * span + q)
    pos = np.concatenate(blocks)
    radius = np.tile(r0, m**3)
    order = spatial_order(pos, 2.0 * float(radius.max()))
    return pos[order], radius[order], lo0, lo0 + m * span, {}


def bench_simulation(n: int, seed: int = 1, shape: str = "sphere") -> Simulation:
    pos, radius, lo, hi, extra = bench_packing(n, seed, shape=shape)
    if shape == "polyhedron":
        table = _toyoura_table()
        parts = polyhedra(pos, radius, extra["shape"], table, quat=extra["quat"])
        return Simulation(parts, box(lo, hi, mu=POLY_LAW.mu, mu_r=0.0), POLY_LAW, shapes=table)
    return Simulation(spheres(pos, radius), box(lo, hi, mu=PAPER_LAW.mu, mu_r=PAPER_LAW.mu_r), PAPER_LAW)


def current_rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_one(n: int, steps: int, seed: int = 1, shape: str = "sphere") -> dict:
    t0 = time.perf_counter()
    bench_packing(n, seed, shape=shape)  # build or load the cached packing before the memory baseline
    packing_s = time.perf_counter() - t0
    base_rss = current_rss_mb()
    t0 = time.perf_counter()
    sim = bench_simulation(n, seed, shape)
    setup_s = time.perf_counter() - t0
    sim.run(20)  # warm-up
    contacts = []
    rebuilds = sim.rebuilds
    seconds = 0.0
    chunk = max(steps // 10, 1)
    done = 0
    while done < steps:  # only sim.run is timed; contacts (sphere-sphere + sphere-wall) are counted between chunks
        k = min(chunk, steps - done)
        t0 = time.perf_counter()
        sim.run(k)
        seconds += time.perf_counter() - t0
        done += k
        contacts.append(int(active_pairs(sim).sum()) + int(active_wall_contacts(sim).sum()))
    c_mean = float(np.mean(contacts))
    return {
        "n": n,
        "shape": shape,
        "threads": numba.get_num_threads(),
        "steps": steps,
        "contacts_mean": c_mean,
        "seconds_per_step": seconds / steps,
        "particle_steps_per_s": n * steps / seconds,
        "contact_updates_per_s": c_mean * steps / seconds,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "rss_growth_bytes_per_sphere": (current_rss_mb() - base_rss) * 2**20 / n,
        "compile_s": None,  # set by main(): measured once per process, apart from run time
        "setup_s": setup_s,
        "packing_s": packing_s,  # building (first use) or reading the cached packing
        "engine_bytes_per_sphere": sim.nbytes() / n,
        "neighbour_pairs_per_sphere": sim.contacts.n_pairs / n,
        "rebuilds": sim.rebuilds - rebuilds,
        "porosity": porosity(sim.particles, box_volume(sim.walls)),
        "dt": sim.dt,
        "narrow_phase_failures": sim.narrow_failures,
    }


def compile_kernels(shape: str = "sphere") -> float:
    """Seconds to JIT-compile (or load from Numba's cache) every kernel of a step, on two bodies."""
    t0 = time.perf_counter()
    pos, r = [[0.0, 0.0, 3e-3], [0.0, 0.0, 6.5e-3]], [1e-3, 1e-3]
    if shape == "polyhedron":
        table = _toyoura_table()
        sim = Simulation(polyhedra(pos, r, [0, 1], table), box([-1e-2] * 3, [1e-2] * 3), POLY_LAW, shapes=table)
    else:
        sim = Simulation(spheres(pos, r), box([-1e-2] * 3, [1e-2] * 3), PAPER_LAW)
    sim.run(2)
    active_pairs(sim)
    return time.perf_counter() - t0


def main(sizes, steps: int, threads: int | None, seed: int, export: str | None = None,
         shape: str = "sphere") -> list[dict]:
    if shape not in SHAPES:
        raise ValueError(f"--shape = {shape!r}: must be one of {', '.join(SHAPES)}")
    if threads is not None:
        numba.set_num_threads(threads)
    compile_s = compile_kernels(shape)
    sphere_compile_s = compile_kernels() if shape == "polyhedron" else None
    out = []
    for n in sizes:
        if export:
            export_case(n, seed, Path(export) / f"n{n}", steps)
        res = run_one(n, steps, seed, shape)
        res["compile_s"] = compile_s
        if shape == "polyhedron":  # the sphere model at the same N, in the same run
            ref = run_one(n, steps, seed)
            res["sphere_seconds_per_step"] = ref["seconds_per_step"]
            res["sphere_porosity"] = ref["porosity"]
            res["sphere_compile_s"] = sphere_compile_s
            res["polyhedron_over_sphere"] = res["seconds_per_step"] / ref["seconds_per_step"]
            res["sphere_dt"] = ref["dt"]  # the same simulated time costs this many sphere seconds:
            res["polyhedron_over_sphere_per_simulated_s"] = res["polyhedron_over_sphere"] * ref["dt"] / res["dt"]
        print(json.dumps(res), flush=True)
        out.append(res)
    return out


def export_case(n: int, seed: int, folder: Path, steps: int) -> None:
    """Write the packing and the law for a peer code (benchmarks/peers/): packing.csv and case.json."""
    sim = bench_simulation(n, seed)  # not stepped: positions as stored; its dt is the case's (spheres)
    p, w = sim.particles, sim.walls
    lo, hi = (w.point[idx, [0, 1, 2]] for idx in w.box_index())
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / "packing.csv", np.column_stack([p.pos, p.radius]), delimiter=",", header="x,y,z,r",
               comments="", fmt="%.17g")
    case = {"box_lo": lo.tolist(), "box_hi": hi.tolist(), "emod": PAPER_LAW.emod, "kn_ks": PAPER_LAW.kn_ks,
            "mu": PAPER_LAW.mu, "mu_r": PAPER_LAW.mu_r, "density": 2650.0, "dt": sim.dt, "damping": 0.7,
            "steps": steps, "threads": numba.get_num_threads()}
    (folder / "case.json").write_text(json.dumps(case, indent=1))
