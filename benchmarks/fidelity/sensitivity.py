"""Issue 9: the sphere model's sensitivity to grading, preparation, readings of the paper and numerics.

Each case is one ``grainlab triaxial`` command (the options below, after the common ones); its result
folder goes to ``--runs`` (default ``runs/fidelity``) and a digest to ``benchmarks/results/fidelity/``.

    python benchmarks/fidelity/sensitivity.py --list
    python benchmarks/fidelity/sensitivity.py --run base-toyoura [more cases] [--threads 1]
    python benchmarks/fidelity/sensitivity.py --table         # docs/fidelity.md's table from the digests

Cases run independently (two at a time on two cores: ``--list | xargs -n1 -P2 ... --run``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shlex
import subprocess
import sys
import time
from pathlib import Path

from grainlab.lab.triaxial import COLUMNS, History, friction_angle, shear_strain

HERE = Path(__file__).resolve().parent
DIGESTS = HERE.parent / "results" / "fidelity"

DRAINED = ["--preset", "paper-spheres", "--n", "2000", "--porosity", "0.400", "--p0", "400e3",
           "--path", "drained-compression", "--axial-strain", "0.20"]
UNDRAINED = ["--preset", "paper-spheres", "--n", "2000", "--porosity", "0.459", "--p0", "400e3",
             "--path", "undrained-compression", "--axial-strain", "0.15"]
FIG8 = ["--preset", "paper-spheres", "--porosity", "0.400", "--p0", "400e3", "--path", "drained-compression",
        "--axial-strain", "0.20"]
FIG20 = ["--preset", "paper-spheres", "--porosity", "0.459", "--p0", "400e3", "--path", "undrained-compression",
         "--axial-strain", "0.15"]

CASES = {  # name: (what changes, base, extra options)
    "base-uniform": ("grading uniform-1.7 (grainlab 0.1's)", DRAINED, ["--psd", "uniform-1.7"]),
    "base-toyoura": ("reference: Toyoura grading, isotropic compaction, n_b target", DRAINED, []),
    "no-rolling": ("μr = 0 (Section 3.1)", DRAINED, ["--mu-r", "0"]),
    "deposition": ("preparation by gravity deposition (method 2)", DRAINED, ["--method", "deposition"]),
    "local-porosity": ("target read as n_c (Eq. 15) = 0.400", DRAINED, ["--porosity-measure", "local"]),
    "walls-compaction": ("compaction by the walls moving in", DRAINED, ["--compaction", "walls"]),
    "u-walls-compaction": ("undrained, compaction by the walls", UNDRAINED, ["--compaction", "walls"]),
    "damping-0": ("no local damping (PFC's default)", DRAINED, ["--damping", "0"]),
    "inertial-1e-5": ("I = 1e-5 (to 5 %)", DRAINED, ["--inertial-number", "1e-5", "--axial-strain", "0.05"]),
    "safety-0.4": ("time-step safety 0.4", DRAINED, ["--timestep-safety", "0.4"]),
    "wall-friction": ("walls with the contact law's μ, μr", DRAINED, ["--wall-friction", "contact"]),
    "u-base-uniform": ("undrained, grading uniform-1.7", UNDRAINED, ["--psd", "uniform-1.7"]),
    "u-base-toyoura": ("undrained reference: Toyoura grading", UNDRAINED, []),
    "u-deposition": ("undrained, deposition", UNDRAINED, ["--method", "deposition"]),
    "u-local-porosity": ("undrained, target read as n_c = 0.459", UNDRAINED, ["--porosity-measure", "local"]),
    "fig8-7530": ("Fig. 8 case at N = 7 530 (e0 0.667), grainlab 0.2 defaults", FIG8, []),
    "fig20-7530": ("Fig. 20 case at N = 7 530 (e0 0.849), grainlab 0.2 defaults", FIG20, []),
    "fig20-7530-walls": ("Fig. 20 case at N = 7 530, compaction by the walls", FIG20, ["--compaction", "walls"]),
}


def command(name: str, runs: Path, threads: int) -> list[str]:
    _, base, extra = CASES[name]
    return ["grainlab", "triaxial", *base, *extra, "--threads", str(threads), "--out", str(runs / name),
            "--overwrite"]


def digest(name: str, runs: Path, what: str | None = None, cmd: str | None = None) -> dict:
    """What the table reads from a finished case: inputs, initial state, peak and end."""
    out = runs / name
    if cmd is None:
        cmd = shlex.join(["grainlab", "triaxial", *CASES[name][1], *CASES[name][2], "--out", f"runs/{name}"])
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "history.csv") as f:
        rows = [{k: float(v) if v else math.nan for k, v in r.items()} for r in csv.DictReader(f)]
    history = History([tuple(r.get(c, math.nan) for c in COLUMNS) for r in rows])
    if "friction_angle_deg" not in rows[0]:  # a run of grainlab 0.1: the state columns from its stresses and strains
        history = History([])
        for r in rows:
            eps_q = shear_strain(r["axial_strain"], r["volumetric_strain"])
            prev = history.rows[-1] if history.rows else None
            d_q = abs(eps_q - shear_strain(prev[0], prev[1])) if prev else 0.0
            r.update(stress_ratio=r["q_kPa"] / r["p_kPa"], friction_angle_deg=friction_angle(r["sigma1_kPa"], r["sigma3_kPa"]),
                     dilatancy=-(r["volumetric_strain"] - prev[1]) / d_q if d_q > 0 else math.nan)
            history.rows.append(tuple(r[c] for c in COLUMNS))
    cfg, init, end = summary["inputs"], summary["initial"], rows[-1]
    peak = history.peaks()
    undrained = cfg["path"].startswith("undrained")
    d = {"case": name, "what": what or CASES[name][0], "status": summary["status"], "command": cmd,
         "grainlab": summary["grainlab"],
         "n": cfg["n"], "method": cfg["method"],
         "n_b0": init["porosity"], "n_c0": init.get("local_porosity"), "e0": init["void_ratio"],
         "z0": init["coordination"], "zm0": init.get("mechanical_coordination"), "a0": init["fabric_A"],
         "psd": Path(cfg.get("psd") or f"uniform-{cfg.get('size_ratio')}").name,
         "mu_compaction": summary.get("preparation", {}).get("mu_compaction"),
         "mu_r_compaction": summary.get("preparation", {}).get("mu_r_compaction"),
         "peak_q_kPa": peak["q_kPa"], "peak_phi_deg": peak["friction_angle_deg"],
         "peak_phi_strain": peak["friction_angle_axial_strain"], "dilatancy_at_peak": peak["dilatancy_at_peak_friction"],
         "end_strain": end["axial_strain"], "end_q_kPa": end["q_kPa"], "end_p_kPa": end["p_kPa"],
         "end_eta": end["stress_ratio"], "end_e": end["void_ratio"], "end_ev": end["volumetric_strain"],
         "steps": summary["steps"], "wall_clock_s": summary["wall_clock_s"],
         "threads": summary["environment"]["threads"]}
    if undrained:
        d["min_p_kPa"] = min(r["p_kPa"] for r in rows)
        d["q_at_min_p_kPa"] = min(rows, key=lambda r: r["p_kPa"])["q_kPa"]
    d["history"] = {k: [r[k] for r in rows] for k in ("axial_strain", "q_kPa", "p_kPa", "volumetric_strain",
                                                       "void_ratio", "coordination", "friction_angle_deg")}
    return d


def run(name: str, runs: Path, threads: int) -> None:
    runs.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    r = subprocess.run(command(name, runs, threads), capture_output=True, text=True)
    print(f"{name}: exit {r.returncode} in {time.perf_counter() - t0:.0f} s {r.stdout.strip()}", flush=True)
    if (runs / name / "summary.json").is_file():
        DIGESTS.mkdir(parents=True, exist_ok=True)
        (DIGESTS / f"{name}.json").write_text(json.dumps(digest(name, runs), indent=1) + "\n")
    else:
        print(r.stderr[-2000:], file=sys.stderr)


def fmt(v, spec):
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def table() -> str:
    lines = ["| case | what changes | n_b0 | n_c0 | Z0 | μ, μr at compaction | peak φ' (°) at εa | d at peak | "
             "end: q (kPa), q/p, e (εa) | undrained: min p′ (kPa) | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in ["before-fig8-7530", "before-fig20-7530", "before-n2000", "u-before-n2000", *CASES]:
        f = DIGESTS / f"{name}.json"
        if not f.is_file():
            continue
        d = json.loads(f.read_text())
        lines.append(
            f"| `{name}` | {d['what']} | {fmt(d['n_b0'], '.4f')} | {fmt(d['n_c0'], '.4f')} | {fmt(d['z0'], '.2f')} | "
            f"{fmt(d['mu_compaction'], '.3f')}, {fmt(d['mu_r_compaction'], '.3f')} | "
            f"{fmt(d['peak_phi_deg'], '.1f')} at {fmt(100 * d['peak_phi_strain'], '.1f')} % | "
            f"{fmt(d['dilatancy_at_peak'], '.2f')} | {fmt(d['end_q_kPa'], '.0f')}, {fmt(d['end_eta'], '.3f')}, "
            f"{fmt(d['end_e'], '.3f')} "
            f"({fmt(100 * d['end_strain'], '.0f')} %) | {fmt(d.get('min_p_kPa'), '.0f')} | "
            f"{fmt(d['wall_clock_s'], '.0f')} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="print the case names")
    ap.add_argument("--run", nargs="+", metavar="CASE", choices=list(CASES), help="run these cases")
    ap.add_argument("--table", action="store_true", help="print the markdown table of the finished cases")
    ap.add_argument("--runs", type=Path, default=Path("runs/fidelity"), help="folder of the result folders")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    if a.list:
        print("\n".join(CASES))
    for name in a.run or ():
        run(name, a.runs, a.threads)
    if a.table:
        print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
