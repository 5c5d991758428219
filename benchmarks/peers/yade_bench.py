"""YADE peer benchmark for grainlab.

Rebuilds a grainlab benchmark case (packing.csv + case.json) in YADE with the
closest available contact law, runs warm-up steps, then times `steps` steps.

Run inside YADE (YADE's Python is the system python3, not a venv):
    yade -j<threads> -n -x benchmarks/peers/yade_bench.py <case_dir> [<out.json>]
or let the script launch YADE itself with the thread count from case.json:
    /usr/bin/python3 benchmarks/peers/yade_bench.py <case_dir> [<out.json>]

Arguments may also come from the environment (YADE_BENCH_CASE, YADE_BENCH_OUT).
Optional: YADE_BENCH_WARMUP (steps, default 200), YADE_BENCH_VERLET (Verlet
distance as a fraction of the mean radius, default 0.05), YADE_BIN (default yade).

Prints exactly one JSON line on stdout and writes it to <out.json>
(default <case_dir>/yade_result.json). See README.md for the parameter mapping.
"""
import json
import math
import os
import resource
import sys
import time

T_START = time.perf_counter()


def _args():
    """(case_dir, out_path) from argv or environment."""
    argv = [a for a in sys.argv[1:] if a]
    case = argv[0] if argv else os.environ.get("YADE_BENCH_CASE")
    if not case:
        sys.exit("usage: yade -jN -n -x yade_bench.py <case_dir> [<out.json>]")
    out = argv[1] if len(argv) > 1 else os.environ.get("YADE_BENCH_OUT")
    return os.path.abspath(case), os.path.abspath(out or os.path.join(case, "yade_result.json"))


def _launch():
    """Plain-python entry: run this script under YADE with -j<case threads>.

    YADE prints a banner on stdout; only the JSON result line is passed to our
    stdout, everything else goes to stderr.
    """
    import subprocess
    case, out = _args()
    with open(os.path.join(case, "case.json")) as f:
        threads = int(json.load(f).get("threads", 1))
    exe = os.environ.get("YADE_BIN", "yade")
    cmd = [exe, "-j%d" % threads, "-n", "-x", os.path.abspath(__file__), case, out]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    for ln in proc.stdout:
        is_result = ln.startswith('{"code": "yade"')
        (sys.stdout if is_result else sys.stderr).write(ln)
    sys.exit(proc.wait())


