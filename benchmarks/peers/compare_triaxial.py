"""The same drained triaxial compression in grainlab and its peers (YADE and LIGGGHTS, where installed),
on one packing exported by grainlab: six frictionless walls, the paper's law (Table 3), σ3 = 400 kPa,
the same strain rate and time step, no contact history at the start in any code.

    python benchmarks/peers/compare_triaxial.py --out DIR [--n 1000] [--inertial-number 1e-4]
                                                [--axial-strain 0.02] [--sample FILE] [--threads 2]
                                                [--liggghts-ranks N[,M...]] [--skip-yade]

Writes DIR/case/ (packing.csv, case.json), DIR/history-<code>.csv in grainlab's columns,
DIR/comparison.png (q–εa and εv–εa) and DIR/comparison.json, and prints the largest differences:
max |Δq| over the peer's peak q, and max |Δεv| (strain), up to the axial strain target.

grainlab runs on --threads numba threads, YADE on as many OpenMP threads, LIGGGHTS on --liggghts-ranks
MPI ranks (default: --threads). A comma list (``--liggghts-ranks 1,2``) runs LIGGGHTS once per rank
count, as the codes ``liggghts-np1``, ``liggghts-np2``; ``liggghts`` then is the run whose rank count
equals --threads (in the differences, and history-liggghts.csv), and ``liggghts_ranks`` in
comparison.json compares each rank count's history with the first one's.
The packing is monodisperse: YADE's contact stiffness then equals Eq. 3 exactly (README.md).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from grainlab.experiments import config
from grainlab import experiments
from grainlab.io import formats, packing, results
from grainlab.lab import preparation
from grainlab.lab.triaxial import COLUMNS, Triaxial
from grainlab.engine.walls import box_corners

HERE = Path(__file__).resolve().parent


def make_case(sample, folder: Path, inertial_number: float, axial_strain: float, record_every: float):
    """The grainlab test and the case files the peers read."""
    arrays, _ = results.load_sample(sample)
    law = experiments.law_of(config.resolve())
    sim = preparation.sample_simulation(arrays, law)  # frictionless walls
    sim.dt = 0.9 * sim.dt  # fixed for every code: 0.72 of the critical estimate at the start
    sim.evaluate_forces()  # the wall stresses of the packing, at rest and without contact history
    tx = Triaxial(sim, "drained-compression", 400e3, inertial_number=inertial_number, record_every=record_every)
    folder.mkdir(parents=True, exist_ok=True)
    w = sim.walls
    lo, hi = (c.tolist() for c in box_corners(w))
    formats.write(folder / "packing.csv", "table", packing.Packing(sim.particles.pos, sim.particles.radius))
    density = float(sim.particles.mass[0] / sim.particles.volume()[0])
    case = {"box_lo": lo, "box_hi": hi, "emod": law.emod, "kn_ks": law.kn_ks, "mu": law.mu, "mu_r": law.mu_r,
            "density": density, "dt": sim.dt, "damping": sim.damping, "strain_rate": tx.strain_rate, "sigma3": 400e3,
            "axial_strain": axial_strain, "record_every": record_every, "servo_gain": 0.5, "servo_integral": 0.01,
            "servo_vmax": tx.servo.vmax, "n": sim.particles.n,
            "wall_stiffness": {name: float(w.stiffness[w.index(name)]) for name in w.names}}
    (folder / "case.json").write_text(json.dumps(case, indent=1) + "\n")
    return tx, case


def run_grainlab(tx, case, out: Path) -> dict:
    t0 = time.perf_counter()
    steps0 = tx.sim.step_count
    tx.run(case["axial_strain"])
    seconds = time.perf_counter() - t0
    results.write_csv(out, COLUMNS, tx.history.rows)
    steps = tx.sim.step_count - steps0
    return {"code": "grainlab", "steps": steps, "seconds": seconds, "seconds_per_step": seconds / steps}


def run_yade(case_dir: Path, out: Path, threads: int) -> dict | None:
    if shutil.which("yade") is None:
        print("YADE not installed (apt-get install -y yade): skipped", file=sys.stderr)
        return None
    r = subprocess.run(["yade", f"-j{threads}", "-n", "-x", str(HERE / "yade_triaxial.py"), str(case_dir), str(out)],
                       capture_output=True, text=True)
    if r.returncode != 0 or not out.exists():
        raise RuntimeError(f"YADE failed:\n{r.stderr[-3000:]}")
    return json.loads(Path(str(out) + ".json").read_text())


def run_liggghts(case_dir: Path, out: Path, ranks: int = 1, work: Path | None = None) -> dict | None:
    if shutil.which("liggghts") is None:
        print("LIGGGHTS not installed (apt-get install -y liggghts): skipped", file=sys.stderr)
        return None
    r = subprocess.run([sys.executable, str(HERE / "liggghts_triaxial.py"), str(case_dir), str(out),
                        str(work or out.parent / "liggghts"), "--ranks", str(ranks)], capture_output=True, text=True)
    if r.returncode != 0 or not out.exists():
        raise RuntimeError(f"LIGGGHTS failed:\n{r.stderr[-3000:]}")
    return json.loads(Path(str(out) + ".json").read_text())


def rank_counts(text: str) -> list[int]:
    """``--liggghts-ranks``: one rank count or a comma list (``1,2``), each at least 1, no repeats."""
    try:
        ranks = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a rank count or a comma list of them: {text!r}") from None
    if any(n < 1 for n in ranks) or len(set(ranks)) != len(ranks):
        raise argparse.ArgumentTypeError(f"rank counts must be at least 1 and not repeat: {text!r}")
    return ranks


def read(path: Path) -> dict:
    rows = results.read_csv_rows(path, "history")
    return {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in ("axial_strain", "q_kPa",
                                                                                   "volumetric_strain")}


def compare(histories: dict, limit: float, reference: str = "grainlab") -> dict:
    ref = histories[reference]
    out = {}
    for code, h in histories.items():
        if code == reference:
            continue
        # the strains both codes recorded (LIGGGHTS has no row 0: its walls report forces from the first step)
        keep = (ref["axial_strain"] <= limit + 1e-12) & (ref["axial_strain"] >= np.min(h["axial_strain"]))
        order = np.argsort(h["axial_strain"])
        q = np.interp(ref["axial_strain"][keep], h["axial_strain"][order], h["q_kPa"][order])
        ev = np.interp(ref["axial_strain"][keep], h["axial_strain"][order], h["volumetric_strain"][order])
        out[code] = {"max_dq_over_peak_q": float(np.max(np.abs(ref["q_kPa"][keep] - q)) / float(np.max(np.abs(q)))),
                     "max_dev": float(np.max(np.abs(ref["volumetric_strain"][keep] - ev))),
                     "peak_q_kPa": float(np.max(q)),
                     ("grainlab" if reference == "grainlab" else "reference") + "_peak_q_kPa":
                         float(np.max(ref["q_kPa"][keep]))}
    return out


def plot(histories: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for code, h in histories.items():
        a.plot(100 * h["axial_strain"], h["q_kPa"], label=code)
        b.plot(100 * h["axial_strain"], 100 * h["volumetric_strain"], label=code)
    a.set(xlabel="axial strain εa (%)", ylabel="q (kPa)")
    b.set(xlabel="axial strain εa (%)", ylabel="volumetric strain εv (%, contraction > 0)")
    a.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--porosity", type=float, default=0.40)
    ap.add_argument("--porosity-tol", type=float, default=0.01,
                    help="monodisperse packings jump between porosities as the friction changes")
    ap.add_argument("--inertial-number", type=float, default=1e-4)
    ap.add_argument("--axial-strain", type=float, default=0.02)
    ap.add_argument("--record-every", type=float, default=5e-4)
    ap.add_argument("--sample", default=None, help="a monodisperse sample file (default: prepared here)")
    ap.add_argument("--threads", type=int, default=2, help="grainlab's numba threads and YADE's -j")
    ap.add_argument("--liggghts-ranks", type=rank_counts, default=None,
                    help="LIGGGHTS MPI ranks, or a comma list such as 1,2 for one run each (default: --threads)")
    ap.add_argument("--skip-yade", action="store_true", help="do not run YADE even where it is installed")
    ap.add_argument("--grainlab-threads", type=rank_counts, default=None,
                    help="also time grainlab on these thread counts (comma list), each from the same start: "
                         "timing entries grainlab-tN; the history compared is the --threads run's")
    args = ap.parse_args(argv)
    ranks = args.liggghts_ranks or [args.threads]
    if args.liggghts_ranks is None and args.threads > 1 and shutil.which("mpirun") is None:
        print(f"mpirun not found: LIGGGHTS runs on 1 rank, not {args.threads} (apt-get install -y openmpi-bin)",
              file=sys.stderr)
        ranks = [1]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sample = args.sample
    if sample is None:
        sample = out / "sample.npz"
        if not sample.exists():
            cfg = config.resolve(overrides={"n": args.n, "psd": "uniform-1", "porosity": args.porosity, "p0": 400e3,
                                            "porosity_tol": args.porosity_tol})
            experiments.save_prepared(cfg, sample)
    import numba

    timing = []
    for t in [k for k in (args.grainlab_threads or []) if k != args.threads]:
        numba.set_num_threads(t)
        tx, case = make_case(sample, out / "case", args.inertial_number, args.axial_strain, args.record_every)
        timing.append(dict(run_grainlab(tx, case, out / f"history-grainlab-t{t}.csv"), code=f"grainlab-t{t}",
                           threads=t))
    numba.set_num_threads(args.threads)
    tx, case = make_case(sample, out / "case", args.inertial_number, args.axial_strain, args.record_every)
    timing.insert(0, dict(run_grainlab(tx, case, out / "history-grainlab.csv"), threads=args.threads))
    yade = None if args.skip_yade else run_yade(out / "case", out / "history-yade.csv", args.threads)
    histories = {"grainlab": read(out / "history-grainlab.csv")}
    if yade is not None:
        timing.append(yade)
        histories["yade"] = read(out / "history-yade.csv")
    alias = None  # with several rank counts: the liggghts-npN that `liggghts` stands for (N = --threads)
    for n in ranks:
        code = "liggghts" if len(ranks) == 1 else f"liggghts-np{n}"
        liggghts = run_liggghts(out / "case", out / f"history-{code}.csv", n, out / code)
        if liggghts is None:
            break
        liggghts["code"] = code
        timing.append(liggghts)
        histories[code] = read(out / f"history-{code}.csv")
        if len(ranks) > 1 and n == args.threads:
            alias = code
            shutil.copyfile(out / f"history-{code}.csv", out / "history-liggghts.csv")
    if len(ranks) > 1 and args.threads not in ranks:
        print(f"--liggghts-ranks {','.join(map(str, ranks))} has no {args.threads} (--threads): no 'liggghts' entry",
              file=sys.stderr)
    report = {"case": case, "timing": timing, "differences": compare(histories, args.axial_strain)}
    if alias is not None:
        report["differences"]["liggghts"] = dict(report["differences"][alias], same_as=alias)
    runs = {code: h for code, h in histories.items() if code.startswith("liggghts-np")}
    if len(runs) > 1:  # each rank count against the first one
        first = f"liggghts-np{ranks[0]}"
        report["liggghts_ranks"] = {"reference": first, **compare(runs, args.axial_strain, first)}
    plot(histories, out / "comparison.png")
    (out / "comparison.json").write_text(json.dumps(report, indent=1) + "\n")
    for code, d in report["differences"].items():
        if "same_as" in d:
            continue
        print(f"{code}: max |Δq| = {100 * d['max_dq_over_peak_q']:.2f} % of its peak q, "
              f"max |Δεv| = {100 * d['max_dev']:.4f} % (up to εa = {100 * args.axial_strain:g} %)")
    for code, d in report.get("liggghts_ranks", {}).items():
        if code != "reference":
            print(f"{code} against {report['liggghts_ranks']['reference']}: max |Δq| = "
                  f"{100 * d['max_dq_over_peak_q']:.3g} % of its peak q, max |Δεv| = {100 * d['max_dev']:.3g} %")
    for t in timing:
        where = f" on {t['ranks']} rank{'s' * (t['ranks'] > 1)}" if "ranks" in t else ""
        print(f"{t['code']}: {t['steps']} steps, {1e3 * t['seconds_per_step']:.3f} ms/step{where}")
    return report


if __name__ == "__main__":
    main()
