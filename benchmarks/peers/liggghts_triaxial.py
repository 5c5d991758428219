"""LIGGGHTS peer of a grainlab drained triaxial compression (benchmarks/peers/compare_triaxial.py).

Rebuilds a case written by compare_triaxial.py (packing.csv + case.json) in LIGGGHTS 3.8 and runs the
same test: the same packing, six frictionless walls (STL squares), the paper's law as far as LIGGGHTS
can express it, the same time step and strain rate, σ3 held by LIGGGHTS's wall servo. Writes the
history in grainlab's column names.

    python3 benchmarks/peers/liggghts_triaxial.py <case_dir> <history.csv> [<work_dir>] [--ranks N]

--ranks N (default 1) runs LIGGGHTS on N MPI ranks: ``mpirun -np N --oversubscribe --allow-run-as-root
liggghts -in in.triaxial`` (``--mpirun`` names another launcher). LIGGGHTS picks the processor grid
itself; the script reads it back from the log and stops if it does not hold N ranks (a serial build).

Mapping (README.md): hooke/stiffness with kn = Emod·π·R/2 (Eq. 3, equal radii), kt = kn/(Kn/Ks); wall
kn = Emod·π·R; Coulomb μ; rolling_friction epsd2 with the paper's μr (cap exact, stiffness not);
no local damping in LIGGGHTS: a viscous normal damping of ratio `liggghts_damping_ratio` (default 0.1)
instead. The servo (mesh module servo) moves a wall at vel_max·kp·(F_target − F)/F_target; kp is chosen
so that this equals grainlab's proportional rule gain·ΔF/(ΣKn·dt) with ΣKn of the wall at the start,
and the target force follows the face area every recorded row.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

COLUMNS = ("axial_strain", "volumetric_strain", "q_kPa", "p_kPa", "sigma1_kPa", "sigma2_kPa", "sigma3_kPa",
           "void_ratio", "porosity", "coordination", "mechanical_coordination", "fabric_A", "inertial_number",
           "unbalanced_force", "excess_pore_pressure_kPa")
NAMES = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi")
GRAINLAB = {"xlo": "x-", "xhi": "x+", "ylo": "y-", "yhi": "y+", "zlo": "z-", "zhi": "z+"}


def square(path, ax, plane, lo, hi, pad):
    """An STL square in the plane x[ax] = plane, covering the box face with a margin ``pad``."""
    u, v = [a for a in range(3) if a != ax]

    def pt(a, b):
        p = [0.0, 0.0, 0.0]
        p[ax], p[u], p[v] = plane, a, b
        return p

    a0, a1, b0, b1 = lo[u] - pad, hi[u] + pad, lo[v] - pad, hi[v] + pad
    normal = [0.0, 0.0, 0.0]
    normal[ax] = 1.0
    with open(path, "w") as f:
        f.write("solid wall\n")
        for tri in ((pt(a0, b0), pt(a1, b0), pt(a1, b1)), (pt(a0, b0), pt(a1, b1), pt(a0, b1))):
            f.write("facet normal %r %r %r\nouter loop\n" % tuple(normal))
            for q in tri:
                f.write("vertex %r %r %r\n" % tuple(q))
            f.write("endloop\nendfacet\n")
        f.write("endsolid wall\n")


def command(ranks, mpirun="mpirun"):
    """The command line that runs the input script on ``ranks`` MPI ranks (1: plain ``liggghts``)."""
    if ranks == 1:
        return ["liggghts", "-in", "in.triaxial"]
    return [mpirun, "-np", str(ranks), "--oversubscribe", "--allow-run-as-root", "liggghts", "-in", "in.triaxial"]


def fail(message):
    """One line on stderr and exit status 2 (a usage or set-up error, not a LIGGGHTS failure)."""
    print(f"liggghts_triaxial.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def main(case_dir, out_csv, work, ranks=1, mpirun="mpirun"):
    if ranks < 1:
        fail(f"--ranks must be at least 1, not {ranks}")
    if ranks > 1 and shutil.which(mpirun) is None:
        fail(f"--ranks {ranks} needs '{mpirun}' on the PATH (apt-get install -y openmpi-bin)")
    with open(os.path.join(case_dir, "case.json")) as f:
        c = json.load(f)
    with open(os.path.join(case_dir, "packing.csv")) as f:
        spheres = [tuple(map(float, ln.split(","))) for ln in f if ln.strip() and ln[0] not in "#x"]
    n, r = len(spheres), spheres[0][3]
    if any(s[3] != r for s in spheres):
        print("warning: radii differ; hooke/stiffness then departs from Eq. 3", file=sys.stderr)
    lo, hi = c["box_lo"], c["box_hi"]
    os.makedirs(work, exist_ok=True)
    span = max(h - l for l, h in zip(lo, hi))
    with open(os.path.join(work, "in.data"), "w") as f:
        f.write("grainlab case\n\n%d atoms\n2 atom types\n\n" % n)
        for k, a in enumerate("xyz"):
            f.write("%r %r %slo %shi\n" % (lo[k] - 0.6 * span, hi[k] + 0.6 * span, a, a))
        f.write("\nAtoms\n\n")
        for i, (x, y, z, rad) in enumerate(spheres):
            f.write("%d 1 %r %r %r %r %r\n" % (i + 1, 2.0 * rad, c["density"], x, y, z))
    for k, name in enumerate(NAMES):
        ax = k // 2
        square(os.path.join(work, name + ".stl"), ax, (lo if k % 2 == 0 else hi)[ax], lo, hi, 0.5 * span)

    kn, kw = c["emod"] * math.pi * r / 2.0, c["emod"] * math.pi * r
    kt, ktw = kn / c["kn_ks"], kw / c["kn_ks"]
    mass = c["density"] * 4.0 / 3.0 * math.pi * r ** 3
    zeta = float(c.get("liggghts_damping_ratio", 0.1))
    gamma, gamma_w = 2.0 * zeta * math.sqrt(kn / (0.5 * mass)), 2.0 * zeta * math.sqrt(kw / mass)
    dt, rate, sigma3 = c["dt"], c["strain_rate"], c["sigma3"]
    h0 = hi[2] - lo[2]
    vz = 0.5 * rate * h0
    per_row = int(round(c["record_every"] / (rate * dt)))
    rows = int(math.ceil(c["axial_strain"] / (rate * dt * per_row) - 1e-9))
    vmax = c["servo_vmax"]
    area = {"xlo": (hi[1] - lo[1]) * h0, "ylo": (hi[0] - lo[0]) * h0}
    area["xhi"], area["yhi"] = area["xlo"], area["ylo"]
    axis = {"xlo": "1 0 0", "xhi": "-1 0 0", "ylo": "0 1 0", "yhi": "0 -1 0"}  # inward normals
    com = {"xlo": (lo[0], 0, 0), "xhi": (hi[0], 0, 0), "ylo": (0, lo[1], 0), "yhi": (0, hi[1], 0)}
    servo = []
    for name in ("xlo", "xhi", "ylo", "yhi"):
        target = sigma3 * area[name]
        stiff = c["wall_stiffness"][GRAINLAB[name]]
        kp = c["servo_gain"] * target / (stiff * dt * vmax)  # v = vmax·kp·ΔF/F_target = gain·ΔF/(ΣKn·dt)
        servo.append(f"fix {name} all mesh/surface/stress/servo file {name}.stl type 2 com {com[name][0]!r} "
                     f"{com[name][1]!r} {com[name][2]!r} ctrlPV force axis {axis[name]} target_val {target!r} "
                     f"vel_max {vmax!r} kp {kp!r}")
    servo = "\n".join(servo)
    script = f"""atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