def main():
    import yade
    from yade import O, utils
    from yade.wrapper import (
        Bo1_Box_Aabb, Bo1_Sphere_Aabb, CohFrictMat, ForceResetter,
        Ig2_Box_Sphere_ScGeom6D, Ig2_Sphere_Sphere_ScGeom6D,
        InsertionSortCollider, InteractionLoop, Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
        Law2_ScGeom6D_CohFrictPhys_CohesionMoment, NewtonIntegrator,
    )

    case_dir, out_path = _args()
    with open(os.path.join(case_dir, "case.json")) as f:
        c = json.load(f)
    with open(os.path.join(case_dir, "packing.csv")) as f:
        next(f)  # header x,y,z,r
        spheres = [tuple(map(float, ln.split(","))) for ln in f if ln.strip()]
    warmup = int(os.environ.get("YADE_BENCH_WARMUP", "200"))
    verlet_frac = float(os.environ.get("YADE_BENCH_VERLET", "0.05"))

    emod, kn_ks, mu, mu_r = c["emod"], c["kn_ks"], c["mu"], c["mu_r"]
    lo, hi = c["box_lo"], c["box_hi"]
    r_mean = sum(s[3] for s in spheres) / len(spheres)
    r_max = max(s[3] for s in spheres)

    # Materials chosen so that YADE's own Ip2 formulas are exact for equal-radius
    # sphere pairs and sphere-wall normal/shear stiffness (used for contacts that
    # appear after the one-off override below):
    #   Ip2: kn = 2*Ea*Ra*Eb*Rb/(Ea*Ra+Eb*Rb), ks = kn*poisson,
    #        kr = Ra*Rb*ks*alphaKr (harmonic mean of alphas), maxRollPl = min(etaRoll_i*R_i)
    e_sph = emod * math.pi / 2.0
    common = dict(poisson=1.0 / kn_ks, frictionAngle=math.atan(mu), momentRotationLaw=True,
                  alphaKtw=0.0, etaTwist=-1.0, isCohesive=False,
                  normalCohesion=0.0, shearCohesion=0.0)
    sph_mat = O.materials.append(CohFrictMat(young=e_sph, density=c["density"], alphaKr=0.25,
                                             etaRoll=mu_r / 2.0, label="grain", **common))
    wall_mat = O.materials.append(CohFrictMat(young=1e6 * e_sph, density=c["density"], alphaKr=1e6,
                                              etaRoll=1e6, label="wall", **common))

    # Spheres (ids 0..n-1).
    n = len(spheres)
    O.bodies.append([utils.sphere((x, y, z), r, material=sph_mat) for x, y, z, r in spheres])

    # Six fixed walls. utils.wall has no ScGeom6D functor in YADE 2023.02 (no rolling
    # resistance possible), so each wall is a fixed box whose inner face is the plane.
    half = [0.5 * (h - l) for l, h in zip(lo, hi)]
    mid = [0.5 * (h + l) for l, h in zip(lo, hi)]
    t = r_max  # half-thickness of the wall boxes
    for ax in range(3):
        for side, plane in ((-1, lo[ax]), (1, hi[ax])):
            center, ext = list(mid), list(half)
            center[ax] = plane + side * t
            ext[ax] = t
            O.bodies.append(utils.box(center, ext, fixed=True, material=wall_mat, mask=3))
    # Wall boxes touch along edges: mask 3 + avoidSelfInteractionMask=2 keeps
    # wall-wall pairs out of the collider; spheres (mask 1) still see walls.

    verlet = verlet_frac * r_mean
    law = Law2_ScGeom6D_CohFrictPhys_CohesionMoment(
        always_use_moment_law=True,  # moments on non-cohesive contacts too
        useIncrementalForm=True)     # incremental bending spring, needed for the rolling cap
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()], verletDist=verlet,
                              avoidSelfInteractionMask=2),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Box_Sphere_ScGeom6D()],
            [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys()],
            [law]),
        NewtonIntegrator(damping=c["damping"], gravity=(0, 0, 0)),
    ]
    O.dt = c["dt"]

    radius = [s[3] for s in spheres]

    def exact(i):
        """grainlab's (kn, ks, kr, maxRollPl) for interaction i (walls: R = inf)."""
        r1 = radius[i.id1] if i.id1 < n else None
        r2 = radius[i.id2] if i.id2 < n else None
        if r1 is None or r2 is None:  # sphere-wall
            r = r1 if r1 is not None else r2
            kn, rm = emod * math.pi * r, r
        else:
            kn = emod * math.pi * min(r1, r2) ** 2 / (r1 + r2)
            rm = r1 * r2 / (r1 + r2)
        ks = kn / kn_ks
        return kn, ks, ks * rm * rm, mu_r * rm

    def override():
        """Set grainlab's exact values on all current contacts (Python loop, untimed)."""
        for i in O.interactions:
            if i.isReal:
                i.phys.kn, i.phys.ks, i.phys.kr, i.phys.maxRollPl = exact(i)
                i.phys.ktw = 0.0

    # The first step creates the contacts; override them, warm up, and override
    # again so that only contacts born inside the timed region keep YADE's values.
    O.step()
    override()
    setup_s = time.perf_counter() - T_START

    t0 = time.perf_counter()
    if warmup > 0:  # O.run(0) would not return
        O.run(warmup, True)
    override()
    warmup_s = time.perf_counter() - t0

    # Timed region.
    steps = int(c["steps"])
    c0 = O.interactions.countReal()
    t0 = time.perf_counter()
    O.run(steps, True)
    seconds = time.perf_counter() - t0
    c1 = O.interactions.countReal()
    contacts_mean = 0.5 * (c0 + c1)

    # Diagnostics (untimed): contacts carrying compression, and contacts created
    # after the override (those use YADE's own, approximate, Ip2 values).
    n_real = n_pos = n_exact = 0
    for i in O.interactions:
        if not i.isReal:
            continue
        n_real += 1
        n_pos += i.phys.normalForce.norm() > 0
        n_exact += abs(i.phys.kn / exact(i)[0] - 1.0) < 1e-9

    threads = int(O.numThreads)
    if threads != int(c.get("threads", threads)):
        print("warning: running %d threads, case.json asks %s (use yade -j)" % (threads, c["threads"]),
              file=sys.stderr)
    res = dict(
        code="yade",
        yade_version=str(yade.config.version),
        n=n,
        threads=threads,
        steps=steps,
        contacts_mean=contacts_mean,
        seconds_per_step=seconds / steps,
        particle_steps_per_s=n * steps / seconds,
        contact_updates_per_s=contacts_mean * steps / seconds,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        setup_s=setup_s,
        # extra diagnostics
        warmup_steps=warmup,
        warmup_s=warmup_s,
        dt=O.dt,
        verlet_dist=verlet,
        collider_runs=int(O.engines[1].numAction),
        contacts_start=c0,
        contacts_end=c1,
        interactions_total_end=len(O.interactions),  # real + potential (Verlet) pairs
        contacts_compressive_end=int(n_pos),
        contacts_exact_law_frac=(n_exact / n_real) if n_real else 1.0,
    )
    line = json.dumps(res)
    with open(out_path, "w") as f:
        f.write(line + "\n")
    print(line, flush=True)


if "yade" in sys.modules:
    main()
elif __name__ == "__main__":
    _launch()