read_data in.data
neighbor {0.1 * r!r} bin
neigh_modify delay 0
fix m1 all property/global kn peratomtypepair 2 {kn!r} {kw!r} {kw!r} {kw!r}
fix m2 all property/global kt peratomtypepair 2 {kt!r} {ktw!r} {ktw!r} {ktw!r}
fix m3 all property/global gamman peratomtypepair 2 {gamma!r} {gamma_w!r} {gamma_w!r} {gamma_w!r}
fix m4 all property/global gammat peratomtypepair 2 0 0 0 0
fix m5 all property/global coefficientFriction peratomtypepair 2 {c['mu']!r} 0 0 0
fix m6 all property/global coefficientRollingFriction peratomtypepair 2 {c['mu_r']!r} 0 0 0
pair_style gran model hooke/stiffness tangential history rolling_friction epsd2
pair_coeff * *
timestep {dt!r}
{servo}
fix zlo all mesh/surface/stress file zlo.stl type 2
fix zhi all mesh/surface/stress file zhi.stl type 2
fix mzlo all move/mesh mesh zlo linear 0 0 {vz!r}
fix mzhi all move/mesh mesh zhi linear 0 0 {-vz!r}
fix walls all wall/gran model hooke/stiffness tangential history rolling_friction epsd2 mesh n_meshes 6 meshes xlo xhi ylo yhi zlo zhi
fix integr all nve/sphere
compute z all contact/atom
compute zsum all reduce sum c_z
variable lx equal f_xhi[7]-f_xlo[7]
variable ly equal f_yhi[8]-f_ylo[8]
variable lz equal {h0!r}-2*{vz!r}*{dt!r}*step
variable fx equal {sigma3!r}*v_ly*v_lz
variable fy equal {sigma3!r}*v_lx*v_lz
thermo_style custom step f_xlo[1] f_xhi[1] f_ylo[2] f_yhi[2] f_zlo[3] f_zhi[3] v_lx v_ly v_lz c_zsum
thermo_modify format float %.17g norm no
thermo {per_row}
run 0
label loop
variable i loop {rows}
run {per_row} pre no post no
fix_modify xlo servo/target_val ${{fx}}
fix_modify xhi servo/target_val ${{fx}}
fix_modify ylo servo/target_val ${{fy}}
fix_modify yhi servo/target_val ${{fy}}
next i
jump SELF loop
"""
    with open(os.path.join(work, "in.triaxial"), "w") as f:
        f.write(script)
    env = dict(os.environ, OMP_NUM_THREADS="1")  # one thread per rank
    t0 = time.perf_counter()
    run = subprocess.run(command(ranks, mpirun), cwd=work, capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - t0
    with open(os.path.join(work, "log.txt"), "w") as f:
        f.write(run.stdout + run.stderr)
    if run.returncode != 0:
        sys.exit(f"LIGGGHTS failed (see {work}/log.txt):\n{run.stdout[-2000:]}{run.stderr[-2000:]}")
    # "  2 by 1 by 1 MPI processor grid" (read_data) and "Loop time of T on N procs ..." (every run)
    grid = re.search(r"^\s*(\d+) by (\d+) by (\d+) MPI processor grid", run.stdout, re.M)
    grid = [int(g) for g in grid.groups()] if grid else None
    if grid is None or grid[0] * grid[1] * grid[2] != ranks:
        sys.exit(f"LIGGGHTS ran on a processor grid {grid}, not on {ranks} ranks: a serial (non-MPI) build? "
                 f"(see {work}/log.txt)")
    loops = [(float(t), int(p)) for t, p in re.findall(r"^Loop time of (\S+) on (\d+) procs", run.stdout, re.M)]
    # atoms per rank after `run 0` ("Nlocal:    150 ave 151 max 149 min")
    nlocal = re.search(r"^Nlocal:\s+(\S+) ave (\S+) max (\S+) min", run.stdout, re.M)
    seen, data = set(), []
    for ln in run.stdout.splitlines():
        p = ln.split()
        if len(p) == 11 and p[0].isdigit():
            if p[0] not in seen:
                seen.add(p[0])
                data.append([float(x) for x in p])
    ext0 = [hi[k] - lo[k] for k in range(3)]
    v0 = ext0[0] * ext0[1] * ext0[2]
    solid = sum(4.0 / 3.0 * math.pi * s[3] ** 3 for s in spheres)
    out = []
    for step, fxl, fxh, fyl, fyh, fzl, fzh, lx, ly, lz, zsum in data:
        if step == 0:  # forces are not yet computed at step 0: grainlab's row 0 comes from the first evaluation
            continue
        sx, sy, sz = 0.5 * (abs(fxl) + abs(fxh)) / (ly * lz), 0.5 * (abs(fyl) + abs(fyh)) / (lx * lz), \
            0.5 * (abs(fzl) + abs(fzh)) / (lx * ly)
        v = lx * ly * lz
        nb = 1.0 - solid / v
        pr = sorted((sx, sy, sz), reverse=True)
        p = (sx + sy + sz) / 3.0
        out.append([(ext0[2] - lz) / ext0[2], (v0 - v) / v0, (sz - 0.5 * (sx + sy)) / 1e3, p / 1e3, pr[0] / 1e3,
                    pr[1] / 1e3, pr[2] / 1e3, nb / (1.0 - nb), nb, float("nan"), float("nan"), float("nan"),
                    rate * 2.0 * r * math.sqrt(c["density"] / p), float("nan"), float("nan")])
    with open(out_csv, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(COLUMNS)
        for row in out:
            w.writerow(["" if x != x else repr(x) for x in row])
    steps = int(data[-1][0]) if data else 0
    loop_seconds = sum(t for t, _ in loops)
    info = {"code": "liggghts", "steps": steps, "seconds": seconds, "seconds_per_step": seconds / max(steps, 1),
            "loop_seconds": loop_seconds, "loop_seconds_per_step": loop_seconds / max(steps, 1),
            "threads": 1, "ranks": ranks, "processor_grid": grid, "rows": len(out), "n": n}
    if nlocal:
        ave, most = float(nlocal[1]), float(nlocal[2])
        info["atoms_per_rank"] = {"ave": ave, "max": most, "min": float(nlocal[3])}
        # LIGGGHTS cuts the padded domain into equal slabs, so only 1 or 2 slabs per axis split the packing evenly
        if ranks > 1 and most > 1.25 * ave:
            print(f"warning: the {'x'.join(map(str, grid))} processor grid gives one rank {most:g} atoms, "
                  f"{most / ave:.2g} times the mean (2, 4 or 8 ranks split this box evenly)", file=sys.stderr)
    with open(out_csv + ".json", "w") as f:
        json.dump(info, f)
    print(json.dumps(info), flush=True)
    return info


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case_dir", help="packing.csv and case.json (written by compare_triaxial.py)")
    ap.add_argument("history", help="the history CSV to write (the timing goes to the same name plus .json)")
    ap.add_argument("work_dir", nargs="?", default=None,
                    help="where the LIGGGHTS input and log go (default: liggghts/ beside HISTORY)")
    ap.add_argument("--ranks", type=int, default=1, help="MPI ranks (default 1: no mpirun)")
    ap.add_argument("--mpirun", default="mpirun", help="MPI launcher for --ranks > 1 (default mpirun)")
    a = ap.parse_args()
    main(a.case_dir, a.history, a.work_dir or os.path.dirname(os.path.abspath(a.history)) + "/liggghts",
         a.ranks, a.mpirun)
